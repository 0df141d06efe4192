"""The settings of TD3 and SAC in the continuous-action 3D world (continuous3d.md §7): the 2D continuous learners'
groups (``deepcov.learners.continuous.settings``), the 3D DQN's training meshes (``scenes``) and validation
(``logger``), and a 3D planner as the demonstrator (``expert``)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from deepcov.learners.continuous import settings as c
from deepcov.learners.dqn3d.settings import Logger3DSettings, ScenesSettings
from deepcov.learners.offpolicy import settings as base
from deepcov.runs.config import RunConfig
from deepcov.util.settings import Strict


class Env3DSettings(base.EnvSettings):
    """The batched env (``Continuous3DTorchRLEnv``); its observation is the 3D learner's look-ahead and the offset."""

    num_envs: int = Field(32, ge=1, description="environments stepped together by the batched env")


class Model3DSettings(c.ModelSettings):
    """The actor and the critics; an anchored actor's scorer is the 3D DQN's ``ActionInNet``."""

    scorer_hidden: list[int] = Field([64, 64], min_length=1, description="anchored: the scorer's state trunk widths")
    init_from: str | None = Field(
        None, description="anchored: a dqn3d checkpoint (a shipped name or a path) whose Q-network starts the scorer"
    )


class Expert3DSettings(c.CloningSettings):
    """A 3D planner as a demonstrator: ``episodes`` of it from random starts on the training meshes (a fraction
    ``eps`` of random actions), every state labelled with its actions (``dqn3d.expert.Demonstrations3D``); every
    actor step adds ``weight`` times the behaviour-cloning loss of continuous.md §7 on ``batch_size`` of them, after
    ``pretrain_steps`` actor steps on it alone."""

    planner: Literal["greedy", "cover-then-tour"] = Field("greedy", description="the demonstrating planner")
    episodes: int = Field(0, ge=0, description="demonstration episodes (0: no demonstrations)")
    horizon: int = Field(100, ge=1, description="steps per demonstration episode at most")


class _Common3D(Strict):
    env: Env3DSettings = Env3DSettings()
    scenes: ScenesSettings = ScenesSettings()
    collector: c.FrameSettings = c.FrameSettings()
    buffer: c.BufferSettings = c.BufferSettings()
    optim: c.OptimSettings = c.OptimSettings()
    model: Model3DSettings = Model3DSettings()
    logger: Logger3DSettings = Logger3DSettings()
    expert: Expert3DSettings = Expert3DSettings()

    @model_validator(mode="after")
    def _consistent(self):
        base.check_batches(self)
        return self


class TD33DSettings(_Common3D):
    """TD3 with TorchRL's ``TD3Loss`` in the continuous 3D world."""

    loss: c.TD3LossSettings = c.TD3LossSettings()


class SAC3DSettings(_Common3D):
    """SAC with TorchRL's ``SACLoss`` in the continuous 3D world."""

    loss: c.SACLossSettings = c.SACLossSettings()


def check_run(config: RunConfig) -> None:
    """ValueError (one line) for what the continuous 3D world cannot run (uneven tilt levels, a scorer checkpoint
    that does not fit), before anything is written."""
    from deepcov.learners.dqn3d.training import world_config
    from deepcov.sim3d.continuous import tilt_step

    tilt_step(world_config(config))
    if config.settings.buffer.checkpoint_buffer:
        raise ValueError("settings.buffer.checkpoint_buffer: the 3D continuous learners refill their buffer on resume")
    if config.settings.model.init_from is not None:
        from deepcov.learners.continuous3d.training import dqn3d_scorer_weights

        dqn3d_scorer_weights(config.settings.model.init_from, config)
