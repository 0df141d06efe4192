"""Every hyper-parameter of the continuous-action learners, grouped as TorchRL's own configs are: ``SACSettings``
and ``TD3Settings`` share every group but ``loss``; ``PPOSettings`` has its own frames, buffer, optim and loss.
``check_run`` refuses what the continuous world cannot run."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from deepcov.learners.offpolicy import settings as base
from deepcov.runs.config import RunConfig
from deepcov.sim.world import bytes_per_env
from deepcov.util.limits import check_memory
from deepcov.util.settings import Strict


class EnvSettings(base.EnvSettings):
    """The batched continuous-action env (``deepcov.envs.torchrl_continuous``) and where everything runs."""

    num_envs: int = Field(32, ge=1, description="environments stepped together by the batched env")
    observation: Literal["plain", "points", "rich", "after", "after_points"] = Field(
        "after", description="observation builder (deepcov.sim.observations), read by the actor and the critics"
    )


class FrameSettings(base.FrameSettings):
    """How many frames, in which batches (exploration is the actor's own: SAC samples, TD3 adds noise)."""

    total_frames: int = Field(300_000, ge=1, description="environment steps of the whole run")
    frames_per_batch: int = Field(128, ge=1, description="frames per collector batch (a multiple of env.num_envs)")
    init_random_frames: int = Field(5_000, ge=0, description="uniformly random actions before learning starts")


class BufferSettings(base.BufferSettings):
    """The replay buffer (uniform sampling)."""

    buffer_size: int = Field(300_000, ge=1, description="replay capacity in transitions")
    checkpoint_buffer: bool = Field(False, description="store the replay buffer in periodic checkpoints")


class OptimSettings(base.OptimSettings):
    """Adam for the actor, the critics (and SAC's temperature)."""

    lr: float = Field(3e-4, gt=0, description="Adam learning rate of the critics")
    actor_lr: float = Field(3e-4, gt=0, description="Adam learning rate of the actor (and SAC's temperature)")
    updates_per_batch: int = Field(32, ge=1, description="gradient steps per collector batch")
    scorer_lr: float = Field(
        3e-4, ge=0, description="anchored: Adam learning rate of the lattice scorer (0: frozen; the residual learns)"
    )
    actor_delay_frames: int = Field(
        0, ge=0, description="frames before the actor's first step: the critics learn first (a pretrained actor)"
    )


class ModelSettings(Strict):
    """The actor and the two critics (MLPs over the observation and the action)."""

    hidden: list[int] = Field([256, 256], min_length=1, description="hidden widths of the actor and the critics")
    actor: Literal["mlp", "anchored"] = Field(
        "mlp",
        description="mlp over the observation, or anchored: the softmax of the lattice actions' scores (the DQN's "
        "action_in network) over their actions, plus a learned residual (networks.AnchoredActor)",
    )
    scorer_hidden: list[int] = Field([256, 256], min_length=1, description="anchored: the action_in trunk's widths")
    scorer_head: int = Field(32, ge=1, description="anchored: the action_in per-action head's width")
    temperature: float = Field(0.02, gt=0, description="anchored: softmax temperature over the lattice scores")
    residual: float = Field(0.25, ge=0, le=2, description="anchored: the residual's largest size in the unit box")
    init_from: str | None = Field(
        None,
        description="anchored: a DQN checkpoint (a shipped name or a path) whose Q-network starts the scorer; its "
        "observation, network (action_in), hidden and head must be the scorer's",
    )

    @model_validator(mode="after")
    def _anchored_only(self):
        if self.actor == "mlp" and self.init_from is not None:
            raise ValueError("model.init_from needs model.actor anchored (it starts the lattice scorer)")
        return self


class CriticLossSettings(Strict):
    """What SAC's and TD3's losses share: the discount, the reward scale, the target networks' rate, the critic loss."""

    gamma: float = Field(0.99, gt=0, le=1, description="discount")
    reward_scale: float = Field(0.1, gt=0, description="rewards are multiplied by this before learning")
    tau: float = Field(0.005, gt=0, le=1, description="SoftUpdate rate of the target networks per gradient step")
    loss_function: Literal["l2", "smooth_l1"] = Field("l2", description="critic loss")


class SACLossSettings(CriticLossSettings):
    """TorchRL's ``SACLoss`` (two critics, target critics by ``SoftUpdate``, learned temperature)."""

    alpha_init: float = Field(0.1, gt=0, description="initial temperature")
    fixed_alpha: bool = Field(False, description="keep the temperature at alpha_init")
    target_entropy: float | Literal["auto"] = Field("auto", description="target entropy ('auto': -action dims)")


class TD3LossSettings(CriticLossSettings):
    """TorchRL's ``TD3Loss`` (two critics, target actor and critics by ``SoftUpdate``, delayed actor)."""

    policy_noise: float = Field(0.2, ge=0, description="std of the target policy's smoothing noise (unit box)")
    noise_clip: float = Field(0.5, ge=0, description="the smoothing noise is clipped to +- this")
    policy_delay: int = Field(2, ge=1, description="critic steps per actor step")
    exploration_std: float = Field(0.2, ge=0, description="std of the Gaussian noise on the acting actions")
    exploration_std_end: float = Field(0.05, ge=0, description="the noise std at the end of total_frames (linear)")


class LoggerSettings(base.LoggerSettings):
    """Scalar logs, deterministic validations on (object, start cell) cases, and checkpoints."""

    log_every_frames: int = Field(5_000, ge=1, description="frames between scalar logs")
    val_every_frames: int = Field(25_000, ge=1, description="frames between deterministic validations")
    checkpoint_every_frames: int = Field(50_000, ge=1, description="frames between periodic checkpoints")


class CloningSettings(Strict):
    """The behaviour-cloning term of every continuous learner's demonstrator (continuous.md §7): its demonstration
    episodes' random actions and horizon, and each actor step's ``weight`` times the loss on ``batch_size``
    demonstrated states, after ``pretrain_steps`` actor steps on it alone."""

    eps: float = Field(0.2, ge=0, le=1, description="fraction of random lattice actions in them")
    horizon: int = Field(40, ge=1, description="steps per demonstration episode at most")
    weight: float = Field(1.0, gt=0, description="weight of the behaviour-cloning loss beside the actor loss")
    batch_size: int = Field(256, ge=1, description="demonstrated states per actor step")
    pretrain_steps: int = Field(0, ge=0, description="actor steps on the behaviour-cloning loss alone, first")


class ExpertSettings(CloningSettings):
    """The lattice oracle as a demonstrator (continuous.md §7): before learning, the oracle of the continuous world's
    lattice plans plays ``episodes_per_object`` episodes on each of ``objects`` random bells, and every actor step adds
    ``weight`` times a behaviour-cloning loss on ``batch_size`` of those states (TD3+BC, Fujimoto and Gu, 2021): for
    an mlp actor the squared distance, in the unit box, from its deterministic action to the nearest of the oracle's
    optimal actions; for an anchored actor the cross-entropy of its lattice softmax against them. ``pretrain_steps``
    actor steps on it alone come first."""

    objects: int = Field(0, ge=0, description="bells the oracle demonstrates on (0: no demonstrations)")
    episodes_per_object: int = Field(4, ge=1, description="oracle episodes per object, each from a random start")


class _Common(Strict):
    env: EnvSettings = EnvSettings()
    collector: FrameSettings = FrameSettings()
    buffer: BufferSettings = BufferSettings()
    optim: OptimSettings = OptimSettings()
    model: ModelSettings = ModelSettings()
    logger: LoggerSettings = LoggerSettings()
    expert: ExpertSettings = ExpertSettings()

    @model_validator(mode="after")
    def _consistent(self):
        base.check_batches(self)
        if self.model.actor == "anchored" and self.env.observation not in ("rich", "after", "after_points"):
            raise ValueError("model.actor anchored scores the lattice actions: use env.observation rich or after")
        return self


class SACSettings(_Common):
    """Soft actor-critic (Haarnoja et al., 2018) with TorchRL's ``SACLoss``."""

    loss: SACLossSettings = SACLossSettings()


class TD3Settings(_Common):
    """TD3 (Fujimoto et al., 2018) with TorchRL's ``TD3Loss``."""

    loss: TD3LossSettings = TD3LossSettings()


class PPOFrameSettings(FrameSettings):
    """How many frames, in which batches: PPO learns from its own actions only, so no random frames."""

    frames_per_batch: int = Field(1024, ge=1, description="frames per collected batch, each learned on, then dropped")
    init_random_frames: int = Field(0, ge=0, le=0, description="PPO learns on its own actions: 0")


class PPOBufferSettings(Strict):
    """The collected batch, its advantages computed, drawn in minibatches without replacement."""

    batch_size: int = Field(256, ge=1, description="transitions per minibatch (an epoch: frames_per_batch / this)")


class PPOOptimSettings(OptimSettings):
    """Adam for the actor and the value network."""

    lr: float = Field(3e-4, gt=0, description="Adam learning rate of the value network")
    updates_per_batch: int = Field(
        40, ge=1, description="minibatch steps per collected batch (epochs x frames_per_batch / buffer.batch_size)"
    )


class PPOLossSettings(Strict):
    """TorchRL's ``ClipPPOLoss`` with ``GAE`` advantages (Schulman et al., 2017)."""

    gamma: float = Field(0.99, gt=0, le=1, description="discount")
    lmbda: float = Field(0.95, ge=0, le=1, description="GAE's lambda")
    reward_scale: float = Field(0.1, gt=0, description="rewards are multiplied by this before learning")
    clip_epsilon: float = Field(0.2, gt=0, description="the probability ratio is clipped to 1 +- this")
    entropy_coeff: float = Field(1e-3, ge=0, description="weight of the entropy bonus (0: none)")
    critic_coeff: float = Field(1.0, gt=0, description="weight of the value loss")
    loss_critic_type: Literal["l2", "smooth_l1"] = Field("smooth_l1", description="value loss")
    normalize_advantage: bool = Field(True, description="standardise the advantages of each minibatch")


class PPOSettings(_Common):
    """PPO (Schulman et al., 2017) with TorchRL's ``ClipPPOLoss`` and ``GAE``, on-policy on the shared loop."""

    collector: PPOFrameSettings = PPOFrameSettings()
    buffer: PPOBufferSettings = PPOBufferSettings()
    optim: PPOOptimSettings = PPOOptimSettings()
    loss: PPOLossSettings = PPOLossSettings()

    @model_validator(mode="after")
    def _minibatches(self):
        if self.buffer.batch_size > self.collector.frames_per_batch:
            raise ValueError(
                f"buffer.batch_size {self.buffer.batch_size} is more than the collected batch "
                f"(collector.frames_per_batch {self.collector.frames_per_batch})"
            )
        return self


def check_run(config: RunConfig) -> None:
    """ValueError (one line) for a world the continuous learners cannot run: one camera, continuous kinematics
    (the config says so: a grid world is refused, not silently changed), bells or fixed objects for the oracle's
    demonstrations; SizeLimitError for more environments than this machine's memory holds."""
    w = config.world
    n = config.settings.env.num_envs
    check_memory(n * bytes_per_env(w), f"settings.env.num_envs={n}", config.settings.env.device)
    if w.kinematics != "continuous":
        raise ValueError(f"world.kinematics: learner {config.learner} acts in continuous space (set it continuous)")
    if config.settings.expert.objects and not (w.fixed or w.bells_only):
        raise ValueError("expert.objects needs bells or fixed objects (world.families mixes other families)")
    if config.settings.model.init_from is not None:
        from deepcov.learners.continuous.scorer import dqn_scorer_weights

        dqn_scorer_weights(config.settings.model.init_from, config.settings)  # refused before the run starts
