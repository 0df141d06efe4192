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
