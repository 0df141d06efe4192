"""The ``deepcov`` command line: parses, calls into the library, prints.

Each subcommand is one module of this package, ``deepcov/cli/<name>.py``, with
``add_parser(subparsers)`` and ``run(args) -> int``; ``deepcov.cli.parser.COMMANDS`` lists them in the order of
``deepcov --help``.

One error path (``main``), one exit status per kind of ending (docs/cli.md's table): 0 success; 1 the
work itself failed (``WorkFailed``: a run whose weights went non-finite, a sweep with a failed trial),
one line on stderr; 2 bad input and faults of the machine end the command with one
line on stderr and exit status 2, never a traceback. These are ``UsageError``, the
library's ``ValueError`` (``ConfigError``, ``CheckpointError``, a bad case or shape),
every ``OSError`` (missing or unwritable files, a full disk, a name too long), a
``RecursionError`` (deeply nested input), and an allocation that cannot be made
(``MemoryError``, ``torch.OutOfMemoryError``, or torch's ``RuntimeError`` saying so). Ctrl-C
ends with exit status 130 and a short message. Anything else is a bug and keeps its
traceback. A warning the library gives (points left out of the targets, a skipped default checkpoint) is one
line too, ``deepcov: warning: ...``, without Python's file and source line.
"""

from __future__ import annotations

import contextlib
import sys
import warnings

from deepcov.cli.errors import UsageError
from deepcov.util.errors import WorkFailed

# torch's messages for an allocation it cannot make (CPU and CUDA)
_ALLOCATION_FAILURES = (
    "not enough memory",
    "can't allocate",
    "cannot allocate",
    "out of memory",
    "invalid buffer size",
)


def _allocation_failure(err: RuntimeError) -> bool:
    return isinstance(err, torch_oom()) or any(m in str(err).lower() for m in _ALLOCATION_FAILURES)


def torch_oom() -> type[BaseException]:
    import torch

    return getattr(torch, "OutOfMemoryError", MemoryError)


def one_line(err: BaseException) -> str:
    """The first line of an exception's message (its type where it has none)."""
    if isinstance(err, OSError) and err.strerror:  # "No space left on device: 'run/x.pt'", never errno noise
        where = f": {err.filename}" if err.filename else ""
        return f"{err.strerror}{where}"
    if isinstance(err, RecursionError):
        return "input nested too deeply"
    lines = str(err).strip().splitlines()
    return lines[0] if lines else type(err).__name__


def fail(message: str) -> int:
    print(f"deepcov: error: {message}", file=sys.stderr)
    return 2


@contextlib.contextmanager
def one_line_warnings():
    """Warnings shown as ``deepcov: warning: <first line>`` on stderr while the command runs."""

    def show(message, category, filename, lineno, file=None, line=None):
        print(f"deepcov: warning: {one_line(message) if isinstance(message, Exception) else message}", file=sys.stderr)

    saved = warnings.showwarning
    warnings.showwarning = show
    try:
        yield
    finally:
        warnings.showwarning = saved


def main(argv: list[str] | None = None) -> int:
    with one_line_warnings():
        return _main(argv)


def _main(argv: list[str] | None) -> int:
    try:
        from deepcov.util.interrupt import deferred_interrupt

        with deferred_interrupt():  # a Ctrl-C inside the imports would surface as some library's error
            from deepcov.cli.parser import build_parser  # the commands import torch: inside the deferral

            args = build_parser().parse_args(argv)
        if args.no_size_limit:
            from deepcov.util.limits import lift

            lift(True)
        return int(args.run(args) or 0)
    except WorkFailed as err:
        if _interrupted(err):
            return _interrupted_exit()
        print(f"deepcov: error: {one_line(err)}", file=sys.stderr)
        return 1
    except (UsageError, ValueError, OSError, RecursionError) as err:
        if _interrupted(err):
            return _interrupted_exit()
        return fail(one_line(err))
    except MemoryError:
        return fail("not enough memory for this input")
    except RuntimeError as err:
        if _interrupted(err):
            return _interrupted_exit()
        if not _allocation_failure(err):
            raise  # a bug: keep its traceback
        return fail(f"not enough memory for this input ({one_line(err)})")
    except KeyboardInterrupt:
        return _interrupted_exit()


def _interrupted(err: BaseException) -> bool:
    """Whether a Ctrl-C set off ``err``."""
    from deepcov.util.errors import error_cause

    return error_cause(err, KeyboardInterrupt) is not None


def _interrupted_exit() -> int:
    print("deepcov: interrupted", file=sys.stderr)
    return 130
