"""Every hyper-parameter of the team learner, grouped as the DQN's are (``TeamSettings``), and the checks of
settings this world cannot run (``check_run``)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from deepcov.learners.dqn.settings import ExpertSettings
from deepcov.learners.dqn3d.settings import Expert3DSettings, ScenesSettings
from deepcov.learners.offpolicy import settings as base
from deepcov.runs.config import RunConfig
from deepcov.sim.world import bytes_per_env
from deepcov.util.limits import check_memory
from deepcov.util.settings import Strict


class EnvSettings(base.EnvSettings):
    """The batched TorchRL team env (``deepcov.envs.torchrl_team``) and where everything runs."""

    world: Literal["2d", "3d"] = Field(
        "2d",
        description="2d: K cameras around random 2D objects (world: its config); 3d: K cameras in the 3D world's "
        "training meshes (world3d: its config, scenes: the meshes; team.md §8), each camera reading the 3D DQN's "
        "look-ahead on the team's coverage and its teammates (env.observation does not apply)",
    )

    observation: Literal["plain", "rich", "after"] = Field(
        "after",
        description="each agent's single-agent observation builder (deepcov.sim.observations), on the team's "
        "coverage; the other agents' positions follow it",
    )
    teammates: Literal["ordered", "nearest"] = Field(
        "ordered",
        description="how each agent reads its teammates (deepcov.sim.team.observe): ordered, the others' positions "
        "in agent order (2 (K - 1) numbers: the network plays its own K only); nearest, its 3 nearest teammates' "
        "relative positions, nearest first, each with a present flag (9 numbers for every K: one network plays "
        "every team size)",
    )
    team_sizes: list[int] | None = Field(
        None,
        min_length=1,
        description="teammates nearest: the team sizes the split demonstrator labels (DAgger plays them in turn) "
        "and validation scores (the mean over them picks the kept weights); the TD env plays world.agents "
        "(null: world.agents only)",
    )


class CollectorSettings(base.CollectorSettings):
    """How many frames (team steps of all envs), in which batches, with which exploration (each agent's action
    explored on its own)."""

    total_frames: int = Field(1_000_000, ge=1, description="team steps of the whole run (all envs together)")
    init_random_frames: int = Field(5_000, ge=0, description="uniformly random frames before learning starts")
    eps_frames: int = Field(100_000, ge=1, description="frames over which ε is annealed linearly")


class BufferSettings(base.BufferSettings):
    """The replay buffer (uniform sampling; observations stored compactly and exactly)."""

    buffer_size: int = Field(100_000, ge=1, description="replay capacity in team transitions")


class OptimSettings(base.OptimSettings):
    """Adam."""

    updates_per_batch: int = Field(4, ge=1, description="gradient steps per collector batch")


class LossSettings(Strict):
    """Value decomposition (TorchRL's QMixerLoss) or independent DQNs, their returns and target networks."""

    mixer: Literal["vdn", "qmix", "independent"] = Field(
        "vdn",
        description="vdn: Q_team = sum of the agents' Q (VDNMixer); qmix: a monotonic mixing network on the "
        "state (QMixer); both trained by QMixerLoss on the team's reward. independent: each agent its own TD "
        "loss (DQNLoss) on the shared reward, no mixer (the baseline)",
    )
    mixing_embed_dim: int = Field(32, ge=1, description="qmix: width of the mixing network")
    gamma: float = Field(0.97, gt=0, le=1, description="discount")
    n_steps: int = Field(3, ge=1, le=20, description="multi-step return length (1 = one-step TD)")
    loss_function: Literal["l2", "smooth_l1"] = Field("smooth_l1", description="TD loss")
    reward_scale: float = Field(0.1, gt=0, description="rewards are multiplied by this before learning")
    tau: float = Field(0.01, gt=0, le=1, description="SoftUpdate rate of the target networks per gradient step")


class ModelSettings(Strict):
    """The agents' Q-network, one set of parameters shared by every agent."""

    network: Literal["action_in", "mlp"] = Field(
        "action_in",
        description="action_in: the 2D DQN's network (deepcov.learners.dqn.builders.ActionInNet) on each agent's "
        "look-ahead observation, the others' positions joining its state-wide features; mlp: TorchRL's "
        "MultiAgentMLP (share_params, not centralised)",
    )
    hidden: list[int] = Field([256, 256], min_length=1, description="hidden widths")
    head: int = Field(32, ge=1, description="action_in: width of the per-action head")
    init_from: str | None = Field(
        None,
        description="action_in: start from a single-agent DQN checkpoint (a file or shipped name: dqn in 2D, dqn3d "
        "in 3D) of the same observation and network; the teammate features start with zero weights (null: random "
        "weights)",
    )


class LoggerSettings(base.LoggerSettings):
    """Scalar logs, validations against the joint optimum on (object, K start cells) cases, and checkpoints."""

    val_every_frames: int = Field(50_000, ge=1, description="frames between greedy validations")
    checkpoint_every_frames: int = Field(100_000, ge=1, description="frames between periodic checkpoints")


class TeamExpertSettings(ExpertSettings):
    """The 2D DQN's ``expert`` settings and which demonstrator labels the team's states."""

    labeller: Literal["joint", "split"] = Field(
        "joint",
        description="joint: the joint optimum's optimal joint actions, the margin on the team's summed Q (two agents; "
        "deepcov.learners.team.expert); split: the team's best split of the targets, each agent's best response "
        "to its part, the margin on each agent's Q (any K; deepcov.learners.team.split)",
    )


class TeamSettings(Strict):
    """Every hyper-parameter of the team learner, grouped as TorchRL's own configs are."""

    env: EnvSettings = EnvSettings()
    collector: CollectorSettings = CollectorSettings()
    buffer: BufferSettings = BufferSettings()
    optim: OptimSettings = OptimSettings()
    loss: LossSettings = LossSettings()
    model: ModelSettings = ModelSettings()
    logger: LoggerSettings = LoggerSettings()
    scenes: ScenesSettings = Field(
        ScenesSettings(), description="env.world 3d: the training meshes (the 3D DQN's group); 2d: not read"
    )
    expert3d: Expert3DSettings = Field(
        Expert3DSettings(),
        description="env.world 3d: a 3D team planner as the demonstrator (deepcov.learners.team.space: planner "
        "greedy is the greedy team, cover-then-tour the team planner; eps does not apply), its margin on every "
        "camera's Q",
    )
    expert: TeamExpertSettings = Field(
        TeamExpertSettings(),
        description="a demonstrator (expert.labeller: the joint optimum of two agents, or the split of any K): the "
        "2D DQN's expert settings",
    )

    @model_validator(mode="after")
    def _consistent(self):
        base.check_batches(self)
        if self.env.world == "3d":
            if self.model.network != "action_in":
                raise ValueError("env.world 3d: the cameras' network is model.network action_in")
            if self.expert.objects:
                raise ValueError("env.world 3d: the joint-optimum demonstrator (expert.objects) is 2D's; set it to 0")
            return self
        if self.model.network == "action_in" and self.env.observation == "plain":
            raise ValueError("model.network action_in needs per-action features: use env.observation rich or after")
        if self.model.init_from is not None and self.model.network != "action_in":
            raise ValueError("model.init_from starts an action_in network from a DQN's")
        if self.env.teammates == "nearest" and self.model.network != "action_in":
            raise ValueError("env.teammates nearest: one network for every team size is model.network action_in")
        if self.env.team_sizes is not None:
            if self.env.teammates != "nearest":
                raise ValueError("env.team_sizes: teams of several sizes share one network with env.teammates nearest")
            if min(self.env.team_sizes) < 1 or len(set(self.env.team_sizes)) != len(self.env.team_sizes):
                raise ValueError(f"env.team_sizes {self.env.team_sizes}: give distinct sizes of at least 1")
        return self


def plays_every_size(config: RunConfig) -> bool:
    """Whether a run's network plays teams of every size, one camera included: a team learner's reading its
    nearest teammates (``env.teammates: nearest``, whose length does not depend on K)."""
    return isinstance(config.settings, TeamSettings) and config.settings.env.teammates == "nearest"


def check_run(config: RunConfig) -> None:
    """ValueError (one line) for settings this world cannot run; SizeLimitError for more environments than this
    machine's memory holds."""
    s: TeamSettings = config.settings
    n, k = s.env.num_envs, config.world.agents
    if s.env.world == "3d":
        return  # the 2D world's checks below do not apply; the meshes are checked where they are built
    check_memory(n * k * bytes_per_env(config.world), f"settings.env.num_envs={n}", s.env.device)
    if config.world.kinematics != "grid":
        raise ValueError("the team learner needs world.kinematics grid (team.md)")
    if s.expert.objects:
        from deepcov.learners.team.expert import MAX_AGENTS

        if s.expert.labeller == "joint" and s.env.team_sizes is not None:
            raise ValueError("env.team_sizes: teams of several sizes are labelled by expert.labeller split")
        if s.expert.labeller == "joint" and k != MAX_AGENTS:
            raise ValueError(
                f"expert.labeller joint demonstrates teams of {MAX_AGENTS} agents, not world.agents={k} "
                "(its labels cost A^K 2^((K-1) P)): use expert.labeller split"
            )
        if not config.world.fixed and not config.world.bells_only:
            raise ValueError("expert.objects needs bells or fixed objects (world.objects mixes other families)")
