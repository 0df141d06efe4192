"""``deepcov evaluate --checkpoint PATH (--cases FILE | OBJECT (--all-starts | --start-cell N)) [--json]``.

OBJECT is ``--shape A B C`` or ``--points FILE`` (one object ``{"points": [[x, y], ...]}``).

Runs the checkpoint's greedy policy (any learner: the checkpoint names it) for one
episode per case, beside the oracle's fewest steps of the same case. With ``--json`` prints
exactly one JSON object: ``{"results": [{"steps", "success", "collisions", "covered",
"optimal_steps", "ratio_to_optimal"}, ...], "summary": {...}}``, the results in case order;
``optimal_steps`` is null where the points cannot all be covered from the start, and
``ratio_to_optimal`` (steps / optimal steps) is null unless the episode succeeded. The summary
is ``deepcov.eval.scoring.summarize``'s (success rate, mean steps of the successful episodes, their
mean ratio to the oracle's fewest steps, collisions per episode; docs/metrics.md) with
``mean_optimal_steps`` (over the cases with an optimum), ``learner`` and ``checkpoint``.

``--search SPEC`` plans with search at decision time over the checkpoint's Q-values (``deepcov.eval.search``,
for example ``beam:8``) instead of acting greedily; the summary then also holds ``search``, ``ms_per_case`` and
``ms_per_decision`` (planning time per case and per step of the plans, every case planned in one batch) and the
oracle's ``oracle_ms_per_case``.

A team cases file (entries with ``"start_cells": [k1, ..., kK]``) goes with ``--policy greedy`` (the greedy
team) or a team learner's ``--checkpoint``, beside the joint optimum (``deepcov.cli.team``).
"""

from __future__ import annotations

from deepcov.cli.errors import UsageError
from deepcov.cli.options import add_scoring_options, add_search_option
from deepcov.util import jsonio


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "evaluate",
        help="run a checkpoint's greedy policy on given cases",
        description="Run the greedy policy of a checkpoint (tabular or DQN) for one episode per case. A cases file "
        'is a JSON list of {"a": .., "b": .., "c": .., "start_cell": ..} or of {"points": [[x, y], ...], '
        '"start_cell": ..}.',
    )
    who = p.add_mutually_exclusive_group(required=True)
    who.add_argument("--checkpoint", help="checkpoint file, or a shipped checkpoint's name (e.g. tabular_single, dqn)")
    who.add_argument(
        "--policy",
        choices=["greedy", "cover-then-tour", "random"],
        help="with 3D cases: a classical planner; with a team cases file (start_cells): greedy, the greedy team",
    )
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--cases", help="cases file, or a shipped cases name (heldout, bell_8_8_2, families/star, ...)")
    src.add_argument("--shape", nargs=3, type=float, metavar=("A", "B", "C"), help="one object (a, b, c)")
    src.add_argument("--points", metavar="FILE", help='one object given by its points: JSON {"points": [[x, y], ...]}')
    starts = p.add_mutually_exclusive_group()
    starts.add_argument("--all-starts", action="store_true", help="with --shape or --points: every free start cell")
    starts.add_argument("--start-cell", type=int, help="with --shape or --points: one start cell i + 10 j")
    add_scoring_options(p)
    add_search_option(p)
    p.set_defaults(run=run)


def format_summary(summary: dict) -> str:
    """``summarize``'s fields in words (a mean over no successful episode prints as -)."""
    return (
        f"success rate {_num(summary['success_rate'], '.3f')}, mean steps (successful) "
        f"{_num(summary['mean_steps'], '.2f')}, ratio to optimum {_num(summary['ratio_to_optimal'], '.3f')}, "
        f"collisions per episode {_num(summary['collisions'], '.2f')}"
    )


def run(args) -> int:
    import time

    import torch

    from deepcov.cli import world3d
    from deepcov.eval.scoring import Validation, evaluation_world
    from deepcov.learners import checkpoint_config, policy_for_checkpoint
    from deepcov.learners.registry import learner_world
    from deepcov.runs import shipped
    from deepcov.runs.checkpoints import load_checkpoint
    from deepcov.sim.cases import all_start_cases, check_cases, read_cases
    from deepcov.util.devices import resolve_device

    if world3d.is_3d_cases(args.cases):
        return world3d.evaluate(args)
    from deepcov.cli import team

    if args.cases is not None and team.is_team_cases(shipped.resolve_cases(args.cases)):
        args.cases = shipped.resolve_cases(args.cases)
        return team.evaluate(args)
    if args.policy is not None:
        raise UsageError(
            "--policy scores the 3D planners or a team: give it a 3D cases file or a team cases file "
            "(2D cases take --checkpoint)"
        )
    one = "--shape" if args.shape is not None else "--points" if args.points is not None else None
    if one and not (args.all_starts or args.start_cell is not None):
        raise UsageError(f"{one} needs --all-starts or --start-cell N")
    if args.cases is not None and (args.all_starts or args.start_cell is not None):
        raise UsageError("--all-starts and --start-cell go with --shape or --points, not --cases")
    device = resolve_device(args.device)
    data = load_checkpoint(shipped.resolve_checkpoint(args.checkpoint))
    if isinstance(data.get("learner"), str) and learner_world(data["learner"]) == "3d":
        raise UsageError(f"{args.checkpoint} is a 3D checkpoint: give it a 3D cases file with --cases")
    if checkpoint_config(data).world.agents > 1:
        raise UsageError(f"--checkpoint {args.checkpoint}: a team's checkpoint plays a team cases file (start_cells)")
    world = evaluation_world(checkpoint_config(data).world, device)
    if args.points is not None:
        from deepcov.sim.objects import read_points

        obj = read_points(args.points, world.config)
    else:
        obj = args.shape
    if args.cases is not None:
        cases = read_cases(shipped.resolve_cases(args.cases), world, args.uncoverable)
    elif args.all_starts:
        cases = all_start_cases(world, obj, args.uncoverable)
    else:
        cases = check_cases(
            world, torch.tensor([obj], dtype=torch.float64), torch.tensor([args.start_cell]), args.uncoverable
        )
    shapes, cells, coverable = cases.objects, cases.start_cells, cases.coverable
    validation = Validation(world, cases)
    t0 = time.perf_counter()
    validation.solve(torch.arange(len(validation)))  # every case's optimum, reported beside its result
    oracle_s = time.perf_counter() - t0
    validation.optimum[~coverable] = -1  # no plan covers all P points there
    policy = policy_for_checkpoint(data, world)
    if args.search is not None:
        from deepcov.eval.search import Search, q_function

        policy = Search(q_function(policy), args.search)
    results, summary = validation.run(policy)
    optimum = validation.optimum.tolist()
    for r, best in zip(results, optimum, strict=True):
        r["optimal_steps"] = best if best >= 0 else None
        r["ratio_to_optimal"] = r["steps"] / best if r["success"] and best > 0 else None
    solvable = [b for b in optimum if b >= 0]
    summary.update(
        mean_optimal_steps=sum(solvable) / len(solvable) if solvable else None,
        learner=data["learner"],
        checkpoint=str(args.checkpoint),
    )
    if args.search is not None:
        summary.update(search=str(args.search), **policy.times(), oracle_ms_per_case=1e3 * oracle_s / len(cases))
    if args.json:
        print(jsonio.dumps({"results": results, "summary": summary}))
        return 0
    for i, (cell, r) in enumerate(zip(cells.tolist(), results, strict=True)):
        name = "({:g}, {:g}, {:g})".format(*shapes[i].tolist()) if shapes.ndim == 2 else f"case {i}"
        print(
            f"{name} start {cell:3d}: steps {r['steps']:3d}  success {str(r['success']):5s}  "
            f"collisions {r['collisions']}  covered {r['covered']}  optimum {_num(r['optimal_steps'], 'd')}  "
            f"ratio {_num(r['ratio_to_optimal'], '.2f')}"
        )
    print(
        f"{summary['episodes']} episodes: {format_summary(summary)}; oracle's optimum "
        f"{_num(summary['mean_optimal_steps'], '.2f')} mean steps"
    )
    if args.search is not None:
        print(
            f"search {summary['search']}: {summary['ms_per_case']:.1f} ms per case, "
            f"{summary['ms_per_decision']:.2f} ms per decision ({len(cases)} cases planned in one batch); "
            f"the oracle {summary['oracle_ms_per_case']:.1f} ms per case"
        )
    return 0


def _num(value, spec: str) -> str:
    return "-" if value is None else format(value, spec)
