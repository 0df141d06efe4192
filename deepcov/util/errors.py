"""The errors every layer shares: bad input from the user, a failure of the work itself, and finding the error
behind an error (libraries turn some exceptions into others while handling them)."""

from __future__ import annotations


class UsageError(Exception):
    """Bad input from the user (an option that does not apply, a missing one): one line, exit 2."""


class WorkFailed(Exception):
    """The input was fine but the work failed (a run diverged, a target was not met): one line, exit 1."""


def error_cause(err: BaseException | None, kind: type[BaseException]) -> BaseException | None:
    """The first exception of ``kind`` in ``err``'s context chain (itself included), or None.

    Libraries turn some errors into others while handling them: torch's zip writer raises a
    RuntimeError ("unexpected pos ...") after a failed write, and a Ctrl-C inside a library can
    surface as another error."""
    seen = 0
    while err is not None and seen < 8:
        if isinstance(err, kind):
            return err
        err, seen = err.__context__, seen + 1
    return None
