"""Every hyper-parameter of the DQN, grouped as TorchRL's own configs are (``DQNSettings``), and the
checks of settings this world cannot run (``check_run``)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from deepcov.learners.offpolicy import settings as base
from deepcov.learners.offpolicy.settings import CollectorSettings
from deepcov.runs.config import RunConfig
from deepcov.sim.world import bytes_per_env
from deepcov.util import seeding
from deepcov.util.limits import check_memory
from deepcov.util.settings import Strict


class EnvSettings(base.EnvSettings):
    """The batched TorchRL env and where everything runs."""

    observation: Literal["plain", "points", "rich", "rich2", "after", "after_points"] = Field(
        "after", description="observation builder (deepcov.sim.observations); rich2 needs grid kinematics"
    )


class BufferSettings(base.BufferSettings):
    """The replay buffer (uniform sampling)."""

    checkpoint_buffer: bool = Field(False, description="store the replay buffer in periodic checkpoints")


class OptimSettings(base.OptimSettings):
    """Adam and its schedule."""

    lr_end_factor: float = Field(1.0, gt=0, le=1, description="lr decays linearly to lr * this at total_frames")


class LossSettings(Strict):
    """The double-DQN loss, its returns and its target network."""

    gamma: float = Field(0.99, gt=0, le=1, description="discount")
    n_steps: int = Field(3, ge=1, le=20, description="multi-step return length (1 = one-step TD)")
    loss_function: Literal["l2", "smooth_l1"] = Field("smooth_l1", description="TD loss")
    double_dqn: bool = Field(True, description="the online network picks the next action, the target one values it")
    reward_scale: float = Field(0.1, gt=0, description="rewards are multiplied by this before learning")
    target_update: Literal["soft", "hard"] = Field("soft", description="SoftUpdate (tau) or HardUpdate (interval)")
    tau: float = Field(0.005, gt=0, le=1, description="SoftUpdate rate per gradient step")
    hard_update_interval: int = Field(1000, ge=1, description="gradient steps between HardUpdate copies")
    aux_gain_weight: float = Field(
        0.0,
        ge=0,
        description="weight of an auxiliary loss (dueling): a second head on the trunk predicts the points each "
        "action newly covers, as the simulator's look-ahead counts them (a training target; Q never reads it)",
    )
    aux_collision_weight: float = Field(
        0.0,
        ge=0,
        description="weight of an auxiliary loss (dueling, grid kinematics): a head on the trunk predicts, for each "
        "of the 9 moves, whether it walks into the object (binary cross-entropy on the replayed states; Q never "
        "reads it)",
    )


class ModelSettings(Strict):
    """The Q-network."""

    network: Literal["mlp", "dueling", "action_in", "point_set"] = Field(
        "action_in",
        description="Q-network: MLP, dueling MLP, action_in (weights shared across actions) or point_set "
        "(plain/points: the boundary points as a set of tokens, weights shared across points and actions)",
    )
    hidden: list[int] = Field([256, 256], min_length=1, description="MLP hidden widths")
    head: int = Field(64, ge=1, description="width of the action_in per-action head and of point_set's pair layer")
    normalize: bool = Field(
        False, description="mlp/dueling: map every input from its known bounds to [-1, 1] first (a fixed affine layer)"
    )
    collision_gate: bool = Field(
        False,
        description="dueling with loss.aux_collision_weight: Q reads the collision head, every action of a move "
        "predicted to walk into the object lowered by a learned amount",
    )


class LoggerSettings(Strict):
    """Scalar logs, validations, figures and checkpoints."""

    log_every_frames: int = Field(10_000, ge=1, description="frames between scalar logs")
    val_every_frames: int = Field(100_000, ge=1, description="frames between greedy validations")
    val_cases: int = Field(128, ge=1, description="validation (object, start cell) cases")
    val_seed: int = Field(seeding.DQN_VALIDATION, description="seed of the validation cases (held-out uses another)")
    figure_every_frames: int = Field(500_000, ge=1, description="frames between greedy-episode figures")
    checkpoint_every_frames: int = Field(200_000, ge=1, description="frames between periodic checkpoints")
    keep_best: bool = Field(
        True, description="the final checkpoint's model is the best-validated one (model_last: the last weights)"
    )


class ExpertSettings(Strict):
    """The oracle as a demonstrator (DQfD, Hester et al., 2018): before learning, the oracle plays episodes on
    ``objects`` random objects of their own (``deepcov.learners.dqn.expert.Demonstrations``), and every gradient
    step adds
    ``weight`` times the large-margin loss on ``batch_size`` of the labelled states, which asks the oracle's optimal
    actions to be valued ``margin`` above every other (after the reward scale; 0.1 is one step). The TD loss
    is unchanged: the values still come from the rewards. With ``dagger_every_frames``, the greedy network itself
    plays on the next 256 of those objects that often, and the oracle labels the states it reaches (DAgger, Ross
    et al., 2011): the states its own mistakes lead to, which the oracle's episodes never visit. Grid kinematics."""

    objects: int = Field(0, ge=0, description="objects the oracle demonstrates on (0: no demonstrations)")
    episodes_per_object: int = Field(4, ge=1, description="oracle episodes per object, each from a random start")
    eps: float = Field(0.2, ge=0, le=1, description="fraction of random actions in them (states off the best path)")
    horizon: int = Field(40, ge=1, description="steps per demonstration episode at most")
    weight: float = Field(1.0, gt=0, description="weight of the large-margin loss beside the TD loss")
    margin: float = Field(0.1, gt=0, description="how far below the optimal actions the others must be valued")
    batch_size: int = Field(256, ge=1, description="demonstrated states per gradient step")
    dagger_every_frames: int = Field(
        0, ge=0, description="frames between the network's own labelled episodes on the objects (0: never)"
    )
    max_learner_states: int | None = Field(
        None, ge=1, description="the network's labelled states kept at most, the oldest dropped first (null: all)"
    )
    pretrain_steps: int = Field(
        0, ge=0, description="gradient steps on the large-margin loss alone before the first frame (DQfD's pretraining)"
    )


class DQNSettings(Strict):
    """Every hyper-parameter of the DQN, grouped as TorchRL's own configs are (a key in the wrong group, or
    an ungrouped one, is refused with its right place)."""

    env: EnvSettings = EnvSettings()
    collector: CollectorSettings = CollectorSettings()
    buffer: BufferSettings = BufferSettings()
    optim: OptimSettings = OptimSettings()
    loss: LossSettings = LossSettings()
    model: ModelSettings = ModelSettings()
    logger: LoggerSettings = LoggerSettings()
    expert: ExpertSettings = ExpertSettings()

    @model_validator(mode="after")
    def _consistent(self):
        base.check_batches(self)
        if self.model.network == "action_in" and self.env.observation in ("plain", "points"):
            need = "use env.observation rich, rich2 or after"
            raise ValueError(f"model.network action_in needs per-action features: {need}")
        for aux in ("aux_gain_weight", "aux_collision_weight"):
            if getattr(self.loss, aux) > 0 and self.model.network != "dueling":
                raise ValueError(f"loss.{aux} needs model.network dueling (its head sits on the dueling trunk)")
        if self.model.collision_gate and not (self.model.network == "dueling" and self.loss.aux_collision_weight > 0):
            raise ValueError("model.collision_gate needs model.network dueling and loss.aux_collision_weight > 0")
        if self.model.network == "point_set" and self.env.observation not in ("plain", "points"):
            raise ValueError("model.network point_set reads env.observation plain or points")
        if self.model.normalize and self.model.network in ("action_in", "point_set"):
            net = self.model.network
            raise ValueError(f"model.normalize is for network mlp or dueling ({net} forms its own features)")
        return self


def check_run(config: RunConfig) -> None:
    """ValueError (one line) for settings this world cannot run: demonstrations need the oracle's grid, and bells
    or fixed objects; SizeLimitError for more environments than this machine's memory holds."""
    n = config.settings.env.num_envs
    check_memory(n * bytes_per_env(config.world), f"settings.env.num_envs={n}", config.settings.env.device)
    if config.settings.loss.aux_collision_weight > 0 and config.world.kinematics != "grid":
        raise ValueError("loss.aux_collision_weight needs world.kinematics grid (its labels are the grid's moves)")
    if not config.settings.expert.objects:
        return
    if config.world.kinematics != "grid":
        raise ValueError("expert.objects needs world.kinematics grid (the oracle is exact there)")
    if not config.world.fixed and not config.world.bells_only:
        raise ValueError("expert.objects needs bells or fixed objects (world.objects mixes other families)")
