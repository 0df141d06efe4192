"""TD3 and SAC in the continuous-action 3D world (continuous3d.md §7), on the 2D continuous learners' code.

The training meshes and validation cases are the 3D DQN's (``scenes``, ``logger``), stepped as a
``ContinuousWorld3D`` in the batched ``Continuous3DTorchRLEnv``; the observation is the 3D DQN's look-ahead at the
nearest lattice pose and the true pose's offset (``ContinuousLookahead``). An anchored actor scores the 126
lattice actions with the 3D DQN's ``ActionInNet`` (``model.init_from``: a dqn3d checkpoint) and adds a bounded
residual. Everything else (actor, critics, losses, collector, buffer, behaviour cloning, checkpoints, the loop) is
``deepcov.learners.continuous.training.ActorCriticLearner``'s. Validation plays the deterministic actor on the
validation meshes and scores it against greedy next-best-view (``ratio_to_greedy``, as the 3D DQN's).
"""

from __future__ import annotations

import time

import torch
from torchrl.envs import ExplorationType, RewardSum, TransformedEnv, set_exploration_type
from tqdm import tqdm

from deepcov.envs.torchrl_continuous import Continuous3DTorchRLEnv
from deepcov.learners.continuous import networks as N
from deepcov.learners.continuous.training import ActorCriticLearner
from deepcov.learners.dqn3d.training import SUMMARY_KEYS, summarize, training_cases, validation_cases, world_config
from deepcov.learners.offpolicy import loop
from deepcov.learners.offpolicy.loop import Collected
from deepcov.runs.checkpoints import CheckpointError, load_checkpoint, load_state
from deepcov.runs.config import RunConfig
from deepcov.runs.rundir import Budget, RunDir
from deepcov.sim3d.continuous import ContinuousWorld3D
from deepcov.util.seeding import stream_seed

REPLAYED = ("observation", "action", ("next", "observation"), ("next", "reward"), ("next", "done"))
REPLAYED += (("next", "terminated"), ("next", "truncated"))  # what the losses read; the scene's points are not kept
LEARNERS = {"td3_3d": "td3", "sac_3d": "sac"}  # learner name -> the algorithm of ActorCriticLearner


def train_td3_3d(config: RunConfig, run: RunDir, *, resume=False, device=None, budget: Budget | None = None):
    """Train TD3 in the continuous 3D world into ``run`` (``deepcov.learners.offpolicy.loop.train``'s contract)."""
    return loop.train(config, run, _maker("td3"), resume=resume, device=device, budget=budget)


def train_sac_3d(config: RunConfig, run: RunDir, *, resume=False, device=None, budget: Budget | None = None):
    """Train SAC in the continuous 3D world into ``run`` (``deepcov.learners.offpolicy.loop.train``'s contract)."""
    return loop.train(config, run, _maker("sac"), resume=resume, device=device, budget=budget)


def _maker(algorithm: str):
    return lambda config, device, resume: ActorCritic3DLearner(config, device, resume, algorithm)


def anchored_network3d(world: ContinuousWorld3D, s, algorithm: str, obs_dim: int) -> N.AnchoredActor | None:
    """The anchored actor of the settings ``s`` (None for an mlp actor): the 3D DQN's ``ActionInNet`` scores the
    lattice actions (it reads the look-ahead columns of the observation by their layout)."""
    from deepcov.learners.dqn.builders import ActionInNet
    from deepcov.sim3d.observations import layout

    m = s.model
    if m.actor != "anchored":
        return None
    lay = {k: v.to(world.device) for k, v in layout(world.config).items()}
    scorer = ActionInNet(lay, m.scorer_hidden, m.scorer_head)
    sac = algorithm in N.STOCHASTIC
    return N.AnchoredActor(scorer, world.unit_lattice(), obs_dim, m.hidden, m.temperature, m.residual, sac)


def dqn3d_scorer_weights(name: str, config: RunConfig) -> dict:
    """The Q-network of the dqn3d checkpoint ``name`` (shipped or a path) for the scorer; ValueError (one line) when
    its lattice, camera or network widths are not the scorer's."""
    from deepcov.learners.dqn3d.settings import Model3DSettings
    from deepcov.runs import shipped
    from deepcov.sim3d.config import World3DConfig

    data = load_checkpoint(shipped.resolve_checkpoint(name))
    if data.get("learner") != "dqn3d":
        raise ValueError(f"model.init_from {name}: a dqn3d checkpoint starts the scorer, not a {data.get('learner')}'s")
    try:  # the stored config as saved (the registry's typed reading would import every learner)
        stored = data["config"]
        world = World3DConfig.from_data(stored.get("world3d") or {})
        t = Model3DSettings.from_data((stored.get("settings") or {}).get("model") or {})
    except (KeyError, TypeError, ValueError):
        raise ValueError(f"model.init_from {name}: its stored config has no 3D DQN settings") from None
    ignore = {"n_points": None, "max_steps": None}
    if world.model_copy(update=ignore) != world_config(config).model_copy(update=ignore):
        raise ValueError(f"model.init_from {name}: it was trained on another 3D lattice or camera")
    m = config.settings.model
    if (list(t.hidden), t.head) != (list(m.scorer_hidden), m.scorer_head):
        raise ValueError(
            f"model.init_from {name}: its (hidden, head) {list(t.hidden), t.head} are not the scorer's "
            f"(model.scorer_hidden, model.scorer_head) {list(m.scorer_hidden), m.scorer_head}"
        )
    return data["model"]


class LabelledObservations:
    """A 3D planner's labelled states as the behaviour-cloning term reads them: ``states()`` -> (observations
    [S, D] of the continuous world, the labelled lattice actions [S, A] bool)."""

    def __init__(self, world: ContinuousWorld3D, demos):
        from deepcov.sim3d.observations import ContinuousLookahead

        self.obs = ContinuousLookahead(world)(world.continuous(demos.states))
        self.labels = demos.labels

    def states(self) -> tuple[torch.Tensor, torch.Tensor]:
        return self.obs, self.labels


def demonstrations(config: RunConfig, lattice, world: ContinuousWorld3D) -> LabelledObservations:
    """The planner's labelled states (``expert``) on the training meshes, played in the lattice world (the same
    moves and views at lattice poses, looked up rather than traced)."""
    from deepcov.eval.scoring3d import make_policy
    from deepcov.learners.dqn3d.expert import Demonstrations3D

    e = config.settings.expert
    gen = torch.Generator().manual_seed(stream_seed(config.seed, "demonstrations"))
    t0 = time.perf_counter()
    demos = Demonstrations3D(lattice, make_policy(e.planner), e.episodes, e.eps, e.horizon, gen)
    tqdm.write(f"{config.learner}: {len(demos)} states labelled by {e.planner} in {time.perf_counter() - t0:.0f} s")
    return LabelledObservations(world, demos)


class ActorCritic3DLearner(ActorCriticLearner):
    """TD3's or SAC's hooks of the off-policy loop in the continuous 3D world (module docstring)."""

    summary_keys = SUMMARY_KEYS
    ratio_key = "ratio_to_greedy"

    def __init__(self, config: RunConfig, device, resume: bool, algorithm: str):
        from deepcov.eval.scoring3d import run_episodes
        from deepcov.sim3d.cases import Built, build_cases
        from deepcov.sim3d.planners import GreedyNBV

        self.t0 = time.perf_counter()
        self.name, self.algorithm = config.learner, algorithm
        self.config, self.s = config, (s := config.settings)
        wconf = world_config(config)
        built = build_cases(training_cases(config), wconf, "score", device, cache=True)
        val = build_cases(validation_cases(config), wconf, "score", device, cache=True)
        self.world = ContinuousWorld3D(wconf, built.world.scenes, device, seed=stream_seed(config.seed, "world"))
        self.env = TransformedEnv(Continuous3DTorchRLEnv(self.world, s.env.num_envs), RewardSum())
        spec = self.env.action_spec_unbatched
        obs_dim = self.env.observation_spec["observation"].shape[-1]
        self.anchors = self.world.unit_lattice()  # [A, 6] the BC targets of an mlp actor
        anchored = anchored_network3d(self.world, s, algorithm, obs_dim)
        if anchored is not None and s.model.init_from is not None and not resume:
            load_state(anchored.scorer, dqn3d_scorer_weights(s.model.init_from, config), "model.init_from")
        self.actor = N.make_actor(algorithm, obs_dim, spec, s.model.hidden, anchored).to(device)
        self.anchored = anchored
        self._learning(spec, obs_dim, device)
        self.demos = demonstrations(config, built.world, self.world) if s.expert.episodes else None
        if self.demos is not None and not resume:
            self._pretrain(s.expert)
        self.validate_first = anchored is not None and s.model.init_from is not None or self.demos is not None
        self.val_world = ContinuousWorld3D(wconf, val.world.scenes, device, seed=0)
        self.val = Built(self.val_world, self.val_world.continuous(val.start), val.coverable, val.names)
        self.greedy_steps = [r["steps"] if r["success"] else None for r in run_episodes(val, GreedyNBV())]
        self.greedy = Deterministic3DPolicy(self.actor)
        self.updates = 0
        self.resumed = None
        tqdm.write(f"{self.name}: {self.world.n_scenes} training meshes, {len(self.val)} validation cases ready")

    @property
    def setup_s(self) -> float:
        return time.perf_counter() - self.t0  # meshes, tables, demonstrations and pretraining count

    def collect(self, frames: int) -> Collected:
        batch = next(self.batches)
        got = Collected.of_batch(batch)
        batch = batch.select(*REPLAYED)
        batch["next", "reward"] = batch["next", "reward"] * self.s.loss.reward_scale
        got.transitions.append(batch.reshape(-1))
        return got

    def validate(self) -> dict:
        from deepcov.eval.scoring3d import run_episodes

        with set_exploration_type(ExplorationType.DETERMINISTIC):
            return summarize(run_episodes(self.val, self.greedy), self.greedy_steps)

    def finished(self, history: list[dict], run: RunDir) -> None:
        from deepcov.figures.training import plot_dqn_history

        title = f"{self.algorithm} in the continuous 3D world, from {self.s.model.init_from}"
        plot_dqn_history(history, run.root, title, self.ratio_key, "greedy's steps")


class Deterministic3DPolicy:
    """The deterministic actor as a policy of the continuous 3D world: ``policy(world, state) -> actions [B, 6]``."""

    def __init__(self, actor):
        self.actor, self.look = actor, None
        self.name = "continuous"

    @torch.no_grad()
    def __call__(self, world: ContinuousWorld3D, state) -> torch.Tensor:
        from deepcov.sim3d.observations import ContinuousLookahead

        if self.look is None or self.look.world is not world:
            self.look = ContinuousLookahead(world)
        return world.from_unit(N.deterministic_action(self.actor, self.look(state)))


def policy_from_checkpoint(data: dict, config: RunConfig, world) -> Deterministic3DPolicy:
    """The deterministic policy of a td3_3d or sac_3d checkpoint in the continuous 3D world ``world`` (any meshes);
    CheckpointError (one line) for another world or weights that do not fit."""
    if data.get("learner") not in LEARNERS:
        raise CheckpointError(f"made by learner {data.get('learner')!r}, not td3_3d or sac_3d")
    if not isinstance(world, ContinuousWorld3D):
        raise CheckpointError(f"a {data['learner']} policy acts in the continuous-action 3D world")
    ignore = {"n_points": None, "max_steps": None}
    if world_config(config).model_copy(update=ignore) != world.config.model_copy(update=ignore):
        raise CheckpointError("it was trained on another 3D lattice or camera than the cases' world")
    s, algorithm = config.settings, LEARNERS[data["learner"]]
    env = Continuous3DTorchRLEnv(world, 1)
    obs_dim = env.observation_spec["observation"].shape[-1]
    anchored = anchored_network3d(world, s, algorithm, obs_dim)
    actor = N.make_actor(algorithm, obs_dim, env.action_spec_unbatched, s.model.hidden, anchored)
    load_state(actor, data.get("model"), "model")
    return Deterministic3DPolicy(actor.to(world.device).eval())
