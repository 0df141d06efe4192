"""The command line's own error: bad input from the user, printed as one line (``deepcov.cli``)."""

from __future__ import annotations

import argparse

from deepcov.util.errors import UsageError  # defined below the command line: the world kinds raise it too

__all__ = ["Parser", "UsageError"]


class Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's usage dump, shortened to one line
        raise UsageError(message)
