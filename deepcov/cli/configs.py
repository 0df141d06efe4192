"""``deepcov configs [--json]``: what ships with deepcov, to be named instead of given as a path.

Lists the live configs (name, what each is and what it makes: its header comment's ``# Makes:`` line), the
pretrained checkpoints (name, learner, file size, frames or episodes trained) and the held-out cases
files (name, number of cases, kind of object), ``deepcov.experiments.inventory``. With ``--json``:
one object ``{"configs": [{"name", "makes", "description"}, ...], "checkpoints": [{"name", "learner",
"size_bytes", "frames", "episodes"}, ...], "cases": [{"name", "cases", "objects"}, ...]}``.
"""

from __future__ import annotations

from deepcov.util import jsonio


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "configs",
        help="list the shipped configs, checkpoints and cases files",
        description="List what ships with deepcov and can be named instead of given as a path: the configs "
        "(deepcov train NAME), the pretrained checkpoints (--checkpoint NAME) and the cases files (--cases NAME).",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=run)


def run(args) -> int:
    from deepcov.experiments.inventory import format_inventory, inventory

    inv = inventory()
    print(jsonio.dumps(inv) if args.json else format_inventory(inv))
    return 0
