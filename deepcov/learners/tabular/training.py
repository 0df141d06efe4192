"""The tabular learner's entry point: train into a run directory, resume, checkpoint.

The algorithm itself reads top to bottom in ``qlearning``.
"""

from __future__ import annotations

import time

import numpy as np
import torch
from tqdm import tqdm

from deepcov.learners.base import TrainResult
from deepcov.learners.tabular.policy import dense_table
from deepcov.learners.tabular.qlearning import Hooks, Trainer
from deepcov.learners.tabular.settings import check_run
from deepcov.runs.checkpoints import (
    CheckpointError,
    load_resume_checkpoint,
    save_checkpoint,
)
from deepcov.runs.config import RunConfig
from deepcov.runs.metrics import VALIDATION_KEYS, MetricsLogger
from deepcov.runs.rundir import Budget, RunDir
from deepcov.sim.transitions import TransitionTable
from deepcov.util.interrupt import deferred_interrupt


def train(
    config: RunConfig, run: RunDir, *, resume: bool = False, device: str | None = None, budget: Budget | None = None
) -> TrainResult:
    """Train the tabular learner into ``run`` (world.md §8) until ``settings.episodes`` or the ``budget`` ends;
    ``resume`` continues its last periodic checkpoint. The final checkpoint keeps the last table.
    Ctrl-C stops between two episodes (KeyboardInterrupt) with the last periodic checkpoint intact."""
    check_run(config)
    owned = run.prepare(config, resume)  # run_training has done it already (then a no-op)
    try:
        with deferred_interrupt() as interrupt:
            return _train(config, run, resume, device or "cpu", budget, interrupt)
    finally:
        if owned:
            run.release()


def _train(config: RunConfig, run: RunDir, resume: bool, device: str, budget: Budget | None, interrupt) -> TrainResult:
    from deepcov.figures.training import plot_training

    torch.set_num_threads(config.settings.threads)
    if config.settings.mode == "sequential" and TransitionTable.fits(config.world):
        if device != "cpu":
            tqdm.write("sequential mode on tabulated dynamics runs on the CPU (a Python loop over host memory)")
        device = "cpu"
    trainer = Trainer(config, device)
    trainer.budget = budget or Budget()
    latest = run.latest_checkpoint() if resume else None
    if latest is not None:
        state = _training_part(load_resume_checkpoint(latest, config))
        try:
            trainer.load_training_state(state)
        except (KeyError, TypeError, ValueError, RuntimeError, AttributeError) as err:
            raise CheckpointError(f"{latest}: its training state does not fit this learner ({err})") from None
    # A resumed run drops the events an interrupted one logged after its last checkpoint.
    with MetricsLogger(run.root, purge_step=trainer.env_steps + 1 if resume else None) as logger:
        if latest is None:
            logger.hyperparameters(config)
        hooks = Hooks(trainer, run, logger, interrupt)
        started, steps0 = time.perf_counter(), trainer.env_steps
        try:
            trainer.run(hooks)
            summary = hooks.finish(trainer)
        finally:
            hooks.close()
        seconds = time.perf_counter() - started
        validation = {k: summary[k] for k in VALIDATION_KEYS}
        episodes = trainer.log.arrays(trainer.episode)
        np.savez_compressed(run.root / "episodes.npz", **episodes)
        timing = dict(train_s=seconds, **trainer.timing)
        final = trainer.checkpoint(final=True, train_seconds=seconds, timing=timing, validation=validation)
        save_checkpoint(final, run.final_checkpoint, trainer.env_steps)
        plot_training(episodes, run.root, not config.world.fixed, config.settings.gamma, config.world)
        rate = (trainer.env_steps - steps0) / max(seconds, 1e-9)
        logger.text("timing", f"{seconds:.1f} s, {rate:.0f} env steps/s, {trainer.episode} episodes")
    return TrainResult(steps=trainer.env_steps, validation=validation)


def _training_part(data: dict) -> dict:
    if not isinstance(data.get("training"), dict) or not isinstance(data.get("table"), dict):
        raise CheckpointError("the latest periodic checkpoint holds no training state")
    try:
        return dict(q=dense_table(data["table"]), **data["training"])
    except (KeyError, TypeError, RuntimeError, IndexError) as err:
        raise CheckpointError(f"its Q table is malformed ({type(err).__name__})") from None
