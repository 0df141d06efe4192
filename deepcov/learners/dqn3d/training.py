"""Double DQN on the batched 3D world, read top to bottom (world3d.md §12).

training meshes -> World3D and its look-ahead tables -> ActionInNet Q-network (one head shared by the 126
actions, reading each action's look-ahead features) -> TorchRL's QValueActor, EGreedyModule, DQNLoss (double
DQN, target network), SoftUpdate, ReplayBuffer -> loop: step every environment, store, update, log, validate,
checkpoint.

The replay buffer stores the compact states (pose, the targets seen as bits, steps), not the observations: an
observation is 5.5 kB, its state 24 bytes, and the features are formed again from the tables when a batch is
sampled (``Lookahead``). The loop steps ``World3D`` directly (the world is already batched; a TorchRL Collector
would add a TensorDict round trip per step for nothing). Validation plays the greedy network on meshes of the
training families drawn from their own seed and scores it against greedy next-best-view on the same cases.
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

from deepcov.eval.scoring import better
from deepcov.learners.base import TrainResult
from deepcov.learners.dqn.builders import ActionInNet
from deepcov.learners.dqn3d.settings import FAMILIES_3D, DQN3DSettings, check_run
from deepcov.runs.checkpoints import (
    CheckpointError,
    checkpoint_header,
    expect_learner,
    load_resume_checkpoint,
    load_state,
    save_checkpoint,
)
from deepcov.runs.config import RunConfig
from deepcov.runs.metrics import MetricsLogger
from deepcov.runs.rundir import Budget, RunDir
from deepcov.runs.train_stats import TrainingStats
from deepcov.sim3d.world import STATE_FIELDS
from deepcov.util.interrupt import deferred_interrupt
from deepcov.util.seeding import stream_seed

SUMMARY_KEYS = ("success_rate", "mean_fraction_covered", "mean_steps", "ratio_to_greedy", "collisions")


def train(
    config: RunConfig, run: RunDir, *, resume: bool = False, device: str | None = None, budget: Budget | None = None
) -> TrainResult:
    """Train the 3D DQN into ``run`` until ``total_frames``, ``time_limit_s`` or the ``budget`` ends; ``resume``
    continues its last periodic checkpoint (its buffer refilled). Ctrl-C stops between two steps
    (KeyboardInterrupt) with the last periodic checkpoint intact."""
    from deepcov.util.devices import resolve_device

    check_run(config)
    s: DQN3DSettings = config.settings
    device = resolve_device(device or s.env.device, "--device" if device else "settings.env.device")
    owned = run.prepare(config, resume)
    try:
        with deferred_interrupt() as interrupt, contextlib.ExitStack() as cleanup:
            return _train(config, run, resume, device, budget or Budget(), interrupt, cleanup)
    finally:
        if owned:
            run.release()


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


def _train(config: RunConfig, run: RunDir, resume, device, budget: Budget, interrupt, cleanup) -> TrainResult:
    from deepcov.eval.scoring3d import run_episodes
    from deepcov.sim3d.cases import build_cases
    from deepcov.sim3d.observations import Lookahead
    from deepcov.sim3d.planners import GreedyNBV

    s: DQN3DSettings = config.settings
    torch.set_num_threads(s.env.threads)
    torch.manual_seed(stream_seed(config.seed, "torch"))
    t_start = time.perf_counter()

    # the meshes (their tables are most of the set-up time) and the validation cases
    wconf = world_config(config)
    with _quiet():
        built = build_cases(training_cases(config), wconf, "score", device, cache=True)
        val = build_cases(validation_cases(config), wconf, "score", device, cache=True)
    world = built.world
    world.seed(stream_seed(config.seed, "world"))
    look, val_look = Lookahead(world), Lookahead(val.world)
    greedy_steps = [r["steps"] if r["success"] else None for r in run_episodes(val, GreedyNBV())]
    demos = _demonstrations(config, world) if s.expert.episodes else None
    tqdm.write(
        f"dqn3d: {world.n_scenes} training meshes, {len(val)} validation cases ready in "
        f"{time.perf_counter() - t_start:.0f} s"
    )

    # network, policy, loss, target network, optimizer, buffer
    net = build_network(world, s).to(device)
    spec = Categorical(wconf.n_actions, device=device)
    actor = QValueActor(net, in_keys=["observation"], spec=spec)
    c = s.collector
    egreedy = EGreedyModule(spec, c.eps_init, c.eps_end, c.eps_frames, device=device)
    policy = TensorDictSequential(actor, egreedy)
    if demos is not None and not resume:  # before the loss, whose target network starts as a copy of net
        _pretrain(net, demos, look, s, stream_seed(config.seed, "pretraining"))
    loss = DQNLoss(
        actor, loss_function=s.loss.loss_function, delay_value=True, double_dqn=s.loss.double_dqn, action_space=spec
    )
    loss.make_value_estimator(gamma=s.loss.gamma)
    target = SoftUpdate(loss, tau=s.loss.tau)
    optim = torch.optim.Adam(loss.parameters(), lr=s.optim.lr)
    buffer = ReplayBuffer(
        storage=LazyTensorStorage(s.buffer.buffer_size, device=device),
        sampler=RandomSampler(),
        batch_size=s.buffer.batch_size,
    )
    val_greedy = GreedyQ3D(net, val_look)

    frames, history, best = 0, [], None
    if resume:
        frames, history, best = _restore(run, config, net, loss, optim, world)
    logger = MetricsLogger(run.root, purge_step=frames + 1 if resume else None)
    if not resume:
        logger.hyperparameters(config)
    end = min(c.total_frames, budget.frames or c.total_frames)
    bar = tqdm(total=end, initial=frames, unit="frame", dynamic_ncols=True, desc="dqn3d")
    cleanup.callback(bar.close)
    setup_s = time.perf_counter() - t_start
    t_start = time.perf_counter() - setup_s  # the set-up counts against the time limit
    if resume and history:
        t_start -= history[-1]["wall_s"] - setup_s  # the wall time of the sessions before

    def out_of_time() -> bool:
        return budget.spent(frames) or c.time_limit_s is not None and time.perf_counter() - t_start > c.time_limit_s

    def validate() -> None:
        nonlocal best
        net.eval()
        summary = summarize(run_episodes(val, val_greedy), greedy_steps)
        net.train()
        history.append(dict(frames=frames, wall_s=time.perf_counter() - t_start, **summary))
        if better(summary, best and best["summary"], ratio="ratio_to_greedy"):
            best = dict(summary=history[-1], model={k: v.clone() for k, v in net.state_dict().items()})
        logger.scalars(frames, "validation", summary)
        ratio = summary["ratio_to_greedy"]
        bar.set_postfix(success=f"{summary['success_rate']:.3f}", greedy="-" if ratio is None else f"{ratio:.3f}")

    if demos is not None and not resume:
        validate()  # the pretrained network, before the first frame
    state = world.reset(_draw_scenes(world, s.env.num_envs))
    returns = torch.zeros(s.env.num_envs, device=device)
    stats = TrainingStats()
    next_log, next_val = _after(frames, s.logger.log_every_frames), _after(frames, s.logger.val_every_frames)
    next_ckpt = _after(frames, s.logger.checkpoint_every_frames)
    steps_per_batch = c.frames_per_batch // s.env.num_envs
    while frames < end and not out_of_time():
        interrupt.check()
        t0 = time.perf_counter()
        for _ in range(steps_per_batch):
            egreedy.eps.fill_(_epsilon(c, frames))
            with torch.no_grad():
                td = TensorDict({"observation": look(state)}, batch_size=[state.batch_size])
                action = policy(td)["action"] if frames >= c.init_random_frames else _random(world, state)
            out = world.step(state, action)
            buffer.extend(_transition(state, action, out))
            returns += out.reward
            done = out.done
            stats.episodes(returns[done], out.state.steps[done])
            returns[done] = 0
            state = _reset_done(world, out.state, done)
            frames += state.batch_size
        t1 = time.perf_counter()
        if frames >= max(c.init_random_frames, s.buffer.batch_size):
            for _ in range(s.optim.updates_per_batch):
                sample = buffer.sample()
                out_loss = loss(_loss_input(sample, look, s.loss.reward_scale))
                total = out_loss["loss"]
                if demos is not None and s.expert.weight > 0:
                    expert_loss = demos.loss(net, look, s.expert.batch_size, s.expert.margin)
                    total = total + s.expert.weight * expert_loss
                    stats.loss("expert_margin_loss", expert_loss)
                optim.zero_grad()
                total.backward()
                torch.nn.utils.clip_grad_norm_(loss.parameters(), s.optim.max_grad_norm)
                optim.step()
                target.step()
                stats.loss("td_loss", out_loss["loss"])
        stats.timing(c.frames_per_batch, t1 - t0, time.perf_counter() - t1)
        bar.update(min(c.frames_per_batch, bar.total - bar.n))
        if frames >= next_log:
            next_log = _after(frames, s.logger.log_every_frames)
            stats.log(logger, frames, egreedy.eps.item())
        if frames >= next_val:
            next_val = _after(frames, s.logger.val_every_frames)
            validate()
        if frames >= next_ckpt and frames < end:
            next_ckpt = _after(frames, s.logger.checkpoint_every_frames)
            data = _checkpoint(config, net, loss, optim, world, frames, history, best)
            save_checkpoint(data, run.periodic_checkpoint(frames), frames)
            logger.flush()
            run.checkpointed(run.periodic_checkpoint(frames), frames)
    if not history or history[-1]["frames"] != frames:
        validate()
    bar.close()
    final = _checkpoint(config, net, loss, optim, world, frames, history, best)
    final["wall_s"] = time.perf_counter() - t_start
    kept = history[-1]
    if s.logger.keep_best and best is not None:
        final.update(model=best["model"], model_last=final["model"], selected=best["summary"])
        kept = best["summary"]
    final["validation"] = {k: kept[k] for k in SUMMARY_KEYS}
    save_checkpoint(final, run.final_checkpoint, frames)
    logger.close()
    return TrainResult(steps=frames, validation=final["validation"])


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


def _checkpoint(config, net, loss, optim, world, frames, history, best) -> dict:
    return dict(
        **checkpoint_header(config),
        model=net.state_dict(),
        loss=loss.state_dict(),
        optimizer=optim.state_dict(),
        rng=dict(torch=torch.get_rng_state(), world=world.generator.get_state()),
        frames=frames,
        history=history,
        best=best,
    )


def _restore(run: RunDir, config, net, loss, optim, world) -> tuple[int, list, dict | None]:
    path = run.latest_checkpoint()
    if path is None:
        raise ValueError(f"--resume: {run.root} holds no periodic checkpoint")
    data = load_resume_checkpoint(path, config)
    load_state(net, data["model"], "model")
    load_state(loss, data["loss"], "loss")
    load_state(optim, data["optimizer"], "optimizer")
    torch.set_rng_state(data["rng"]["torch"])
    world.generator.set_state(data["rng"]["world"])
    return data["frames"], data["history"], data["best"]


@contextlib.contextmanager
def _quiet():
    """Training meshes with points no pose sees are expected (they leave them out of the targets): no warning."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        yield


def _after(frames: int, every: int) -> int:
    return (frames // every + 1) * every
