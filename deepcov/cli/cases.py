"""``deepcov cases --shapes N --seed S --out FILE [--world CONFIG] [world.key=value ...]`` and
``deepcov cases --families F [F ...] [--shapes N] --seed S --out DIR [--world CONFIG] [world.key=value ...]``.

Writes held-out cases drawn by the one held-out rule (``deepcov.sim.cases.draw_cases``: objects whose
points are all coverable, free start cells from which every point can be covered), read back by
``--cases FILE`` of ``evaluate``, ``compare``, ``stats`` and ``curve``: N cases of the world's random
objects in one file, or with ``--families`` one file ``DIR/<family>.json`` per family (``all``: every
one), each of N cases (default 100, as the shipped ``deepcov/cases/families``) drawn by the world with
that family alone, and per family the share of random objects with a point no free cell covers and
their mean number of free cells (``deepcov.experiments.case_files``). The world is ``--world``'s (a run
config or a shipped name), else the default one, with ``world.key=value`` overrides. Choose a seed
that no learner trained or validated on. With ``--json``: one object ``{"files": [{"path", "cases",
"seed"[, "family", "uncoverable_share", "free_cells"]}, ...]}``.
"""

from __future__ import annotations

from deepcov.cli.errors import UsageError
from deepcov.cli.train import _collect_trailing_overrides as collect_trailing_overrides
from deepcov.util import jsonio

FAMILY_CASES = 100  # per family, as the shipped deepcov/cases/families


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "cases",
        help="write held-out cases files (random objects, or one file per shape family)",
        description="Draw held-out cases (an object and a start cell from which all its points can be covered) "
        "with a seed and write them as a cases file, or one file per shape family.",
    )
    p.add_argument("--shapes", type=int, metavar="N", help="number of cases (per family with --families; default 100)")
    p.add_argument("--families", nargs="+", metavar="F", help="one file per family (all: every family) into --out")
    p.add_argument("--seed", type=int, required=True, help="seed of the draw (not one a learner trained on)")
    p.add_argument("--out", required=True, help="the cases file to write (a directory with --families)")
    p.add_argument("--world", metavar="CONFIG", help="draw in this run config's world (default: the default world)")
    p.add_argument("overrides", nargs="*", metavar="world.key=value", help="dotted world overrides")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=run)
    collect_trailing_overrides(p)


def run(args) -> int:
    from deepcov.experiments import case_files
    from deepcov.experiments.families import check_families

    if args.families:  # --families F ... world.key=value: the overrides are not families
        args.overrides += [f for f in args.families if "=" in f]
        args.families = [f for f in args.families if "=" not in f]
    if args.shapes is None and not args.families:
        raise UsageError("give --shapes N (one file) or --families F ... (one file per family)")
    n = args.shapes if args.shapes is not None else FAMILY_CASES
    if n < 1:
        raise UsageError(f"--shapes {n}: need at least one case")
    config = case_files.world_config(args.world, args.overrides)
    if args.families:
        files = case_files.write_family_files(config, check_families(args.families), n, args.seed, args.out)
    else:
        files = [case_files.write_cases_file(config, n, args.seed, args.out)]
    if args.json:
        print(jsonio.dumps({"files": files}))
        return 0
    for f in files:
        about = ""
        if "family" in f:
            about = (
                f"; of random {f['family']} objects, {f['uncoverable_share']:.1%} have a point no free cell covers, "
                f"{f['free_cells']:.1f} free cells on average"
            )
        print(f"wrote {f['path']}: {f['cases']} cases (seed {f['seed']}){about}")
    return 0
