"""The ``deepcov`` parser: every subcommand module, in the order of ``deepcov --help``."""

from __future__ import annotations

import argparse

from deepcov import __version__
from deepcov.cli import (
    bench,
    cases,
    compare,
    configs,
    curve,
    evaluate,
    families,
    inspect,
    plan,
    render,
    stats,
    sweep,
    train,
)
from deepcov.cli.errors import Parser

COMMANDS = (configs, inspect, bench, train, evaluate, compare, stats, curve, families, cases, render, plan, sweep)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="deepcov", description="Camera coverage planning with ray tracing and RL.")
    parser.add_argument("--version", action="version", version=f"deepcov {__version__}")
    parser.add_argument(
        "--no-size-limit",
        action="store_true",
        help="run requests that would need more memory than this machine has (they are refused by default)",
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for module in COMMANDS:
        module.add_parser(sub)
    return parser


def options_by_kind() -> str:
    """docs/cli.md's table of which option each world kind honours in ``evaluate``, ``compare``, ``render`` and
    ``inspect`` (from the parser and ``deepcov.worlds``' declarations; a test keeps the page equal to it)."""
    from deepcov import worlds

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    kinds = worlds.kinds()
    lines = ["| command | option | " + " | ".join(k.title for k in kinds) + " |", "|---|---|" + "---|" * len(kinds)]
    for command in worlds.COMMANDS:
        for action in sub.choices[command]._actions:
            if not action.option_strings or action.dest == "help":
                continue
            cells = []
            for kind in kinds:
                if command not in kind.commands:
                    cells.append("")
                elif action.dest in kind.honours.get(command, ()):
                    cells.append("yes")
                else:
                    cells.append("refused")
            if any(c == "yes" for c in cells):
                lines.append(f"| {command} | `{max(action.option_strings, key=len)}` | " + " | ".join(cells) + " |")
    return "\n".join(lines)
