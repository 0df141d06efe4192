"""The 3D tabular reference's entry point: train into a run directory, resume, checkpoint.

The algorithm itself reads top to bottom in ``qlearning``; the progress bar, validations and periodic
checkpoints are the 2D tabular learner's (``deepcov.learners.tabular.qlearning.Hooks``).
"""

from __future__ import annotations

import time

import numpy as np
import torch

from deepcov.learners.base import TrainResult
from deepcov.learners.tabular.qlearning import Hooks
from deepcov.learners.tabular3d.qlearning import Trainer
from deepcov.learners.tabular3d.settings import check_run
from deepcov.runs.checkpoints import CheckpointError, load_checkpoint, save_checkpoint
from deepcov.runs.config import RunConfig
from deepcov.runs.metrics import VALIDATION_KEYS, MetricsLogger
from deepcov.runs.rundir import Budget, RunDir
from deepcov.util.interrupt import deferred_interrupt


class Hooks3D(Hooks):
    """The 2D learner's hooks, with the table's size and the policy's fallbacks logged at every validation."""

    def interval(self, t: Trainer) -> dict:
        summary = super().interval(t)
        self.logger.writer.add_scalar("charts/table_rows", summary["table_rows"], t.env_steps)
        self.logger.writer.add_scalar("validation/fallbacks", summary["fallbacks"], t.env_steps)
        return summary


def train(
    config: RunConfig, run: RunDir, *, resume: bool = False, device: str | None = None, budget: Budget | None = None
) -> TrainResult:
    """Train the 3D tabular reference into ``run`` until ``settings.episodes`` or the ``budget`` ends;
    ``resume`` continues its last periodic checkpoint. Ctrl-C stops between two batched steps that finish
    episodes (KeyboardInterrupt) with the last periodic checkpoint intact."""
    check_run(config)
    owned = run.prepare(config, resume)
    try:
        with deferred_interrupt() as interrupt:
            return _train(config, run, resume, device or "cpu", budget, interrupt)
    finally:
        if owned:
            run.release()


def _train(config: RunConfig, run: RunDir, resume: bool, device: str, budget: Budget | None, interrupt) -> TrainResult:
    torch.set_num_threads(config.settings.threads)
    trainer = Trainer(config, device)
    trainer.budget = budget or Budget()
    latest = run.latest_checkpoint() if resume else None
    if latest is not None:
        data = load_checkpoint(latest)
        if data.get("learner") != "tabular3d" or not isinstance(data.get("training"), dict):
            raise CheckpointError(f"{latest} holds no tabular3d training state")
        if data.get("case", {}).get("fingerprint") != trainer.fingerprint:
            raise CheckpointError(f"{latest} was written on another case")
        try:
            trainer.load_training_state(data["table"], data["training"])
        except (KeyError, TypeError, ValueError, RuntimeError, IndexError) as err:
            raise CheckpointError(f"{latest}: its training state does not fit this learner ({err})") from None
    with MetricsLogger(run.root, purge_step=trainer.env_steps + 1 if resume else None) as logger:
        if latest is None:
            logger.hyperparameters(config)
        hooks = Hooks3D(trainer, run, logger, interrupt)
        started, steps0 = time.perf_counter(), trainer.env_steps
        try:
            trainer.run(hooks)
            summary = hooks.finish(trainer)
        finally:
            hooks.close()
        seconds = time.perf_counter() - started
        validation = {k: summary[k] for k in VALIDATION_KEYS}
        np.savez_compressed(run.root / "episodes.npz", **trainer.log.arrays(trainer.episode))
        table = dict(rows=trainer.table.rows, bytes=trainer.table.nbytes, keys=trainer.tables.n_keys)
        timing = dict(train_s=seconds, **trainer.timing)
        final = trainer.checkpoint(
            final=True, train_seconds=seconds, timing=timing, validation=validation, table_size=table
        )
        save_checkpoint(final, run.final_checkpoint, trainer.env_steps)
        rate = (trainer.env_steps - steps0) / max(seconds, 1e-9)
        logger.text(
            "timing",
            f"{seconds:.1f} s, {rate:.0f} env steps/s, {trainer.episode} episodes; table {table['rows']} rows "
            f"({table['bytes'] / 1e6:.1f} MB) of {table['keys']} states",
        )
    return TrainResult(steps=trainer.env_steps, validation=validation)
