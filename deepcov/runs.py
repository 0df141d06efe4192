"""Run directories and checkpoints shared by every learner.

A run directory holds ``config.yaml`` (the resolved config), TensorBoard event files
(``deepcov.metrics``), periodic checkpoints ``checkpoints/step_<N>.pt`` and ``checkpoint.pt``
at the end; ``Budget`` says when a training session stops early.
Every checkpoint is a dict with at least ``learner`` (which learner made it),
``config`` (the resolved config as plain data) and ``format`` (this module's version);
writes go to a temporary file first and are renamed into place, so a crash never
leaves a half-written checkpoint.

Checkpoints are files people download and share, so they hold only tensors and plain
data (dicts, lists, numbers, strings) and are read with ``torch.load(weights_only=True)``:
a file whose pickle asks for anything else (code to run, arbitrary classes) is refused.

One process at a time trains into a run directory: ``prepare`` takes an exclusive
``flock`` on ``.lock`` there, which the kernel drops when the process ends, so a killed
run never leaves it stale. It also removes the temporary files of writes that a killed
process left behind.
"""

from __future__ import annotations

import errno
import fcntl
import os
import pickle
import re
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from deepcov.config import RunConfig, dump_config

CHECKPOINT_FORMAT = 1
FINAL = "checkpoint.pt"


class CheckpointError(ValueError):
    """A checkpoint that is missing, corrupt or of an unknown kind (one-line message)."""

    def __init__(self, reason: str):
        super().__init__(f"not a valid deepcov checkpoint: {reason}")


class RunDirBusy(ValueError):
    """Another process is training into the run directory."""


def _temp_prefix(path: Path) -> str:
    return f".{path.name}."


def atomic_save(obj: Any, path: str | Path) -> None:
    """torch.save to ``path`` via a temporary file in the same directory and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=_temp_prefix(path), dir=path.parent)
    umask = os.umask(0)
    os.umask(umask)
    try:
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; a checkpoint is an ordinary file
        with os.fdopen(fd, "wb") as f:
            torch.save(obj, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as err:
        Path(tmp).unlink(missing_ok=True)  # the previous file at ``path`` is untouched
        cause = error_cause(err, OSError)
        if cause is not None and cause.filename is None:  # e.g. a full disk: name the file being written
            raise OSError(cause.errno, f"{cause.strerror or cause}, writing", str(path)) from None
        if cause is not None:
            raise cause from None
        raise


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


def load_checkpoint(path: str | Path) -> dict:
    """Load a deepcov checkpoint on the CPU without running any of its code.

    Only tensors and plain data are unpickled (``weights_only=True``). Raises
    CheckpointError ("not a valid deepcov checkpoint: ...", one line) for a missing,
    unreadable or unsafe file, or one without ``learner``, ``config`` and ``format``.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path} does not exist")
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except OSError:
        raise  # unreadable (permissions, I/O): the command's one-line OS error
    except pickle.UnpicklingError as err:  # what weights_only refuses: anything but tensors and plain data
        found = re.search(r"GLOBAL (\S+)", str(err))
        if found:
            raise CheckpointError(f"{path} needs {found.group(1)}, not only tensors and plain data") from None
        raise CheckpointError(f"{path} cannot be read as a file of tensors and plain data") from None
    except Exception as err:  # torch raises many kinds for a corrupt or truncated file
        raise CheckpointError(f"{path} cannot be read ({type(err).__name__})") from None
    if not isinstance(data, dict) or not {"learner", "config", "format"} <= set(data):
        raise CheckpointError(f"{path} lacks learner, config and format")
    if not isinstance(data["format"], int) or data["format"] != CHECKPOINT_FORMAT:
        raise CheckpointError(f"{path} has format {data['format']!r}; this deepcov reads {CHECKPOINT_FORMAT}")
    return data


def expect_learner(data: dict, learner: str) -> None:
    """CheckpointError unless the checkpoint was made by ``learner``."""
    if data.get("learner") != learner:
        raise CheckpointError(f"made by learner {data.get('learner')!r}, not {learner!r}")


def load_state(module: torch.nn.Module | torch.optim.Optimizer | Any, state: Any, what: str) -> None:
    """``module.load_state_dict(state)`` with every mismatch (keys, shapes, types) as a CheckpointError."""
    try:
        module.load_state_dict(state)
    except (KeyError, TypeError, ValueError, RuntimeError, IndexError, AttributeError) as err:
        reason = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise CheckpointError(f"its {what} does not fit this learner ({reason})") from None


class RunDir:
    """The files of one training run."""

    def __init__(self, root: str | Path):
        if not str(root).strip():
            raise ValueError("the run directory name is empty")
        self.root = Path(root)
        self._lock = None  # the open lock file while this process holds the directory

    @property
    def lock_path(self) -> Path:
        return self.root / ".lock"

    @property
    def config_path(self) -> Path:
        return self.root / "config.yaml"

    @property
    def final_checkpoint(self) -> Path:
        return self.root / FINAL

    @property
    def checkpoint_dir(self) -> Path:
        return self.root / "checkpoints"

    def periodic_checkpoint(self, step: int) -> Path:
        return self.checkpoint_dir / f"step_{step:09d}.pt"

    def latest_checkpoint(self) -> Path | None:
        """The newest periodic checkpoint, or None."""
        found = sorted(self.checkpoint_dir.glob("step_*.pt"))
        return found[-1] if found else None

    def prepare(self, config: RunConfig, resume: bool) -> bool:
        """Take the directory for this process, clean up after killed writes, write the resolved config.

        Call it once everything else is validated: it is the first thing that writes. A fresh
        run refuses a directory that already holds a run (nothing a user produced is
        overwritten); a resumed run requires one. A second call by the holder does nothing.
        Returns whether this call took the directory (then its caller releases it).
        """
        if self._lock is not None:
            return False
        if resume and not self.config_path.is_file():
            raise ValueError(f"--resume: {self.root} holds no run to resume")
        if not resume and (self.config_path.exists() or self.final_checkpoint.exists()):
            raise ValueError(f"run directory {self.root} already holds a run (use --resume or another --run-dir)")
        if self.root.exists() and not self.root.is_dir():
            raise ValueError(f"run directory {self.root} is a file")
        self.root.mkdir(parents=True, exist_ok=True)
        self.acquire()
        self.remove_stale_temporaries()
        if not resume:
            tmp = self.config_path.with_name(_temp_prefix(self.config_path) + "tmp")
            tmp.write_text(dump_config(config))
            os.replace(tmp, self.config_path)
        return True

    def acquire(self) -> None:
        """Hold the directory's lock until ``release`` or the end of the process; RunDirBusy if taken."""
        handle = open(self.lock_path, "a")  # noqa: SIM115  (held open: the lock lives as long as the file)
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as err:
            handle.close()
            if err.errno in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                raise RunDirBusy(f"run directory {self.root} is in use by another deepcov process") from None
            raise
        self._lock = handle

    def release(self) -> None:
        if self._lock is not None:
            self._lock.close()  # closing the file drops the flock
            self._lock = None

    def remove_stale_temporaries(self) -> None:
        """Delete the temporary files of writes a killed process never renamed into place."""
        for folder in (self.root, self.checkpoint_dir):
            for tmp in folder.glob(".*.pt.*"):
                tmp.unlink(missing_ok=True)
            for tmp in folder.glob(".*.yaml.*"):
                tmp.unlink(missing_ok=True)


@dataclass
class Budget:
    """Where a training session stops before its config's own schedule ends, whichever comes first.

    frames: environment steps of the whole run (a resumed session counts those before it);
    time_limit_s: wall-clock seconds of this session, from the Budget's creation. None: no limit.
    A learner checks it between its units of work (an episode, a batched step, a collector batch),
    so a run may overshoot ``frames`` by less than one unit.
    """

    frames: int | None = None
    time_limit_s: float | None = None
    started: float = field(default_factory=time.perf_counter)

    def elapsed(self) -> float:
        return time.perf_counter() - self.started

    def spent(self, steps: int) -> bool:
        """True once ``steps`` environment steps or the time limit are reached."""
        if self.frames is not None and steps >= self.frames:
            return True
        return self.time_limit_s is not None and self.elapsed() >= self.time_limit_s
