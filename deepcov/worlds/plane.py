"""The 2D world as the commands see it (world.md): bells or boundary points and a start cell, scored against the
exact oracle.

- ``evaluate``: a checkpoint's greedy policy (or ``--search`` over its Q-values) on a cases file, one object's
  every start (``--all-starts``) or one start (``--start-cell``), beside the oracle's fewest steps;
- ``compare``: the tabular reference, the DQNs, the greedy heuristic, the random policy and the oracle on the same
  cases (``deepcov.experiments.compare``), or a sweep's checkpoints per group (``--sweep``);
- ``render``: one episode of a checkpoint, the oracle's plan or the greedy heuristic (PNG, or GIF);
- ``inspect``: one object's points, visibility and optimum (``deepcov.worlds.plane_inspect``).

The 2D world takes every input no other kind recognises (``deepcov.worlds.kinds``).
"""

from __future__ import annotations

from deepcov.util import jsonio
from deepcov.util.errors import UsageError
from deepcov.util.files import save_figure, writing
from deepcov.util.formatting import number
from deepcov.worlds.kind import WorldKind

_SCORING = frozenset({"uncoverable", "json", "device"})


def format_summary(summary: dict) -> str:
    """``summarize``'s fields in words (a mean over no successful episode prints as -)."""
    return (
        f"success rate {number(summary['success_rate'], '.3f')}, mean steps (successful) "
        f"{number(summary['mean_steps'], '.2f')}, ratio to optimum {number(summary['ratio_to_optimal'], '.3f')}, "
        f"collisions per episode {number(summary['collisions'], '.2f')}"
    )


def evaluate(args) -> int:
    """``deepcov evaluate`` on 2D cases: a checkpoint's greedy policy (or its search) beside the oracle."""
    import time

    import torch

    from deepcov.eval.scoring import Validation
    from deepcov.learners import checkpoint_config, checkpoint_world, policy_for_checkpoint
    from deepcov.learners.registry import learner_world
    from deepcov.learners.team.settings import plays_every_size
    from deepcov.runs import shipped
    from deepcov.runs.checkpoints import load_checkpoint
    from deepcov.sim.cases import all_start_cases, check_cases, read_cases
    from deepcov.util.devices import resolve_device

    if args.checkpoint is None:
        raise UsageError("2D cases are scored with --checkpoint (--policy scores the 3D planners or a team)")
    one = "--shape" if args.shape is not None else "--points" if args.points is not None else None
    if one and not (args.all_starts or args.start_cell is not None):
        raise UsageError(f"{one} needs --all-starts or --start-cell N")
    if args.cases is not None and (args.all_starts or args.start_cell is not None):
        raise UsageError("--all-starts and --start-cell go with --shape or --points, not --cases")
    device = resolve_device(args.device)
    data = load_checkpoint(shipped.resolve_checkpoint(args.checkpoint))
    if isinstance(data.get("learner"), str) and learner_world(data["learner"]) == "3d":
        raise UsageError(f"{args.checkpoint} is a 3D checkpoint: give it a 3D cases file with --cases")
    config = checkpoint_config(data)
    if config.world.agents > 1 and not plays_every_size(config):  # a team of any size plays one camera too
        raise UsageError(f"--checkpoint {args.checkpoint}: a team's checkpoint plays a team cases file (start_cells)")
    world = checkpoint_world(data, device)  # the continuous-action world for a sac, td3 or ppo checkpoint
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
    policy = policy_for_checkpoint(data, world)
    if args.search is not None:  # refused (a policy without Q-values) before the oracle's work
        from deepcov.eval.search import Search, q_function

        policy = Search(q_function(policy), args.search)
    validation = Validation(world, cases)
    t0 = time.perf_counter()
    validation.solve(torch.arange(len(validation)))  # every case's optimum, reported beside its result
    oracle_s = time.perf_counter() - t0
    validation.optimum[~coverable] = -1  # no plan covers all P points there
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
            f"collisions {r['collisions']}  covered {r['covered']}  optimum {number(r['optimal_steps'], 'd')}  "
            f"ratio {number(r['ratio_to_optimal'], '.2f')}"
        )
    print(
        f"{summary['episodes']} episodes: {format_summary(summary)}; oracle's optimum "
        f"{number(summary['mean_optimal_steps'], '.2f')} mean steps"
    )
    if args.search is not None:
        print(
            f"search {summary['search']}: {summary['ms_per_case']:.1f} ms per case, "
            f"{summary['ms_per_decision']:.2f} ms per decision ({len(cases)} cases planned in one batch); "
            f"the oracle {summary['oracle_ms_per_case']:.1f} ms per case"
        )
    return 0


def compare(args) -> int:
    """``deepcov compare`` on 2D cases (or ``--shapes N``), or a sweep's checkpoints (``--sweep``)."""
    from deepcov.eval.scoring import evaluation_world
    from deepcov.experiments import compare
    from deepcov.util.devices import resolve_device

    device = resolve_device(args.device)
    if args.sweep is not None:
        if args.tabular or args.dqn or args.search:
            raise UsageError("--sweep compares the sweep's own checkpoints: leave out --tabular, --dqn and --search")
        return _run_sweep(args)
    given = {k: getattr(args, k) for k in ("tabular", "dqn")}
    paths = {k: v or compare.DEFAULT_CHECKPOINTS[k] for k, v in given.items()}  # rows name them as given
    explicit = {k for k in paths if getattr(args, k)}
    learned, skipped = compare.load_learned(paths, explicit)
    world_config = compare.common_world({k: w for k, (_, w, _) in learned.items()})
    cases, source = _cases(args, world_config, evaluation_world(world_config, device))
    result = compare.compare(
        cases,
        learned,
        world_config,
        seed=args.seed,
        device=device,
        uncoverable=args.uncoverable,
        searches=args.search or (),
    )
    if args.json:
        print(jsonio.dumps({"rows": result.rows}))
        return 0
    print(f"{len(cases)} cases: {source}" + (f"; skipped (no checkpoint): {', '.join(skipped)}" if skipped else ""))
    print(compare.format_table(result.rows))
    solvable = int((result.optimum >= 0).sum())
    print(
        f"mean steps: over each learner's successful episodes (optimal: the oracle's fewest steps over the {solvable} "
        "cases where all points can be covered); ratio to optimal: mean over successful episodes of steps / the "
        "oracle's fewest steps on the same case; collisions: per episode (docs/metrics.md)"
    )
    return 0


def _cases(args, world_config, world):
    """The cases of ``--cases FILE`` (or a shipped cases name) or ``--shapes N --seed S``, checked against
    ``world``; and how to name them."""
    from deepcov.runs import shipped
    from deepcov.sim.cases import draw_cases, read_cases

    if args.cases is not None:
        return read_cases(shipped.resolve_cases(args.cases), world, args.uncoverable), f"cases file {args.cases}"
    cases = draw_cases(world_config, args.shapes, args.seed)
    return cases, f"{args.shapes} random held-out cases (--shapes {args.shapes} --seed {args.seed})"


def _run_sweep(args) -> int:
    from deepcov.eval.scoring import evaluation_world
    from deepcov.experiments.sweep import compare as compare_sweep

    world_config = compare_sweep.first_world(args.sweep)  # cases are drawn in, and checked against, its world
    cases, source = _cases(args, world_config, evaluation_world(world_config))
    rows, failed = compare_sweep.compare_sweep(args.sweep, cases, device=args.device)
    if args.json:
        print(jsonio.dumps({"rows": rows, "failed": failed}))
        return 0
    print(f"{len(cases)} cases: {source}; sweep {args.sweep}")
    print(compare_sweep.format_table(rows, failed))
    print(
        "per group over its trials (seeds): the mean of each trial's success rate and of its ratio to optimal "
        "(mean over its successful episodes of steps / the oracle's fewest steps on the same case), with 95 % "
        "bootstrap intervals of the mean; collisions: per episode, mean over the trials (docs/metrics.md)"
    )
    return 0


def shape_of(args, default=None):
    """The object of the command line: (a, b, c), or the points of ``--points FILE`` ([P, 2] list)."""
    from deepcov.sim.config import check_shape

    given = [args.a, args.b, args.c]
    if args.points is not None:
        if any(v is not None for v in given):
            raise UsageError("--points goes instead of --a, --b, --c")
        from deepcov.sim.config import WorldConfig
        from deepcov.sim.objects import read_points

        return read_points(args.points, WorldConfig())
    if all(v is None for v in given) and default is not None:
        return default
    if any(v is None for v in given):
        raise UsageError("--a, --b and --c are all needed")
    check_shape(*given)
    return tuple(given)


def render(args) -> int:
    """``deepcov render`` of one 2D episode: a checkpoint's greedy policy (or its search), the oracle's plan or
    the greedy heuristic, on ``--a --b --c`` or ``--points`` from ``--start-cell``."""
    from deepcov.eval.scoring import evaluation_world
    from deepcov.figures import render as figures
    from deepcov.learners import checkpoint_world, policy_for_checkpoint
    from deepcov.runs import shipped
    from deepcov.runs.checkpoints import load_checkpoint
    from deepcov.sim.config import WorldConfig
    from deepcov.util.devices import resolve_device

    if not (args.checkpoint or args.optimal or args.greedy):
        raise UsageError("an episode is drawn with --checkpoint, --optimal or --greedy")
    if args.search is not None and not args.checkpoint:
        raise UsageError("--search goes with --checkpoint")
    shape = shape_of(args)
    if args.start_cell is None:
        raise UsageError("--start-cell K is needed to draw an episode")
    device = resolve_device(args.device)
    if args.checkpoint:
        data = load_checkpoint(shipped.resolve_checkpoint(args.checkpoint))
        world = checkpoint_world(data, device)
        policy, label = policy_for_checkpoint(data, world), f"{data['learner']} ({args.checkpoint})"
        if args.search is not None:
            from deepcov.eval.search import Search, q_function

            policy, label = Search(q_function(policy), args.search), f"{label} + search {args.search}"
    else:
        from deepcov.sim.policies import GreedyPolicy

        world = evaluation_world(WorldConfig(), device)
        policy, label = (None, "oracle's optimal plan") if args.optimal else (GreedyPolicy(), "greedy heuristic")
    if str(args.out).lower().endswith(".gif"):
        return _gif(args, world, shape, label, policy)
    fig = figures.render_episode(world, shape, args.start_cell, label, policy)
    with writing(args.out):
        save_figure(fig, args.out, dpi=args.dpi)
    print(f"wrote {args.out}")
    return 0


def _gif(args, world, shape, label, policy) -> int:
    from deepcov.sim import episodes, frames

    episode = episodes.record(world, shape, args.start_cell, policy)
    with writing(args.out):
        n = frames.save_gif(world, episode, args.out, title=label, dpi=min(args.dpi, 100))
    print(f"wrote {args.out} ({n} frames: the start and {n - 1} steps)")
    return 0


def _inspect(args) -> int:
    from deepcov.worlds.plane_inspect import inspect

    return inspect(args)


KIND = WorldKind(
    name="2d",
    title="2D cases",
    recognises=lambda args: True,
    commands={"evaluate": evaluate, "compare": compare, "render": render, "inspect": _inspect},
    honours={
        "evaluate": frozenset({"checkpoint", "cases", "shape", "points", "all_starts", "start_cell", "search"})
        | _SCORING,
        "compare": frozenset({"cases", "shapes", "seed", "tabular", "dqn", "sweep", "search"}) | _SCORING,
        "render": frozenset(
            {"checkpoint", "optimal", "greedy", "a", "b", "c", "points", "start_cell", "out", "dpi", "search", "device"}
        ),
        "inspect": frozenset({"a", "b", "c", "points", "json", "out", "cell", "camera", "kinematics"}),
    },
    hints={
        "policy": "it scores the planners of a 3D cases file or the greedy team of a team cases file",
        "checkpoint": "with compare it names 3D checkpoints; 2D checkpoints go with --tabular or --dqn",
        "team": "it compares team checkpoints on a team cases file (entries with start_cells)",
        "exact": "it adds the exact optimum on 3D cases",
        "case": "it picks a case of a 3D cases file",
        "start_cells": "it draws a team episode",
        "pose": "it goes with --mesh",
        "seed": "with inspect it goes with --mesh",
    },
)
