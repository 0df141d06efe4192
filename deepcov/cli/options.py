"""Options several commands share, spelled once: how uncoverable cases are treated, JSON output, the device."""

from __future__ import annotations


def add_scoring_options(p) -> None:
    """``--uncoverable refuse|score``, ``--json`` and ``--device cpu|cuda``: the options of every command that
    scores policies on cases (evaluate, compare, stats, curve, families)."""
    p.add_argument(
        "--uncoverable",
        choices=["refuse", "score"],
        default="refuse",
        help="a case whose points cannot all be covered from its start: refuse it (default) or score it as a failure",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--device", default="cpu", choices=["cpu", "cuda"], help="torch device (default cpu)")


def search_spec(text: str):
    """``--search``'s type: a ``deepcov.eval.search.SearchSpec`` (a bad spec is argparse's one-line error, exit 2)."""
    import argparse

    from deepcov.eval.search import SearchSpec

    try:
        return SearchSpec.parse(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def add_search_option(p, many: bool = False) -> None:
    """``--search SPEC`` (``many``: one or more): plan with search at decision time over the checkpoint's Q-values
    (``deepcov.eval.search``) instead of acting greedily: ``beam:8``, ``sample:32``, ``beam:8,depth:4,mirror``."""
    p.add_argument(
        "--search",
        type=search_spec,
        nargs="+" if many else None,
        metavar="SPEC",
        help="search over the Q-values at decision time"
        + (" (several: a row per checkpoint and search)" if many else "")
        + ": beam:W[,expand:E][,depth:D], sample:N[,temperature:T][,seed:S], and mirror (e.g. beam:8)",
    )
