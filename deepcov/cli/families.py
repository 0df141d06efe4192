"""``deepcov families CHECKPOINT [CHECKPOINT ...] [--families F ...] [--limit N] [--json]``.

Every checkpoint on the shipped held-out cases of each shape family (``deepcov/cases/families/<family>.json``,
100 cases each), each in its own world, beside the oracle (``deepcov.experiments.families``). Prints a
markdown table: one row per family, a column group (success rate, mean steps of the successful
episodes, their mean ratio to the oracle's fewest steps) per checkpoint. With ``--json``: one object
``{"checkpoints": [...], "families": [{"family", "cases", "optimal_mean_steps", "rows": [{"learner",
"checkpoint", "success_rate", "mean_steps", "ratio_to_optimal", "collisions"}, ...]}, ...]}``.
"""

from __future__ import annotations

from deepcov.cli.options import add_scoring_options
from deepcov.util import jsonio


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "families",
        help="checkpoints on the held-out cases of every shape family",
        description="Run each checkpoint's greedy policy on the shipped held-out cases of every shape family "
        "(deepcov/cases/families) and print one row per family: success rate, mean steps of the successful "
        "episodes and their mean ratio to the oracle's fewest steps, per checkpoint.",
    )
    p.add_argument("checkpoints", nargs="+", metavar="CHECKPOINT", help="checkpoint files or shipped names")
    p.add_argument("--families", nargs="+", metavar="F", help="families to run (default all)")
    p.add_argument("--limit", type=int, metavar="N", help="only the first N cases of each family's file")
    add_scoring_options(p)
    p.set_defaults(run=run)


def run(args) -> int:
    from deepcov.experiments.families import check_families, family_table, format_family_table
    from deepcov.util.devices import resolve_device

    families = check_families(args.families)  # an unknown name fails before any checkpoint loads
    if args.limit is not None and args.limit < 1:
        raise ValueError(f"--limit {args.limit}: must be at least 1")
    result = family_table(
        args.checkpoints, families, args.limit, resolve_device(args.device), uncoverable=args.uncoverable
    )
    if args.json:
        print(jsonio.dumps(result))
        return 0
    print(format_family_table(result))
    print(
        "optimum: the oracle's mean fewest steps; steps: mean steps of the successful episodes; / optimum: mean "
        "over them of steps / the oracle's fewest steps on the same case (docs/metrics.md)"
    )
    return 0
