"""Run directories and checkpoints shared by every learner.

A run directory holds ``config.yaml`` (the resolved config), TensorBoard event files
(``deepcov.metrics``), periodic checkpoints ``checkpoints/step_<N>.pt`` and ``checkpoint.pt``
at the end; ``Budget`` says when a training session stops early.
Every checkpoint is a dict with at least ``learner`` (which learner made it),
``config`` (the resolved config as plain data) and ``format`` (this module's version);
writes go to a temporary file first and are renamed into place, so a crash never
leaves a half-written checkpoint.
"""

from __future__ import annotations

import os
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


def atomic_save(obj: Any, path: str | Path) -> None:
    """torch.save to ``path`` via a temporary file in the same directory and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    umask = os.umask(0)
    os.umask(umask)
    try:
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; a checkpoint is an ordinary file
        with os.fdopen(fd, "wb") as f:
            torch.save(obj, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def load_checkpoint(path: str | Path) -> dict:
    """Load a deepcov checkpoint on the CPU; raise CheckpointError with one line if unusable."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {path} does not exist")
    try:
        data = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as err:  # torch raises many kinds for a corrupt file
        raise CheckpointError(f"checkpoint {path} cannot be read ({type(err).__name__})") from None
    if not isinstance(data, dict) or "learner" not in data or "config" not in data:
        raise CheckpointError(f"checkpoint {path} is not a deepcov checkpoint")
    return data


class RunDir:
    """The files of one training run."""

    def __init__(self, root: str | Path):
        self.root = Path(root)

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

    def prepare(self, config: RunConfig, resume: bool) -> None:
        """Create the directory and write the resolved config.

        A fresh run refuses a directory that already holds a run (nothing a user produced
        is overwritten); a resumed run requires one.
        """
        if resume:
            if not self.config_path.is_file():
                raise ValueError(f"--resume: {self.root} holds no run to resume")
            return
        if self.config_path.exists() or self.final_checkpoint.exists():
            raise ValueError(f"run directory {self.root} already holds a run (use --resume or another --run-dir)")
        self.root.mkdir(parents=True, exist_ok=True)
        tmp = self.config_path.with_suffix(".yaml.tmp")
        tmp.write_text(dump_config(config))
        os.replace(tmp, self.config_path)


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
