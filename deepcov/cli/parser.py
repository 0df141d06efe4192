"""The ``deepcov`` parser: every subcommand module, in the order of ``deepcov --help``."""

from __future__ import annotations

import argparse

from deepcov import __version__
from deepcov.cli import bench, cases, compare, configs, curve, evaluate, families, inspect, render, stats, sweep, train
from deepcov.cli.errors import Parser

COMMANDS = (configs, inspect, bench, train, evaluate, compare, stats, curve, families, cases, render, sweep)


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
