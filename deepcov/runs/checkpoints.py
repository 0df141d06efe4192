"""Checkpoints shared by every learner: what one holds, how it is written and read.

Every checkpoint is a dict that starts with ``checkpoint_header``: ``learner`` (which learner
made it), ``config`` (the resolved run config as plain data) and ``format`` (this module's
version). Writes go to a temporary file first and are renamed into place, so a crash never
leaves a half-written checkpoint.

Checkpoints are files people download and share, so they hold only tensors and plain
data (dicts, lists, numbers, strings) and are read with ``torch.load(weights_only=True)``:
a file whose pickle asks for anything else (code to run, arbitrary classes) is refused.

A checkpoint is checked before it is used (``load_checkpoint``): its header, its format, and every
floating-point tensor finite (``nonfinite``); the learner then checks that each stored state fits
its network and the world (``load_state``). ``save_checkpoint`` runs the same finiteness check when
a run writes one, so a run whose weights went NaN stops (``Diverged``) and keeps its last good file.
"""

from __future__ import annotations

import os
import pickle
import re
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import torch
from pydantic import ValidationError

from deepcov.runs.config import RunConfig
from deepcov.sim.config import WorldConfig
from deepcov.util.errors import WorkFailed, error_cause

CHECKPOINT_FORMAT = 1
# parts of a checkpoint that only a resumed run restores, whose tensors may hold unwritten slots
UNCHECKED = ("buffer", "run_state")


class CheckpointError(ValueError):
    """A checkpoint that is missing, corrupt or of an unknown kind (one-line message)."""

    def __init__(self, reason: str):
        super().__init__(f"not a valid deepcov checkpoint: {reason}")


class Diverged(WorkFailed):
    """A run whose weights went non-finite: the checkpoint it was about to write is refused."""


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


def tensors(tree: Any, prefix: str = "") -> Iterator[tuple[str, torch.Tensor]]:
    """Every tensor of nested dicts and lists, by dotted path (``model.q_net.0.weight``)."""
    if isinstance(tree, torch.Tensor):
        yield prefix, tree
    elif isinstance(tree, dict):
        for key, sub in tree.items():
            yield from tensors(sub, f"{prefix}.{key}" if prefix else str(key))
    elif isinstance(tree, (list, tuple)):
        for i, sub in enumerate(tree):
            yield from tensors(sub, f"{prefix}.{i}" if prefix else str(i))


def nonfinite(data: dict) -> tuple[str, int] | None:
    """The first floating-point tensor of a checkpoint (``UNCHECKED`` parts aside) with NaN or infinite
    values, as (dotted name, how many), or None when every one is finite."""
    for key, part in data.items():
        if key in UNCHECKED:
            continue
        for name, t in tensors(part, str(key)):
            if (t.is_floating_point() or t.is_complex()) and t.numel():
                bad = int((~torch.isfinite(t)).sum())
                if bad:
                    return name, bad
    return None


def save_checkpoint(data: dict, path: str | Path, step: int) -> None:
    """``atomic_save`` of a checkpoint a run wrote at ``step`` (environment steps or episodes), after the
    check ``load_checkpoint`` makes: Diverged (one line, naming the step) when a weight is not finite, and
    nothing is written, so the run's last good checkpoint is the latest one."""
    bad = nonfinite(data)
    if bad is not None:
        raise Diverged(
            f"training diverged by step {step}: weight {bad[0]} has {bad[1]} non-finite values; "
            f"{Path(path).name} was not written (the last good checkpoint is kept)"
        )
    atomic_save(data, path)


def load_checkpoint(path: str | Path) -> dict:
    """Load a deepcov checkpoint on the CPU without running any of its code.

    Only tensors and plain data are unpickled (``weights_only=True``). Raises
    CheckpointError ("not a valid deepcov checkpoint: ...", one line) for a missing,
    unreadable or unsafe file, one without ``learner`` (a name), ``config`` (a mapping) and
    ``format`` (one this release reads), or one with a non-finite weight
    (``FILE: weight model.0.weight has 5 non-finite values``).
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path} does not exist")
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except OSError as err:
        if err.filename is not None:
            raise  # unreadable (permissions, I/O): the command's one-line OS error
        raise CheckpointError(f"{path} cannot be read ({err.strerror or err}: truncated or corrupt)") from None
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
    if not isinstance(data["learner"], str) or not isinstance(data["config"], dict):
        raise CheckpointError(f"{path} has a learner that is not a name or a config that is not a mapping")
    bad = nonfinite(data)
    if bad is not None:
        raise CheckpointError(f"{path}: weight {bad[0]} has {bad[1]} non-finite values")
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
    stored = data["config"].get("world", {})
    try:
        world = WorldConfig.from_data(stored)
    except (ValidationError, ValueError):
        raise CheckpointError(f"{path} holds a config whose world is not valid") from None
    if world != config.world:
        raise CheckpointError(f"{path} was written by a run on another world")
    return data
