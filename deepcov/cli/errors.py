"""The command line's own error: bad input from the user, printed as one line (``deepcov.cli``)."""

from __future__ import annotations

import argparse


class UsageError(Exception):
    """Bad input from the user; the message is printed as one line."""


class Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's usage dump, shortened to one line
        raise UsageError(message)
