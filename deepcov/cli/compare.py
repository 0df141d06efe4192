"""``deepcov compare (--cases FILE | --shapes N [--seed S]) [--json] [--tabular PATH ...] [--dqn PATH ...]``
and ``deepcov compare (--cases FILE | --shapes N [--seed S]) --sweep DIR [--json]``.

Runs the tabular reference, the DQN, the greedy heuristic, the random policy and the oracle
on the same cases (``deepcov.experiments.compare``, where every row field is defined). The learned
policies come from the shipped checkpoints ``tabular_random`` and ``dqn``
(found from any directory, ``deepcov.runs.shipped``) unless ``--tabular`` / ``--dqn`` name others
(several: one row each). A default checkpoint that does not exist is skipped with a warning on
stderr; a checkpoint named on the command line that does not exist is an error (one line, exit 2).
With ``--json`` the output is exactly one JSON object ``{"rows": [{"learner", "checkpoint",
"success_rate", "mean_steps", "ratio_to_optimal", "collisions"}, ...]}`` (``null`` for a mean over
no successful episode; ``checkpoint`` is null for the baselines; docs/metrics.md defines each field).
``--search SPEC [SPEC ...]`` adds a row per (checkpoint, search) after the checkpoint's greedy row
(``deepcov.eval.search``): every row then has ``search`` (null for greedy ones), the search rows
``ms_per_case`` and ``ms_per_decision`` (planning time, every case in one batch), the oracle's row its
``ms_per_case``.

``--sweep DIR``: every finished trial of a ``deepcov sweep`` directory on the cases, aggregated
per group (``deepcov.experiments.sweep.compare``): ``{"rows": [{"learner", "group", "n", "success_rate",
"success_rate_ci", "mean_ratio_to_optimal", "mean_ratio_to_optimal_ci", "collisions"}, ...],
"failed": [{"name", "error"}, ...]}``.

A team cases file (entries with ``"start_cells"``) compares team checkpoints (``--team PATH ...``), the greedy
team and a random team beside the joint optimum instead (``deepcov.cli.team.compare``).
"""

from __future__ import annotations

from deepcov.cli.errors import UsageError
from deepcov.cli.options import add_scoring_options, add_search_option
from deepcov.util import jsonio, seeding


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "compare",
        help="run every learner, the baselines and the oracle on the same cases",
        description="Compare the tabular reference, the DQN, the greedy heuristic, the random policy and the oracle "
        "on the same cases: success rate, mean steps of the successful episodes, mean ratio of their steps to the "
        "oracle's fewest steps on the same case, and collisions.",
    )
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument(
        "--cases",
        help='cases file (a JSON list of {"a", "b", "c", "start_cell"} or {"points", "start_cell"}) or a shipped '
        "cases name (heldout, bell_8_8_2, families/star, ...)",
    )
    src.add_argument("--shapes", type=int, metavar="N", help="draw N random held-out cases instead (see --seed)")
    p.add_argument(
        "--seed",
        type=int,
        default=seeding.HELDOUT,
        help=f"seed of --shapes and of the random policy (default {seeding.HELDOUT})",
    )
    p.add_argument(
        "--tabular",
        nargs="+",
        metavar="PATH",
        help="tabular checkpoints: files or shipped names (default tabular_random)",
    )
    p.add_argument("--dqn", nargs="+", metavar="PATH", help="DQN checkpoints: files or shipped names (default dqn)")
    p.add_argument(
        "--team",
        nargs="+",
        metavar="PATH",
        help="with a team cases file (start_cells): team checkpoints (default team2)",
    )
    p.add_argument("--sweep", metavar="DIR", help="a deepcov sweep directory: its checkpoints aggregated per group")
    p.add_argument(
        "--checkpoint",
        nargs="+",
        metavar="CKPT",
        help="3D cases: learned 3D checkpoints (files or shipped names, e.g. dqn3d), one row each",
    )
    p.add_argument(
        "--exact", action="store_true", help="3D cases: add the exact optimum (small cases only, at most 20 targets)"
    )
    add_scoring_options(p)
    add_search_option(p, many=True)
    p.set_defaults(run=run)


def run(args) -> int:
    from deepcov.cli import world3d
    from deepcov.eval.scoring import evaluation_world
    from deepcov.experiments import compare
    from deepcov.util.devices import resolve_device

    if world3d.is_3d_cases(args.cases):
        if args.tabular or args.dqn or args.sweep:
            raise UsageError("3D cases: name 3D checkpoints with --checkpoint; leave out --tabular, --dqn and --sweep")
        return world3d.compare(args)
    from deepcov.cli import team
    from deepcov.runs import shipped

    if args.cases is not None and team.is_team_cases(shipped.resolve_cases(args.cases)):
        args.cases = shipped.resolve_cases(args.cases)
        return team.compare(args)
    if args.team:
        raise UsageError("--team compares team checkpoints on a team cases file (entries with start_cells)")
    if args.checkpoint:
        raise UsageError("--checkpoint names 3D checkpoints for 3D cases; 2D checkpoints go with --tabular or --dqn")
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
