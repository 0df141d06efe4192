"""Run directories: the files of one training run, and the budget that stops it early.

A run directory holds ``config.yaml`` (the resolved config), TensorBoard event files
(``deepcov.runs.metrics``), periodic checkpoints ``checkpoints/step_<N>.pt`` and ``checkpoint.pt``
at the end (``deepcov.runs.checkpoints``); ``Budget`` says when a training session stops early.

One process at a time trains into a run directory: ``prepare`` takes an exclusive
``flock`` on ``.lock`` there, which the kernel drops when the process ends, so a killed
run never leaves it stale. It also removes the temporary files of writes that a killed
process left behind.
"""

from __future__ import annotations

import errno
import fcntl
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from deepcov.runs.config import RunConfig, dump_config
from deepcov.util import files

FINAL = "checkpoint.pt"


class RunDirBusy(ValueError):
    """Another process is training into the run directory."""


class RunDir:
    """The files of one training run."""

    def __init__(self, root: str | Path):
        if not str(root).strip():
            raise ValueError("the run directory name is empty")
        self.root = Path(root)
        self._lock = None  # the open lock file while this process holds the directory
        # Called as on_checkpoint(path, step) after every periodic checkpoint is in place (a sweep's trial
        # hands it to Ray Tune there); None: nothing more to do.
        self.on_checkpoint: Callable[[Path, int], None] | None = None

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

    def checkpointed(self, path: Path, step: int) -> None:
        """A learner's periodic checkpoint ``path`` (after ``step`` episodes or frames) is written: tell the caller."""
        if self.on_checkpoint is not None:
            self.on_checkpoint(Path(path), step)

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
            files.write_text(self.config_path, dump_config(config))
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
