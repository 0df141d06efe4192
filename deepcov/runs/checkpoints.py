"""Checkpoints shared by every learner: what one holds, how it is written and read.

Every checkpoint is a dict that starts with ``checkpoint_header``: ``learner`` (which learner
made it), ``config`` (the resolved run config as plain data) and ``format`` (this module's
version). Writes go to a temporary file first and are renamed into place, so a crash never
leaves a half-written checkpoint.

Checkpoints are files people download and share, so they hold only tensors and plain
data (dicts, lists, numbers, strings) and are read with ``torch.load(weights_only=True)``:
a file whose pickle asks for anything else (code to run, arbitrary classes) is refused.
"""

from __future__ import annotations

import os
import pickle
import re
import tempfile
from pathlib import Path
from typing import Any

import torch
from pydantic import ValidationError

from deepcov.runs.config import RunConfig
from deepcov.sim.config import WorldConfig
from deepcov.util.errors import error_cause

CHECKPOINT_FORMAT = 1


class CheckpointError(ValueError):
    """A checkpoint that is missing, corrupt or of an unknown kind (one-line message)."""

    def __init__(self, reason: str):
        super().__init__(f"not a valid deepcov checkpoint: {reason}")


def checkpoint_header(config: RunConfig) -> dict:
    """The keys every checkpoint starts with: the learner, its resolved config and the file format."""
    return {"learner": config.learner, "config": config.model_dump(mode="json"), "format": CHECKPOINT_FORMAT}


def temp_prefix(path: Path) -> str:
    return f".{path.name}."


def atomic_save(obj: Any, path: str | Path) -> None:
    """torch.save to ``path`` via a temporary file in the same directory and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=temp_prefix(path), dir=path.parent)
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


def load_resume_checkpoint(path: str | Path, config: RunConfig) -> dict:
    """A periodic checkpoint to resume ``config``'s run from: same learner and world, else CheckpointError.

    (``run_training`` also requires the whole config to equal the run's ``config.yaml``; the
    learner checks that each stored state fits, ``load_state``.)
    """
    data = load_checkpoint(path)
    expect_learner(data, config.learner)
    stored = data["config"].get("world", {}) if isinstance(data["config"], dict) else None
    try:
        world = WorldConfig.from_data(stored)
    except (ValidationError, ValueError):
        raise CheckpointError(f"{path} holds a config whose world is not valid") from None
    if world != config.world:
        raise CheckpointError(f"{path} was written by a run on another world")
    return data
