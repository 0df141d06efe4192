"""Double DQN on the batched 3D world, read top to bottom (world3d.md §12).

training meshes -> World3D and its look-ahead tables -> ActionInNet Q-network (one head shared by the 126
actions, reading each action's look-ahead features) -> TorchRL's QValueActor, EGreedyModule, DQNLoss (double
DQN, target network), SoftUpdate, ReplayBuffer; the loop (step every environment, store, update, log, validate,
checkpoint) is the off-policy learners' one (``deepcov.learners.offpolicy.loop``), ``DQN3DLearner`` its hooks.

The replay buffer stores the compact states (pose, the targets seen as bits, steps), not the observations: an
observation is 5.5 kB, its state 24 bytes, and the features are formed again from the tables when a batch is
sampled (``Lookahead``). The learner steps ``World3D`` directly (the world is already batched; a TorchRL
Collector would add a TensorDict round trip per step for nothing). Validation plays the greedy network on meshes
of the training families drawn from their own seed and scores it against greedy next-best-view on the same cases.
"""

from __future__ import annotations

import contextlib
import time

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictSequential
from torchrl.data import Categorical, LazyTensorStorage, RandomSampler, ReplayBuffer
from torchrl.modules import EGreedyModule, QValueActor
from torchrl.objectives import DQNLoss, SoftUpdate
from tqdm import tqdm

from deepcov.learners.base import TrainResult
from deepcov.learners.dqn.builders import ActionInNet
from deepcov.learners.dqn3d.settings import FAMILIES_3D, DQN3DSettings, check_run
from deepcov.learners.offpolicy import loop
from deepcov.learners.offpolicy.loop import Collected, OffPolicyLearner, Warmup
from deepcov.learners.offpolicy.steps import gradient_step
from deepcov.runs.checkpoints import CheckpointError, expect_learner, load_state
from deepcov.runs.config import RunConfig
from deepcov.runs.rundir import Budget, RunDir
from deepcov.sim3d.world import STATE_FIELDS
from deepcov.util.seeding import stream_seed

SUMMARY_KEYS = ("success_rate", "mean_fraction_covered", "mean_steps", "ratio_to_greedy", "collisions")


def train(
    config: RunConfig, run: RunDir, *, resume: bool = False, device: str | None = None, budget: Budget | None = None
) -> TrainResult:
    """Train the 3D DQN into ``run`` until ``total_frames``, ``time_limit_s`` or the ``budget`` ends; ``resume``
    continues its last periodic checkpoint (its buffer refilled). Ctrl-C stops between two steps
    (KeyboardInterrupt) with the last periodic checkpoint intact."""

    check_run(config)
    return loop.train(config, run, DQN3DLearner, resume=resume, device=device, budget=budget)


def world_config(config: RunConfig):
    from deepcov.sim3d.config import World3DConfig

    return config.world3d or World3DConfig()


def training_cases(config: RunConfig):
    """The training meshes of a run (``ScenesSettings``): per family, seeds from (scenes.seed, family index)."""
    import numpy as np

    from deepcov.sim3d.cases import Case3D

    sc = config.settings.scenes
    cases = []
    for family in sc.families:
        rng = np.random.default_rng([sc.seed, FAMILIES_3D.index(family)])
        cases += [Case3D(family=family, seed=int(s)) for s in rng.choice(2**31, size=sc.per_family, replace=False)]
    return cases


def validation_cases(config: RunConfig):
    from deepcov.sim3d.cases import draw_cases

    s: DQN3DSettings = config.settings
    return draw_cases(s.logger.val_cases, s.logger.val_seed, s.scenes.families)


class DQN3DLearner(OffPolicyLearner):
    """The 3D DQN's hooks of the off-policy loop: it steps ``World3D`` itself, replays compact states, and
    validates against greedy next-best-view."""

    name = "dqn3d"
    summary_keys = SUMMARY_KEYS
    ratio_key = "ratio_to_greedy"

    def __init__(self, config: RunConfig, device, resume: bool):
        from deepcov.eval.scoring3d import run_episodes
        from deepcov.sim3d.cases import build_cases
        from deepcov.sim3d.observations import Lookahead
        from deepcov.sim3d.planners import GreedyNBV

        self.t0 = time.perf_counter()
        s: DQN3DSettings = config.settings
        self.s = s
        # the meshes (their tables are most of the set-up time) and the validation cases
        wconf = world_config(config)
        with _quiet():
            built = build_cases(training_cases(config), wconf, "score", device, cache=True)
            self.val = build_cases(validation_cases(config), wconf, "score", device, cache=True)
        self.world = world = built.world
        world.seed(stream_seed(config.seed, "world"))
        self.look, val_look = Lookahead(world), Lookahead(self.val.world)
        self.greedy_steps = [r["steps"] if r["success"] else None for r in run_episodes(self.val, GreedyNBV())]
        self.demos = demos = _demonstrations(config, world) if s.expert.episodes else None
        tqdm.write(
            f"dqn3d: {world.n_scenes} training meshes, {len(self.val)} validation cases ready in "
            f"{time.perf_counter() - self.t0:.0f} s"
        )

        # network, policy, loss, target network, optimizer, buffer
        self.net = net = build_network(world, s).to(device)
        spec = Categorical(wconf.n_actions, device=device)
        actor = QValueActor(net, in_keys=["observation"], spec=spec)
        c = s.collector
        self.egreedy = EGreedyModule(spec, c.eps_init, c.eps_end, c.eps_frames, device=device)
        self.policy = TensorDictSequential(actor, self.egreedy)
        if demos is not None and not resume:  # before the loss, whose target network starts as a copy of net
            _pretrain(net, demos, self.look, s, stream_seed(config.seed, "pretraining"))
        self.validate_first = demos is not None  # the pretrained network, before the first frame
        self.loss = DQNLoss(
            actor, loss_function=s.loss.loss_function, delay_value=True, double_dqn=s.loss.double_dqn, action_space=spec
        )
        self.loss.make_value_estimator(gamma=s.loss.gamma)
        self.target = SoftUpdate(self.loss, tau=s.loss.tau)
        self.optim = torch.optim.Adam(self.loss.parameters(), lr=s.optim.lr)
        self.buffer = ReplayBuffer(
            storage=LazyTensorStorage(s.buffer.buffer_size, device=device),
            sampler=RandomSampler(),
            batch_size=s.buffer.batch_size,
        )
        self.val_greedy = GreedyQ3D(net, val_look)
        self.warmup = Warmup(frames=max(c.init_random_frames, s.buffer.batch_size))
        self.state = None  # the episodes in flight: drawn at the first batch (a resumed run starts fresh ones)

    @property
    def setup_s(self) -> float:
        return time.perf_counter() - self.t0  # the meshes, tables and demonstrations count against the time limit

    # ------------------------------------------------------------- checkpoints
    def state_dict(self) -> dict:
        rng = dict(torch=torch.get_rng_state(), world=self.world.generator.get_state())
        return dict(
            model=self.net.state_dict(), loss=self.loss.state_dict(), optimizer=self.optim.state_dict(), rng=rng
        )

    def load_state_dict(self, data: dict) -> None:
        load_state(self.net, data.get("model"), "model")
        load_state(self.loss, data.get("loss"), "loss")
        load_state(self.optim, data.get("optimizer"), "optimizer")
        try:
            torch.set_rng_state(data["rng"]["torch"])
            self.world.generator.set_state(data["rng"]["world"])
        except (KeyError, TypeError, ValueError, RuntimeError) as err:
            raise CheckpointError(f"its training progress is malformed ({type(err).__name__})") from None

    def weights(self) -> dict:
        return self.net.state_dict()

    # ------------------------------------------------------------- the loop's hooks
    def collect(self, frames: int) -> Collected:
        world, c, n = self.world, self.s.collector, self.s.env.num_envs
        if self.state is None:
            self.state = world.reset(_draw_scenes(world, n))
            self.returns = torch.zeros(n, device=world.device)
        state, got = self.state, Collected(0)
        for _ in range(c.frames_per_batch // n):
            self.egreedy.eps.fill_(_epsilon(c, frames))
            with torch.no_grad():
                td = TensorDict({"observation": self.look(state)}, batch_size=[state.batch_size])
                action = self.policy(td)["action"] if frames >= c.init_random_frames else _random(world, state)
            out = world.step(state, action)
            got.transitions.append(_transition(state, action, out))
            self.returns += out.reward
            done = out.done
            got.returns.append(self.returns[done])
            got.lengths.append(out.state.steps[done])
            self.returns[done] = 0
            state = _reset_done(world, out.state, done)
            frames += state.batch_size
            got.frames += state.batch_size
        self.state = state
        return got

    def update(self, sample, frames: int) -> dict[str, torch.Tensor]:
        s = self.s
        out = self.loss(_loss_input(sample, self.look, s.loss.reward_scale))
        total, logged = out["loss"], {}
        if self.demos is not None and s.expert.weight > 0:
            expert_loss = self.demos.loss(self.net, self.look, s.expert.batch_size, s.expert.margin)
            total = total + s.expert.weight * expert_loss
            logged["expert_margin_loss"] = expert_loss
        gradient_step(total, self.optim, self.loss.parameters(), s.optim.max_grad_norm, self.target)
        return dict(logged, td_loss=out["loss"])

    def exploration(self) -> float:
        return self.egreedy.eps.item()

    def validate(self) -> dict:
        from deepcov.eval.scoring3d import run_episodes

        self.net.eval()
        summary = summarize(run_episodes(self.val, self.val_greedy), self.greedy_steps)
        self.net.train()
        return summary


# ----------------------------------------------------------------- policies
class GreedyQ3D:
    """The greedy policy of a 3D Q-network: ``policy(world, state) -> actions [B]`` (argmax Q, ties to the
    lowest action); ``q_values`` for search at decision time and the notebooks."""

    name = "dqn3d"

    def __init__(self, net, look):
        self.net = net
        self.look = look

    @torch.no_grad()
    def q_values(self, world, state) -> torch.Tensor:
        if self.look.world is not world:
            from deepcov.sim3d.observations import Lookahead

            self.look = Lookahead(world)
        return self.net(self.look(state))

    def __call__(self, world, state) -> torch.Tensor:
        return self.q_values(world, state).argmax(-1)


def build_network(world, s: DQN3DSettings) -> ActionInNet:
    from deepcov.sim3d.observations import layout

    return ActionInNet({k: v.to(world.device) for k, v in layout(world.config).items()}, s.model.hidden, s.model.head)


def policy_from_checkpoint(data: dict, config: RunConfig, world) -> GreedyQ3D:
    """The greedy policy of a 3D DQN checkpoint for the 3D world ``world`` (any meshes and number of targets);
    CheckpointError (one line) when ``world`` is not a 3D world of the checkpoint's lattice and camera."""
    from deepcov.sim3d.observations import Lookahead

    expect_learner(data, "dqn3d")
    if not hasattr(world, "scenes"):
        raise CheckpointError("a 3D DQN acts in the 3D world: give a 3D cases file")
    ignore = {"n_points": None, "max_steps": None}
    if world_config(config).model_copy(update=ignore) != world.config.model_copy(update=ignore):
        raise CheckpointError("it was trained on another 3D lattice or camera than the cases' world")
    net = build_network(world, config.settings)
    load_state(net, data.get("model"), "model")
    net.to(world.device).eval()
    return GreedyQ3D(net, Lookahead(world))


# ----------------------------------------------------------------- scoring
def summarize(results: list[dict], reference: list[int | None]) -> dict:
    """``scoring3d.summarize``'s success, coverage, steps and collisions, with the mean over the cases both
    solved of steps / the reference planner's steps (``ratio_to_greedy``)."""
    from deepcov.eval.scoring3d import summarize as base

    out = base(results)
    ratios = [r["steps"] / g for r, g in zip(results, reference, strict=True) if r["success"] and g]
    out["ratio_to_greedy"] = sum(ratios) / len(ratios) if ratios else None
    return {k: out[k] for k in SUMMARY_KEYS}


# ----------------------------------------------------------------- helpers
def _draw_scenes(world, n: int) -> torch.Tensor:
    return torch.randint(world.n_scenes, (n,), generator=world.generator, device=world.device)


def _random(world, state) -> torch.Tensor:
    return torch.randint(world.config.n_actions, (state.batch_size,), generator=world.generator, device=world.device)


def _reset_done(world, state, done: torch.Tensor):
    """``state`` with a fresh episode (a new mesh and start) wherever ``done``."""
    if not bool(done.any()):
        return state
    fresh = world.reset(_draw_scenes(world, int(done.sum())))
    fields = {}
    for name in STATE_FIELDS:
        value = getattr(state, name).clone()
        value[done] = getattr(fresh, name)
        fields[name] = value
    return state.replace(**fields)


def _transition(state, action, out) -> TensorDict:
    data = {name: getattr(state, name) for name in STATE_FIELDS}
    data.update({f"next_{name}": getattr(out.state, name) for name in STATE_FIELDS})
    data.update(action=action, reward=out.reward, terminated=out.terminated, truncated=out.truncated)
    return TensorDict(data, batch_size=[state.batch_size])


def _loss_input(sample: TensorDict, look, reward_scale: float) -> TensorDict:
    """DQNLoss's input from replayed compact states: both observations formed again from the tables."""
    from deepcov.sim3d.world import State3D

    now = State3D(*(sample[name] for name in STATE_FIELDS))
    after = State3D(*(sample[f"next_{name}"] for name in STATE_FIELDS))
    both = look(State3D(*(torch.cat([getattr(now, f), getattr(after, f)]) for f in STATE_FIELDS)))
    obs, next_obs = both.chunk(2)
    terminated = sample["terminated"].unsqueeze(-1)
    done = terminated | sample["truncated"].unsqueeze(-1)
    return TensorDict(
        {
            "observation": obs,
            "action": sample["action"],
            "next": {
                "observation": next_obs,
                "reward": (sample["reward"] * reward_scale).unsqueeze(-1),
                "terminated": terminated,
                "done": done,
            },
        },
        batch_size=sample.batch_size,
    )


def _demonstrations(config: RunConfig, world):
    """The planner's labelled states (``expert``), from a generator of the run's own seed."""
    from deepcov.eval.scoring3d import make_policy
    from deepcov.learners.dqn3d.expert import Demonstrations3D

    e = config.settings.expert
    gen = torch.Generator().manual_seed(stream_seed(config.seed, "demonstrations"))
    t0 = time.perf_counter()
    demos = Demonstrations3D(world, make_policy(e.planner), e.episodes, e.eps, e.horizon, gen)
    tqdm.write(f"dqn3d: {len(demos)} states labelled by {e.planner} in {time.perf_counter() - t0:.0f} s")
    return demos


def _pretrain(net, demos, look, s: DQN3DSettings, seed: int) -> None:
    """``pretrain_steps`` Adam steps (their own) on the large-margin loss alone, before the first frame."""
    e = s.expert
    gen = torch.Generator().manual_seed(seed)
    optim = torch.optim.Adam(net.parameters(), lr=s.optim.lr)
    for _ in tqdm(range(e.pretrain_steps), unit="step", dynamic_ncols=True, desc=f"pretraining on {e.planner}"):
        loss = demos.loss(net, look, e.batch_size, e.margin, gen)
        optim.zero_grad()
        loss.backward()
        optim.step()


def _epsilon(c, frames: int) -> float:
    """ε after ``frames``: linear from eps_init to eps_end over eps_frames after the random frames."""
    done = min(max(frames - c.init_random_frames, 0) / c.eps_frames, 1.0)
    return c.eps_init + (c.eps_end - c.eps_init) * done


@contextlib.contextmanager
def _quiet():
    """Training meshes with points no pose sees are expected (they leave them out of the targets): no warning."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        yield
