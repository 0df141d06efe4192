"""The ``deepcov`` command line: parses, calls into the library, prints.

Each subcommand lives in ``deepcov/commands/<name>.py`` with ``add_parser(subparsers)``
and ``run(args) -> int``. A ``UsageError`` (or a ``ValueError`` from the library) ends
the command with a one-line message on stderr and exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from deepcov import __version__

COMMANDS = ("inspect", "bench", "train", "evaluate", "compare", "render", "sweep")


class UsageError(Exception):
    """Bad input from the user; the message is printed as one line."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's usage dump, shortened to one line
        raise UsageError(message)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="deepcov", description="Camera coverage planning with ray tracing and RL.")
    parser.add_argument("--version", action="version", version=f"deepcov {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"deepcov.commands.{name}")
        except ModuleNotFoundError as err:
            if err.name == f"deepcov.commands.{name}":
                continue  # not built yet
            raise
        module.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    from deepcov.config import ConfigError

    try:
        args = build_parser().parse_args(argv)
        return int(args.run(args) or 0)
    except (UsageError, ConfigError, ValueError, FileNotFoundError) as err:
        print(f"deepcov: error: {str(err).splitlines()[0] if str(err) else type(err).__name__}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("deepcov: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
