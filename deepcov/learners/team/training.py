"""The team learner, read top to bottom: K cameras, one shared Q-network, value decomposition (team.md §6).

make the TorchRL team env (``deepcov.envs.torchrl_team``, grouped specs) -> the shared Q-network and its
Q-actor on ``("agents", ...)`` -> EGreedyModule (each agent's action explored on its own) -> Collector ->
MultiStepTransform (n-step returns of the team's reward) -> ReplayBuffer -> QMixerLoss with a VDN or QMIX
mixer, or a DQNLoss per agent (``loss.mixer: independent``, the baseline) -> SoftUpdate target networks; the
loop (collect, extend, update, log, validate against the joint optimum, checkpoint) is the off-policy
learners' one (``deepcov.learners.offpolicy.loop``), ``TeamLearner`` its hooks. With ``expert`` (two agents),
the joint optimum's demonstrations (``deepcov.learners.team.expert``) come first, then pretraining on their margin
loss, which every gradient step then adds, and DAgger plays of the greedy team. A new random object and
K new starts are drawn every episode (``world.shapes: null``, ``world.agents: K``).

Checkpoints (atomic, ``RunDir``): model, loss module (online and target networks, the mixer), optimizer,
ε-greedy state, torch and world RNG states, frame count, validation history and the best-validated weights.
``--resume`` continues from the last periodic checkpoint; the episodes in flight and the replay buffer are not
kept, so a resumed run starts fresh episodes and refills the buffer before learning again (its weights differ
from the uninterrupted run's).
"""

from __future__ import annotations

import time

import torch
from tensordict.nn import TensorDictSequential
from torchrl.envs import MultiStepTransform
from torchrl.modules import EGreedyModule
from torchrl.objectives import SoftUpdate
from tqdm import tqdm

from deepcov.envs.torchrl_team import CoverageTeamTorchRLEnv
from deepcov.learners.base import TrainResult
from deepcov.learners.dqn import resume as R
from deepcov.learners.dqn.egreedy import EGreedyCollectorLearner
from deepcov.learners.dqn.expert import pretrain
from deepcov.learners.offpolicy import loop
from deepcov.learners.offpolicy.loop import Collected, Warmup
from deepcov.learners.offpolicy.steps import gradient_step
from deepcov.learners.team import builders as U
from deepcov.learners.team import space as S
from deepcov.learners.team.expert import TeamDemonstrations
from deepcov.learners.team.settings import TeamExpertSettings, TeamSettings
from deepcov.learners.team.sizes import SizedDemonstrations, SizedValidation
from deepcov.learners.team.split import SplitDemonstrations
from deepcov.runs.checkpoints import CheckpointError, expect_learner, load_state
from deepcov.runs.config import RunConfig
from deepcov.runs.rundir import Budget, RunDir
from deepcov.sim.cases import validation_set
from deepcov.sim.team import observation_size, team_cases
from deepcov.sim.world import World
from deepcov.util.seeding import stream_seed


def train(
    config: RunConfig, run: RunDir, *, resume: bool = False, device: str | None = None, budget: Budget | None = None
) -> TrainResult:
    """Train the team into ``run`` until ``total_frames``, ``time_limit_s`` or the ``budget`` ends; ``resume``
    continues its last periodic checkpoint. Ctrl-C stops between two steps with the last checkpoint intact."""
    return loop.train(config, run, TeamLearner, resume=resume, device=device, budget=budget)


def validation_cases(config: RunConfig, device) -> U.TeamValidation | SizedValidation:
    """The team's validation: ``logger.val_cases`` cases of ``validation_set`` (seed ``logger.val_seed``), agent 0
    at the case's start and the others drawn by ``team_cases`` (seed ``val_seed`` + the case's index); with
    ``env.team_sizes``, the same cases for every size (``SizedValidation``)."""
    s: TeamSettings = config.settings
    world = World(config.world, device, seed=0)
    cases = validation_set(world, s.logger.val_cases, s.logger.val_seed)
    sizes = s.env.team_sizes
    k = config.world.agents if sizes is None else max(sizes)
    starts = team_cases(world, cases.objects, cases.start_cells, k, s.logger.val_seed)
    if sizes is None:
        return U.TeamValidation(world, cases.objects, starts)
    return SizedValidation(world, cases.objects, starts, sizes)


class TeamLearner(EGreedyCollectorLearner):
    """The team's hooks of the off-policy loop: a Collector on the team env, the team's reward at the root,
    the mixer's loss (or independent DQNs) with the demonstrations' margin, validation against the joint optimum."""

    def __init__(self, config: RunConfig, device, resume: bool):
        self.config = config
        s: TeamSettings = config.settings
        self.s, self.k = s, config.world.agents
        k = self.k
        self.name = f"team ({s.loss.mixer}, K={k}{', 3D' if s.env.world == '3d' else ''})"
        if s.env.world == "3d":
            self._world_3d(config, device, resume)
        else:
            self._world_2d(config, device, resume)
        net, world = self.net, self.world
        actor = U.make_actor(net, world.config.n_actions)
        c = s.collector
        self.egreedy = EGreedyModule(
            self.env.full_action_spec_unbatched,
            c.eps_init,
            c.eps_end,
            c.eps_frames,
            action_key=U.AGENT_KEYS["action"],
            device=device,
        )
        self.policy = TensorDictSequential(actor, self.egreedy)
        self.loss = U.make_loss(
            actor,
            net,
            mixer=s.loss.mixer,
            k=k,
            n_actions=world.config.n_actions,
            state_dim=self.state_dim,
            embed=s.loss.mixing_embed_dim,
            loss_function=s.loss.loss_function,
            gamma=s.loss.gamma,
            device=device,
        )
        self.target = SoftUpdate(self.loss, tau=s.loss.tau)
        self.optim = torch.optim.Adam(self.loss.parameters(), lr=s.optim.lr)
        self.multistep = MultiStepTransform(s.loss.n_steps, s.loss.gamma) if s.loss.n_steps > 1 else None
        self.running = torch.zeros(s.env.num_envs, device=device)  # the return so far of each env's episode
        self.resumed = False

    def _world_2d(self, config: RunConfig, device, resume: bool) -> None:
        """The 2D team: random objects, the joint optimum as validation reference (and demonstrator)."""
        s, k = self.s, self.k
        self.demos3d = None
        self.world = world = World(config.world, device, seed=stream_seed(config.seed, "world"))
        mates = s.env.teammates
        self.env = CoverageTeamTorchRLEnv(
            world, n_agents=k, num_envs=s.env.num_envs, observation=s.env.observation, teammates=mates
        )
        self.net = net = _network(world, s, k).to(device)
        if s.model.init_from is not None and not resume:
            U.init_from_dqn(net, s.model.init_from)
        self.demos, demos_s = _demonstrations(config, device)
        if self.demos is not None and not resume:  # before the loss, whose target network starts as a copy of net
            demos_s += pretrain(net, self.demos, s.expert, s.optim.lr, stream_seed(config.seed, "pretraining"))
        self.setup_s = demos_s  # the joint optimum's demonstrations count against the time limit
        self.state_dim = k * observation_size(world, k, s.env.observation, mates)
        b = s.buffer
        self.buffer = U.make_buffer(world, k, s.env.observation, b.buffer_size, b.batch_size, device, mates)
        self.validation = validation_cases(config, device)
        self.greedy = U.TeamQPolicy(net, s.env.observation, k, mates)

    def _world_3d(self, config: RunConfig, device, resume: bool) -> None:
        """The 3D team (``deepcov.learners.team.space``): the training meshes, compact replay, the greedy team as
        validation reference."""
        from deepcov.envs.torchrl_team import Coverage3DTeamTorchRLEnv

        t0 = time.perf_counter()
        s, k = self.s, self.k
        self.demos3d = None
        self.world = world = S.training_world(config, device)
        self.env = Coverage3DTeamTorchRLEnv(world, n_agents=k, num_envs=s.env.num_envs)
        self.net = net = S.make_network(world.config, k, s.model.hidden, s.model.head).to(device)
        if s.model.init_from is not None and not resume:
            S.init_from_dqn3d(net, s.model.init_from, k)
        self.demos = None  # the 2D joint optimum's; the 3D planner's are demos3d
        e = s.expert3d
        if e.episodes:  # rebuilt on resume (the same seed), pretrained on once; before the loss's target copy
            t1 = time.perf_counter()
            team, seed = S.TeamWorld3D(world, k), stream_seed(config.seed, "demonstrations")
            self.demos3d = S.TeamDemonstrations3D(
                team, self.env.adapter.observe, e.planner, e.episodes, e.horizon, seed
            )
            took = time.perf_counter() - t1
            tqdm.write(f"team 3D: {len(self.demos3d)} team states labelled by the {e.planner} team in {took:.0f} s")
            if not resume:
                S.pretrain(net, self.demos3d, e, s.optim.lr, stream_seed(config.seed, "pretraining"))
        world.seed(stream_seed(config.seed, "world"))  # after the demonstrations, which seed the world their own way
        self.state_dim = k * self.env.adapter.observation_size
        self.buffer = S.make_buffer(self.env.adapter.observe, s.buffer.buffer_size, s.buffer.batch_size, device)
        self.validation = S.TeamValidation3D(config, device)
        self.greedy = S.TeamQPolicy3D(net, k)
        self.summary_keys, self.ratio_key = S.SUMMARY_KEYS, "ratio_to_greedy"
        # the warm start (K copies of the 3D DQN) or the pretrained network, before the first frame
        self.validate_first = s.model.init_from is not None or self.demos3d is not None
        self.setup_s = time.perf_counter() - t0  # the meshes' tables count against the time limit
        tqdm.write(
            f"team 3D: {world.n_scenes} training meshes, {len(self.validation)} validation cases ready in "
            f"{self.setup_s:.0f} s"
        )

    # ------------------------------------------------------------- checkpoints
    def state_dict(self) -> dict:
        # the learner's labelled states are not kept (hundreds of MB): a resumed run has the joint optimum's own
        demonstrations = None if self.demos is None else self.demos.state_dict(states=False)
        state = R.learner_state(self.net, self.loss, self.optim, self.egreedy, self.world)
        return dict(demonstrations=demonstrations, **state)

    def load_state_dict(self, data: dict) -> None:
        R.restore(data, self.net, self.loss, self.optim, self.egreedy)
        try:  # before the collector: its fresh episodes draw from the restored generators
            torch.set_rng_state(data["rng"]["torch"])
            self.world.generator.set_state(data["rng"]["world"])
            if self.demos is not None:
                self.demos.load_state_dict(data["demonstrations"])
        except (KeyError, TypeError, ValueError, RuntimeError) as err:
            raise CheckpointError(f"its training progress is malformed ({type(err).__name__})") from None
        self.resumed = True

    def start(self, frames: int, end: int) -> None:
        super().start(frames, end)
        c = self.s.collector
        # a resumed run refills its buffer for one batch before learning again
        learn_after = c.frames_per_batch if self.resumed else c.init_random_frames
        self.warmup = Warmup(transitions=max(learn_after, self.s.buffer.batch_size))

    def collect(self, frames: int) -> Collected:
        batch = next(self.batches)
        got = Collected(batch.numel())
        self._episodes(batch, got)
        # the team's reward once, at the root (QMixerLoss and MultiStepTransform read it there)
        batch["next", "reward"] = batch["next", "agents", "reward"][..., 0, :] * self.s.loss.reward_scale
        batch = batch.exclude(
            "collector",
            "state",
            ("next", "state"),
            ("agents", "action_value"),
            ("agents", "chosen_action_value"),
            ("next", "agents", "reward"),
        )
        if self.multistep is not None:
            batch = self.multistep.inv(batch)
        if batch is not None:
            got.transitions.append(batch.reshape(-1))
        return got

    def _episodes(self, batch, got: Collected) -> None:
        """The finished episodes' returns: the team env reports the reward of a step, not of the episode."""
        reward = batch["next", "agents", "reward"][..., 0, 0]  # [N, T] the team's, unscaled
        done = batch["next", "done"].squeeze(-1)
        steps = batch["next", "steps"].squeeze(-1)
        for t in range(reward.shape[1]):
            self.running += reward[:, t]
            ended = done[:, t]
            got.returns.append(self.running[ended].clone())
            got.lengths.append(steps[:, t][ended])
            self.running[ended] = 0.0

    def update(self, sample, frames: int) -> dict[str, torch.Tensor]:
        s = self.s
        if s.loss.mixer == "independent":
            sample = U.independent_batch(sample)
        elif s.loss.mixer == "qmix":  # the mixer's state: every agent's observation (not stored twice)
            sample["state"] = sample["agents", "observation"].flatten(-2)
            sample["next", "state"] = sample["next", "agents", "observation"].flatten(-2)
        out = self.loss(sample)
        total, logged = out["loss"], {}
        if self.demos is not None:
            expert_loss = self.demos.loss(self.net, s.expert.batch_size, s.expert.margin)
            total = total + s.expert.weight * expert_loss
            logged["expert_margin_loss"] = expert_loss
        elif self.demos3d is not None and s.expert3d.weight > 0:
            expert_loss = self.demos3d.loss(self.net, s.expert3d.batch_size, s.expert3d.margin)
            total = total + s.expert3d.weight * expert_loss
            logged["expert_margin_loss"] = expert_loss
        gradient_step(total, self.optim, self.loss.parameters(), s.optim.max_grad_norm, self.target)
        return dict(logged, td_loss=out["loss"])

    def finished(self, history: list[dict], run: RunDir) -> None:
        from deepcov.figures.training import plot_dqn_history, shapes_title

        s, world = self.s, self.config.world
        if s.env.world == "3d":
            return  # the figure reads ratios to the joint optimum; the 3D team's are to the greedy team
        title = f"team of {self.k} ({s.loss.mixer}), observation {s.env.observation}, {shapes_title(world)}"
        plot_dqn_history(history, run.root, title)


def policy_from_checkpoint(data: dict, config: RunConfig, world: World) -> U.TeamQPolicy:
    """The greedy team of a team checkpoint ``data`` (stored config ``config``): ``(team, team_state) -> [B, K]``
    (and, for K = 1, ``(world, state) -> [B]``). CheckpointError (one line) when its world is not ``world``'s
    (objects aside) or its weights do not fit."""
    expect_learner(data, "team")
    if config.settings.env.world == "3d":
        return S.policy_from_checkpoint(data, config, world)
    if not isinstance(world, World):
        raise CheckpointError("a 2D team acts in the 2D world: give a 2D team cases file")

    def bare(c):
        return c.model_copy(update={"shapes": None, "points": None, "agents": 1})

    if bare(config.world) != bare(world.config):
        raise CheckpointError("it was trained on another world than the one it is asked to act in")
    s: TeamSettings = config.settings
    k = config.world.agents
    net = _network(world, s, k)
    load_state(net, data.get("model"), "model")
    net.to(world.device).eval()
    return U.TeamQPolicy(net, s.env.observation, k, s.env.teammates)


# ----------------------------------------------------------------- helpers
def _network(world: World, s: TeamSettings, k: int):
    m = s.model
    return U.make_network(world, k, s.env.observation, m.network, m.hidden, m.head, s.env.teammates)


def _demonstrations(
    config: RunConfig, device
) -> tuple[TeamDemonstrations | SplitDemonstrations | SizedDemonstrations | None, float]:
    """The demonstrations of the ``expert`` settings (``expert.labeller``: the joint optimum's or the split's, of
    every ``env.team_sizes`` where given; or None) and the seconds they took, on a world of their own seeded from
    the run's seed (a resumed run rebuilds the same ones)."""
    e: TeamExpertSettings = config.settings.expert
    if not e.objects:
        return None, 0.0
    t0 = time.perf_counter()
    world = World(config.world, device, seed=stream_seed(config.seed, "demonstrations"))
    gen = torch.Generator().manual_seed(stream_seed(config.seed, "pretraining"))
    env = config.settings.env
    observation, k, mates = env.observation, config.world.agents, env.teammates
    kind = TeamDemonstrations if e.labeller == "joint" else SplitDemonstrations
    if env.team_sizes is not None:  # the split's, of every size (settings: joint labels two agents only)
        kind, k = SizedDemonstrations, env.team_sizes
    with tqdm(total=e.objects, unit="object", dynamic_ncols=True, desc=f"{e.labeller} demonstrations") as bar:
        demos = kind(
            world, k, observation, e.objects, gen, mates, progress=bar.update, max_learner_states=e.max_learner_states
        )
    demos.demonstrate(e.episodes_per_object, e.eps, e.horizon)
    return demos, time.perf_counter() - t0
