"""``deepcov stats CHECKPOINT [CHECKPOINT ...] [--cases FILE|NAME] [--json]``: checkpoints of one method over
seeds, each scored as ``deepcov compare`` scores it, and the mean over them with its 95 % bootstrap interval.

All checkpoints run in one comparison on the cases (default the 256 held-out cases, ``heldout``):
one world, each row exactly ``deepcov compare``'s (``deepcov.experiments.seed_stats``). With ``--json``
the output is one object ``{"cases": n, "rows": [{"learner", "checkpoint", "success_rate",
"mean_steps", "ratio_to_optimal", "collisions"}, ...], "aggregate": {"success_rate" | "ratio_to_optimal"
| "mean_steps" | "collisions": {"mean", "iqm", "ci": [lo, hi]}}}`` (``null`` where no checkpoint
has the value).
"""

from __future__ import annotations

from deepcov.cli.options import add_scoring_options
from deepcov.util import jsonio


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "stats",
        help="checkpoints over seeds on the same cases: each one's row, their mean and 95%% CI",
        description="Score checkpoints of one method (one per training seed) on the same cases, each as deepcov "
        "compare scores it (success rate, ratio to optimal, mean steps, collisions), then the mean over them with "
        "its 95 % bootstrap confidence interval.",
    )
    p.add_argument("checkpoints", nargs="+", metavar="CHECKPOINT", help="checkpoint files or shipped names")
    p.add_argument("--cases", default="heldout", help="cases file or shipped name (default heldout: 256 cases)")
    add_scoring_options(p)
    p.set_defaults(run=run)


def run(args) -> int:
    from deepcov.experiments.seed_stats import format_stats, seed_stats
    from deepcov.util.devices import resolve_device

    result = seed_stats(args.checkpoints, args.cases, device=resolve_device(args.device), uncoverable=args.uncoverable)
    if args.json:
        print(jsonio.dumps(result))
        return 0
    print(f"{result['cases']} cases: cases file {args.cases}")
    print(format_stats(result))
    return 0
