"""The 3D DQN's settings, grouped as the 2D DQN's are (``env``, ``scenes``, ``collector``, ``buffer``, ``optim``,
``loss``, ``model``, ``logger``); the env group is the off-policy learners' (``deepcov.learners.offpolicy.settings``),
the collector, buffer and optimizer groups are the 2D DQN's own."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, field_validator

from deepcov.learners.dqn.settings import BufferSettings, CollectorSettings, OptimSettings
from deepcov.learners.offpolicy.settings import EnvSettings
from deepcov.runs.config import RunConfig
from deepcov.util import seeding
from deepcov.util.settings import Strict

FAMILIES_3D = ("block", "courtyard", "tower", "arch", "ring", "blob", "house")  # sim3d.families, without its import


Env3DSettings = EnvSettings  # the off-policy learners' own group, as it is


class ScenesSettings(Strict):
    """The training meshes: ``per_family`` of each family, the mesh seeds of family f drawn from (``seed``, the
    index of f): one library for every run seed, and a family's meshes are the same whichever others are
    trained on (leave-one-family-out runs share them). A new mesh and start are drawn for every episode."""

    families: list[str] = Field(list(FAMILIES_3D), min_length=1, description="families trained on (sim3d.families)")
    per_family: int = Field(16, ge=1, description="training meshes of each family")
    seed: int = Field(seeding.TRAIN_3D, description="seed of the training meshes (validation and held-out use others)")

    @field_validator("families")
    @classmethod
    def _known(cls, families):
        unknown = sorted(set(families) - set(FAMILIES_3D))
        if unknown:
            raise ValueError(f"unknown 3D families {unknown} (known: {', '.join(FAMILIES_3D)})")
        return families


class Loss3DSettings(Strict):
    gamma: float = Field(0.97, gt=0, le=1, description="discount")
    loss_function: Literal["l2", "smooth_l1"] = Field("smooth_l1", description="TD loss")
    double_dqn: bool = Field(True, description="the online network picks the next action, the target one values it")
    reward_scale: float = Field(0.1, gt=0, description="rewards are multiplied by this before learning")
    tau: float = Field(0.01, gt=0, le=1, description="SoftUpdate rate per gradient step")


class Model3DSettings(Strict):
    hidden: list[int] = Field([64, 64], min_length=1, description="state trunk widths (ActionInNet)")
    head: int = Field(32, ge=1, description="width of the head applied to every action")


class Logger3DSettings(Strict):
    log_every_frames: int = Field(10_000, ge=1, description="frames between scalar logs")
    val_every_frames: int = Field(50_000, ge=1, description="frames between greedy validations")
    val_cases: int = Field(64, ge=1, description="validation meshes (the training families, their own seed)")
    val_seed: int = Field(seeding.DQN3D_VALIDATION, description="seed of the validation meshes (held-out: another)")
    checkpoint_every_frames: int = Field(100_000, ge=1, description="frames between periodic checkpoints")
    keep_best: bool = Field(True, description="the final checkpoint's model is the best-validated one")


class Expert3DSettings(Strict):
    """A planner as a demonstrator (``deepcov.learners.dqn3d.expert``): ``episodes`` of it from random starts on
    the training meshes, ``pretrain_steps`` on the large-margin loss alone before the first frame, then ``weight``
    times that loss beside the TD loss at every gradient step (0: pretraining only)."""

    planner: Literal["greedy", "cover-then-tour"] = Field("greedy", description="the demonstrating planner")
    episodes: int = Field(0, ge=0, description="demonstration episodes (0: no demonstrator, rewards only)")
    eps: float = Field(0.2, ge=0, le=1, description="fraction of random actions in them (states off its path)")
    horizon: int = Field(100, ge=1, description="steps per demonstration episode at most")
    pretrain_steps: int = Field(0, ge=0, description="gradient steps on the large-margin loss before the first frame")
    weight: float = Field(0.0, ge=0, description="weight of the large-margin loss beside the TD loss")
    margin: float = Field(0.1, gt=0, description="how far below the labelled actions the others must be valued")
    batch_size: int = Field(256, ge=1, description="labelled states per gradient step")


class DQN3DSettings(Strict):
    """Every setting of a 3D DQN run (a key outside its group is refused with its right place)."""

    env: Env3DSettings = Env3DSettings()
    scenes: ScenesSettings = ScenesSettings()
    collector: CollectorSettings = CollectorSettings(
        total_frames=1_000_000, frames_per_batch=128, init_random_frames=5_000, eps_frames=100_000
    )
    buffer: BufferSettings = BufferSettings(buffer_size=200_000, batch_size=256)
    optim: OptimSettings = OptimSettings(lr=1e-3, updates_per_batch=1)
    loss: Loss3DSettings = Loss3DSettings()
    model: Model3DSettings = Model3DSettings()
    logger: Logger3DSettings = Logger3DSettings()
    expert: Expert3DSettings = Expert3DSettings()


def check_run(config: RunConfig) -> None:
    """ValueError (one line) for a run this learner cannot make."""
    s: DQN3DSettings = config.settings
    if s.collector.frames_per_batch % s.env.num_envs:
        raise ValueError(
            f"settings.collector.frames_per_batch {s.collector.frames_per_batch} is not a multiple of "
            f"settings.env.num_envs {s.env.num_envs}"
        )
    if s.buffer.checkpoint_buffer:
        raise ValueError("settings.buffer.checkpoint_buffer: the 3D DQN refills its buffer on resume")
