"""Whole files or none: every file deepcov writes goes to a temporary file beside it and is renamed into place.

``atomic_path(path)`` gives the temporary path to write (same folder, same suffix, so libraries that choose a
format by the name still do); when the block ends it is renamed onto ``path``, and when the block raises (an
error, Ctrl-C) it is removed, so ``path`` is either the whole new file or untouched. Temporaries are named
``.NAME.XXXX.SUFFIX``: a run directory removes any a killed process left (``deepcov.runs.rundir``).
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temporary path beside ``path`` to write; renamed onto ``path`` at the end, removed on any exception."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; the result is an ordinary file
        yield Path(tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text(path: str | Path, text: str) -> None:
    """``Path(path).write_text(text)``, whole or not at all."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def save_figure(fig, path: str | Path, **kwargs) -> None:
    """``fig.savefig(path, **kwargs)``, whole or not at all (the format from ``path``'s suffix)."""
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=kwargs.pop("format", path.suffix.lstrip(".") or "png"), **kwargs)


@contextmanager
def writing(path):
    """A failed write of ``path`` in the block (OSError, or the ValueError of a format matplotlib lacks) as a
    one-line ``UsageError`` naming the file."""
    from deepcov.util.errors import UsageError

    try:
        yield
    except (OSError, ValueError) as err:
        raise UsageError(f"cannot write {path}: {str(err).splitlines()[0]}") from None
