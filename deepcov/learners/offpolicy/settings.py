"""The settings groups of the off-policy learners, once: where the environments run (``EnvSettings``), the frames
(``FrameSettings``) and their ε-greedy exploration (``CollectorSettings``), the replay buffer (``BufferSettings``)
and Adam (``OptimSettings``).
A learner subclasses a group for its own defaults or an extra field (the 2D DQN's observation, lr decay)."""

from __future__ import annotations

from pydantic import Field, model_validator

from deepcov.util import seeding
from deepcov.util.settings import Strict


class EnvSettings(Strict):
    """The batched environments and where everything runs."""

    num_envs: int = Field(64, ge=1, description="environments stepped together by the batched env")
    device: str = Field("cpu", description="torch device of env, networks and buffer (cpu, cuda)")
    threads: int = Field(1, ge=1, le=256, description="torch.set_num_threads during training")


class FrameSettings(Strict):
    """How many frames, in which batches."""

    total_frames: int = Field(2_000_000, ge=1, description="environment steps of the whole run")
    time_limit_s: float | None = Field(
        None, gt=0, description="stop after this wall time in one session (null: none; runs then depend on the machine)"
    )
    frames_per_batch: int = Field(256, ge=1, description="frames per collector batch (a multiple of env.num_envs)")
    init_random_frames: int = Field(10_000, ge=0, description="uniformly random frames before learning starts")


class CollectorSettings(FrameSettings):
    """How many frames, in which batches, with which exploration (ε-greedy)."""

    eps_init: float = Field(1.0, ge=0, le=1, description="initial ε of ε-greedy")
    eps_end: float = Field(0.02, ge=0, le=1, description="final ε")
    eps_frames: int = Field(500_000, ge=1, description="frames over which ε is annealed linearly")

    @model_validator(mode="after")
    def _eps_order(self):
        if self.eps_end > self.eps_init:
            raise ValueError(f"eps_end {self.eps_end} is above eps_init {self.eps_init}")
        return self


class BufferSettings(Strict):
    """The replay buffer (uniform sampling)."""

    buffer_size: int = Field(200_000, ge=1, description="replay capacity in transitions")
    batch_size: int = Field(256, ge=1, description="transitions per gradient step")


class LoggerSettings(Strict):
    """Scalar logs, validations and checkpoints (what the loop's schedule reads)."""

    log_every_frames: int = Field(10_000, ge=1, description="frames between scalar logs")
    val_every_frames: int = Field(100_000, ge=1, description="frames between greedy validations")
    val_cases: int = Field(128, ge=1, description="validation cases")
    val_seed: int = Field(seeding.DQN_VALIDATION, description="seed of the validation cases (held-out uses another)")
    checkpoint_every_frames: int = Field(200_000, ge=1, description="frames between periodic checkpoints")
    keep_best: bool = Field(
        True, description="the final checkpoint's model is the best-validated one (model_last: the last weights)"
    )


def check_batches(s) -> None:
    """ValueError (one line) when ``collector.frames_per_batch`` is not a multiple of ``env.num_envs``."""
    per_batch, n = s.collector.frames_per_batch, s.env.num_envs
    if per_batch % n:
        raise ValueError(f"collector.frames_per_batch {per_batch} is not a multiple of env.num_envs {n}")


class OptimSettings(Strict):
    """Adam."""

    lr: float = Field(5e-4, gt=0, description="Adam learning rate")
    updates_per_batch: int = Field(8, ge=1, description="gradient steps per collector batch")
    max_grad_norm: float = Field(10.0, gt=0, description="gradient-norm clip")
