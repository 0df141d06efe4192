"""The one off-policy training loop: collect, replay, update, log, validate, checkpoint, until the budget ends.

A learner (``OffPolicyLearner``) brings only what is its own: its world and how it steps it into transitions
(``collect``), its losses on a replayed sample (``update``), its validation cases (``validate``) and the parts
of its checkpoints. ``train`` owns the rest, the same for every learner: the frame budget and time limit
(``Budget``), writing transitions to the replay buffer and when sampling starts, the gradient steps per batch,
validation every ``val_every_frames`` with the best-checkpoint rule (``deepcov.eval.scoring.better``),
periodic atomic checkpoints and ``--resume``, TensorBoard scalars, the progress bar, the divergence check
(``save_checkpoint`` refuses non-finite weights: Diverged) and Ctrl-C between two steps.

Nothing here knows a Q-value or an ε: a continuous-action learner plugs in with its own hooks.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import torch
from tqdm import tqdm

from deepcov.eval.scoring import better
from deepcov.learners.base import TrainResult
from deepcov.runs.checkpoints import CheckpointError, checkpoint_header, load_resume_checkpoint, save_checkpoint
from deepcov.runs.config import RunConfig
from deepcov.runs.metrics import MetricsLogger
from deepcov.runs.rundir import Budget, RunDir
from deepcov.runs.train_stats import TrainingStats
from deepcov.util.devices import resolve_device
from deepcov.util.interrupt import deferred_interrupt
from deepcov.util.seeding import stream_seed


@dataclass
class Collected:
    """One batch of experience: ``frames`` environment steps, the ``transitions`` to replay (written in order),
    and the finished episodes' returns and lengths (tensors, for the episode charts)."""

    frames: int
    transitions: list = field(default_factory=list)
    returns: list[torch.Tensor] = field(default_factory=list)
    lengths: list[torch.Tensor] = field(default_factory=list)

    @classmethod
    def of_batch(cls, batch) -> Collected:
        """A Collector's batch: its frames and the returns and lengths of the episodes that ended in it (the env
        sums ``episode_reward`` and counts ``steps``); the caller adds the transitions."""
        done = batch["next", "done"].squeeze(-1)
        returns = [batch["next", "episode_reward"].squeeze(-1)[done]]
        return cls(batch.numel(), returns=returns, lengths=[batch["next", "steps"].squeeze(-1)[done]])


@dataclass(frozen=True)
class Warmup:
    """Gradient steps begin once the run has made ``frames`` steps and the buffer holds ``transitions``."""

    frames: int = 0
    transitions: int = 0

    @classmethod
    def of(cls, s, resumed: dict | None, buffer) -> Warmup:
        """A collector learner's warmup from its settings ``s``: ``collector.init_random_frames`` transitions (at
        least a ``buffer.batch_size``); a run resumed without its replay buffer (``resumed``: the checkpoint)
        learns again once a batch has refilled it."""
        learn_after = s.collector.init_random_frames
        if resumed is not None and "buffer" not in resumed:
            learn_after = min(len(buffer) + s.collector.frames_per_batch, learn_after)
        return cls(transitions=max(learn_after, s.buffer.batch_size))


class OffPolicyLearner:
    """The hooks ``train`` calls, with do-nothing defaults: a learner overrides what it has.

    Attributes: ``name`` (the progress bar's), ``buffer`` (a TorchRL ReplayBuffer: ``extend`` and ``sample``),
    ``warmup``, ``summary_keys`` (the validation entries logged and kept in the final checkpoint), ``ratio_key``
    (the summary's ratio ``better`` compares), ``setup_s`` (set-up seconds that count against the time limit),
    ``validate_first`` (validate once before the first frame, e.g. a pretrained network)."""

    name = "learner"
    buffer: Any = None
    warmup = Warmup()
    summary_keys: tuple[str, ...] = ()
    ratio_key = "ratio_to_optimal"
    setup_s = 0.0
    validate_first = False

    def load_state_dict(self, data: dict) -> None:
        """Resume: load a periodic checkpoint's parts (``state_dict``'s, ``periodic_state``'s) before ``start``."""

    def start(self, frames: int, end: int) -> None:
        """Just before the first batch: the run is at ``frames`` and ends at ``end``."""

    def collect(self, frames: int) -> Collected:
        """Step the world for one batch (the run is at ``frames`` before it)."""
        raise NotImplementedError

    def update(self, sample, frames: int) -> dict[str, torch.Tensor]:
        """One gradient step on a replayed ``sample``; the losses to log, by name."""
        raise NotImplementedError

    def on_frames(self, frames: int) -> None:
        """After a batch's gradient steps, at ``frames``: schedules (exploration, DAgger), the acting weights."""

    def exploration(self) -> float | None:
        """The exploration rate to chart (``charts/epsilon``), or None."""
        return None

    def validate(self) -> dict:
        """The greedy policy's summary on the validation cases (``summary_keys``, ``ratio_key``...)."""
        raise NotImplementedError

    def after_validation(self, frames: int, logger: MetricsLogger) -> None:
        """After the validation check of a batch, e.g. a figure now and then."""

    def weights(self) -> dict:
        """The policy's weights (what the best-validated copy keeps)."""
        raise NotImplementedError

    def state_dict(self) -> dict:
        """The checkpoint's learner parts: ``model`` (``weights``), loss, optimizer, RNG states..."""
        raise NotImplementedError

    def periodic_state(self) -> dict:
        """What a periodic checkpoint holds beyond ``state_dict`` (episodes in flight, the replay buffer)."""
        return {}

    def stop(self) -> None:
        """After the last batch (collectors shut down)."""

    def finished(self, history: list[dict], run: RunDir) -> None:
        """After the final checkpoint is written (e.g. the learning-curve figure)."""


@dataclass(frozen=True)
class Schedule:
    """The loop's settings, read from a learner's ``collector``, ``optim`` and ``logger`` groups."""

    total_frames: int
    time_limit_s: float | None
    updates_per_batch: int
    log_every: int
    val_every: int
    checkpoint_every: int
    keep_best: bool

    @classmethod
    def of(cls, s) -> Schedule:
        c, lg = s.collector, s.logger
        return cls(
            c.total_frames,
            c.time_limit_s,
            s.optim.updates_per_batch,
            lg.log_every_frames,
            lg.val_every_frames,
            lg.checkpoint_every_frames,
            lg.keep_best,
        )


def train(
    config: RunConfig,
    run: RunDir,
    make: Callable[[RunConfig, str, bool], OffPolicyLearner],
    *,
    resume: bool = False,
    device: str | None = None,
    budget: Budget | None = None,
) -> TrainResult:
    """Train ``make(config, device, resume)``'s learner into ``run`` until ``total_frames``, ``time_limit_s`` or
    the ``budget`` ends; ``resume`` continues its last periodic checkpoint. ``device`` (None: ``env.device``).
    Ctrl-C stops between two steps (KeyboardInterrupt) with the last periodic checkpoint intact."""
    env = config.settings.env
    device = resolve_device(device or env.device, "--device" if device else "settings.env.device")
    owned = run.prepare(config, resume)  # run_training has done it already (then a no-op)
    try:
        with deferred_interrupt() as interrupt, contextlib.ExitStack() as cleanup:
            torch.set_num_threads(env.threads)
            torch.manual_seed(stream_seed(config.seed, "torch"))
            learner = make(config, device, resume)
            return _loop(config, run, learner, resume, budget or Budget(), interrupt, cleanup)
    finally:
        if owned:
            run.release()


def _loop(config, run: RunDir, learner: OffPolicyLearner, resume, budget: Budget, interrupt, cleanup) -> TrainResult:
    sch = Schedule.of(config.settings)
    frames, history, best = 0, [], None
    if resume:
        frames, history, best = _restore(run, config, learner)
    # a resumed run drops the events an interrupted one logged after its last checkpoint
    logger = MetricsLogger(run.root, purge_step=frames + 1 if resume else None)
    if not resume:
        logger.hyperparameters(config)
    end = min(sch.total_frames, budget.frames or sch.total_frames)  # environment steps of this run
    learner.start(frames, end)
    bar = tqdm(total=end, initial=frames, unit="frame", dynamic_ncols=True, desc=learner.name)
    cleanup.callback(bar.close)  # also when interrupted: the bar ends before the command's last line
    stats = TrainingStats()
    t_start = time.perf_counter() - learner.setup_s

    def out_of_time() -> bool:
        limit = sch.time_limit_s
        return budget.spent(frames) or limit is not None and time.perf_counter() - t_start > limit

    def validate() -> None:
        nonlocal best
        summary = learner.validate()
        history.append(dict(frames=frames, wall_s=time.perf_counter() - t_start, **summary))
        if better(summary, best and best["summary"], ratio=learner.ratio_key):
            best = dict(summary=history[-1], model={k: v.clone() for k, v in learner.weights().items()})
        logger.scalars(frames, "validation", {k: summary.get(k) for k in learner.summary_keys})
        ratio = summary[learner.ratio_key]
        bar.set_postfix(success=f"{summary['success_rate']:.3f}", ratio="-" if ratio is None else f"{ratio:.3f}")

    def checkpoint() -> dict:
        return dict(**checkpoint_header(config), **learner.state_dict(), frames=frames, history=history, best=best)

    if learner.validate_first and not resume:
        validate()
    next_log, next_val, next_ckpt = (after(frames, n) for n in (sch.log_every, sch.val_every, sch.checkpoint_every))
    while frames < end and not out_of_time():
        interrupt.check()
        t0 = time.perf_counter()
        got = learner.collect(frames)
        t1 = time.perf_counter()
        frames += got.frames
        for returns, lengths in zip(got.returns, got.lengths, strict=True):
            stats.episodes(returns, lengths)
        for transitions in got.transitions:
            learner.buffer.extend(transitions)
        if frames >= learner.warmup.frames and len(learner.buffer) >= learner.warmup.transitions:
            for _ in range(sch.updates_per_batch):
                interrupt.check()
                for name, value in learner.update(learner.buffer.sample(), frames).items():
                    stats.loss(name, value)
        learner.on_frames(frames)
        stats.timing(got.frames, t1 - t0, time.perf_counter() - t1)
        bar.update(min(got.frames, bar.total - bar.n))  # the last batch may run past the end: the bar ends at it
        if frames >= next_log:
            next_log = after(frames, sch.log_every)
            stats.log(logger, frames, learner.exploration())
        if frames >= next_val or frames >= end or out_of_time():
            next_val = after(frames, sch.val_every)
            validate()
        learner.after_validation(frames, logger)
        if frames >= next_ckpt and frames < end:
            next_ckpt = after(frames, sch.checkpoint_every)
            data = checkpoint()
            data["wall_s"] = budget.elapsed()  # this session's time so far, set-up included (benchmarks/dqn_speed.py)
            data.update(learner.periodic_state())
            save_checkpoint(data, run.periodic_checkpoint(frames), frames)
            logger.flush()  # what the checkpoint says was logged is on disk
            run.checkpointed(run.periodic_checkpoint(frames), frames)
    if not history or history[-1]["frames"] != frames:
        validate()  # the budget ended between two validations
    bar.close()
    learner.stop()
    final = checkpoint()
    final["wall_s"] = budget.elapsed()
    kept = history[-1]
    if sch.keep_best and best is not None:
        final.update(model=best["model"], model_last=final["model"], selected=best["summary"])
        kept = best["summary"]
    final["validation"] = {k: kept[k] for k in learner.summary_keys}
    save_checkpoint(final, run.final_checkpoint, frames)
    learner.finished(history, run)
    logger.close()
    return TrainResult(steps=frames, validation=final["validation"])


def _restore(run: RunDir, config: RunConfig, learner: OffPolicyLearner) -> tuple[int, list, dict | None]:
    """The last periodic checkpoint into the learner; its frames, validation history and best weights."""
    path = run.latest_checkpoint()
    if path is None:
        raise ValueError(f"--resume: {run.root} holds no periodic checkpoint")
    data = load_resume_checkpoint(path, config)
    learner.load_state_dict(data)
    try:
        return int(data["frames"]), list(data["history"]), data.get("best")
    except (KeyError, TypeError, ValueError) as err:
        raise CheckpointError(f"its training progress is malformed ({type(err).__name__})") from None


def after(frames: int, every: int) -> int:
    """The first multiple of ``every`` past ``frames`` (when a schedule is next due)."""
    return (frames // every + 1) * every
