"""The team learner, read top to bottom: K cameras, one shared Q-network, value decomposition (team.md §6).

make the TorchRL team env (``deepcov.envs.torchrl_team``, grouped specs) -> the shared Q-network and its
Q-actor on ``("agents", ...)`` -> EGreedyModule (each agent's action explored on its own) -> Collector ->
MultiStepTransform (n-step returns of the team's reward) -> ReplayBuffer -> QMixerLoss with a VDN or QMIX
mixer, or a DQNLoss per agent (``loss.mixer: independent``, the baseline) -> SoftUpdate target networks ->
loop: collect, extend, update, log, validate against the joint optimum, checkpoint. With ``expert`` (two agents),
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

import contextlib
import time

import torch
from tensordict.nn import TensorDictSequential
from torchrl.collectors import Collector
from torchrl.envs import ExplorationType, MultiStepTransform, set_exploration_type
from torchrl.modules import EGreedyModule
from torchrl.objectives import SoftUpdate
from tqdm import tqdm

from deepcov.envs.torchrl_team import CoverageTeamTorchRLEnv
from deepcov.eval.scoring import better
from deepcov.learners.base import TrainResult
from deepcov.learners.dqn.expert import pretrain
from deepcov.learners.dqn.settings import ExpertSettings
from deepcov.learners.team import builders as U
from deepcov.learners.team.expert import TeamDemonstrations
from deepcov.learners.team.settings import TeamSettings
from deepcov.runs.checkpoints import (
    CheckpointError,
    checkpoint_header,
    expect_learner,
    load_resume_checkpoint,
    load_state,
    save_checkpoint,
)
from deepcov.runs.config import RunConfig
from deepcov.runs.metrics import VALIDATION_KEYS, MetricsLogger
from deepcov.runs.rundir import Budget, RunDir
from deepcov.runs.train_stats import TrainingStats
from deepcov.sim.cases import validation_set
from deepcov.sim.team import observation_size, team_cases
from deepcov.sim.world import World
from deepcov.util.devices import resolve_device
from deepcov.util.interrupt import deferred_interrupt
from deepcov.util.seeding import stream_seed


def train(
    config: RunConfig, run: RunDir, *, resume: bool = False, device: str | None = None, budget: Budget | None = None
) -> TrainResult:
    """Train the team into ``run`` until ``total_frames``, ``time_limit_s`` or the ``budget`` ends; ``resume``
    continues its last periodic checkpoint. Ctrl-C stops between two steps with the last checkpoint intact."""
    s: TeamSettings = config.settings
    device = resolve_device(device or s.env.device, "--device" if device else "settings.env.device")
    owned = run.prepare(config, resume)
    try:
        with deferred_interrupt() as interrupt, contextlib.ExitStack() as cleanup:
            return _train(config, run, resume, device, budget or Budget(), interrupt, cleanup)
    finally:
        if owned:
            run.release()


def validation_cases(config: RunConfig, device) -> U.TeamValidation:
    """The team's validation: ``logger.val_cases`` cases of ``validation_set`` (seed ``logger.val_seed``), agent 0
    at the case's start and the others drawn by ``team_cases`` (seed ``val_seed`` + the case's index)."""
    s: TeamSettings = config.settings
    world = World(config.world, device, seed=0)
    cases = validation_set(world, s.logger.val_cases, s.logger.val_seed)
    starts = team_cases(world, cases.objects, cases.start_cells, config.world.agents, s.logger.val_seed)
    return U.TeamValidation(world, cases.objects, starts)


def _train(config: RunConfig, run: RunDir, resume, device, budget: Budget, interrupt, cleanup) -> TrainResult:
    s: TeamSettings = config.settings
    k = config.world.agents
    torch.set_num_threads(s.env.threads)
    torch.manual_seed(stream_seed(config.seed, "torch"))

    world = World(config.world, device, seed=stream_seed(config.seed, "world"))
    env = CoverageTeamTorchRLEnv(world, n_agents=k, num_envs=s.env.num_envs, observation=s.env.observation)
    net = _network(world, s, k).to(device)
    if s.model.init_from is not None and not resume:
        U.init_from_dqn(net, s.model.init_from)
    demos, demos_s = _demonstrations(config, device)
    if demos is not None and not resume:  # before the loss, whose target network starts as a copy of net
        demos_s += pretrain(net, demos, s.expert, s.optim.lr, stream_seed(config.seed, "pretraining"))
    actor = U.make_actor(net, world.config.n_actions)
    egreedy = EGreedyModule(
        env.full_action_spec_unbatched,
        s.collector.eps_init,
        s.collector.eps_end,
        s.collector.eps_frames,
        action_key=U.AGENT_KEYS["action"],
        device=device,
    )
    policy = TensorDictSequential(actor, egreedy)
    state_dim = k * observation_size(world, k, s.env.observation)
    loss = U.make_loss(
        actor,
        net,
        mixer=s.loss.mixer,
        k=k,
        n_actions=world.config.n_actions,
        state_dim=state_dim,
        embed=s.loss.mixing_embed_dim,
        loss_function=s.loss.loss_function,
        gamma=s.loss.gamma,
        device=device,
    )
    target = SoftUpdate(loss, tau=s.loss.tau)
    optim = torch.optim.Adam(loss.parameters(), lr=s.optim.lr)
    buffer = U.make_buffer(world, k, s.env.observation, s.buffer.buffer_size, s.buffer.batch_size, device)
    multistep = MultiStepTransform(s.loss.n_steps, s.loss.gamma) if s.loss.n_steps > 1 else None
    validation = validation_cases(config, device)
    greedy = U.TeamQPolicy(net, s.env.observation, k)

    frames, history, best = 0, [], None
    if resume:
        frames, history, best = _restore(run, config, net, loss, optim, egreedy, world, demos)
    logger = MetricsLogger(run.root, purge_step=frames + 1 if resume else None)
    if not resume:
        logger.hyperparameters(config)
    end = min(s.collector.total_frames, budget.frames or s.collector.total_frames)
    per_batch = s.collector.frames_per_batch
    collector = Collector(
        env,
        policy,
        frames_per_batch=per_batch,
        total_frames=_round_up(max(end - frames, 1), per_batch),
        init_random_frames=_round_up(max(s.collector.init_random_frames - frames, 0), per_batch),
        device=device,
        storing_device=device,
        auto_register_policy_transforms=False,
    )
    learn_after = s.collector.init_random_frames if not resume else per_batch
    next_log, next_val = _after(frames, s.logger.log_every_frames), _after(frames, s.logger.val_every_frames)
    next_ckpt = _after(frames, s.logger.checkpoint_every_frames)
    next_dagger = _after(frames, s.expert.dagger_every_frames or 1)
    bar = tqdm(total=end, initial=frames, unit="frame", dynamic_ncols=True, desc=f"team ({s.loss.mixer}, K={k})")
    cleanup.callback(bar.close)
    stats = _TeamStats(s.env.num_envs, device)
    t_start = time.perf_counter() - demos_s  # the joint optimum's demonstrations count against the time limit

    def out_of_time() -> bool:
        limit = s.collector.time_limit_s
        return budget.spent(frames) or limit is not None and time.perf_counter() - t_start > limit

    def validate() -> None:
        nonlocal best
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            summary = validation(greedy)
        history.append(dict(frames=frames, wall_s=time.perf_counter() - t_start, **summary))
        if better(summary, best and best["summary"]):
            best = dict(summary=history[-1], model={key: v.clone() for key, v in net.state_dict().items()})
        logger.validation(frames, summary)
        ratio = summary["ratio_to_optimal"]
        bar.set_postfix(success=f"{summary['success_rate']:.3f}", ratio="-" if ratio is None else f"{ratio:.3f}")

    for batch in collector:
        interrupt.check()
        if frames >= end or out_of_time():
            break
        t_collected = time.perf_counter()
        n = batch.numel()
        frames += n
        _anneal(egreedy, frames)
        stats.team_episodes(batch)
        # the team's reward once, at the root (QMixerLoss and MultiStepTransform read it there)
        batch["next", "reward"] = batch["next", "agents", "reward"][..., 0, :] * s.loss.reward_scale
        batch = batch.exclude(
            "collector",
            "state",
            ("next", "state"),
            ("agents", "action_value"),
            ("agents", "chosen_action_value"),
            ("next", "agents", "reward"),
        )
        if multistep is not None:
            batch = multistep.inv(batch)
        if batch is not None:
            buffer.extend(batch.reshape(-1))
        if len(buffer) >= max(learn_after, s.buffer.batch_size):
            for _ in range(s.optim.updates_per_batch):
                interrupt.check()
                sample = buffer.sample()
                if s.loss.mixer == "independent":
                    sample = U.independent_batch(sample)
                elif s.loss.mixer == "qmix":  # the mixer's state: every agent's observation (not stored twice)
                    sample["state"] = sample["agents", "observation"].flatten(-2)
                    sample["next", "state"] = sample["next", "agents", "observation"].flatten(-2)
                out = loss(sample)
                total = out["loss"]
                if demos is not None:
                    expert_loss = demos.loss(net, s.expert.batch_size, s.expert.margin)
                    total = total + s.expert.weight * expert_loss
                    stats.loss("expert_margin_loss", expert_loss)
                optim.zero_grad()
                total.backward()
                torch.nn.utils.clip_grad_norm_(loss.parameters(), s.optim.max_grad_norm)
                optim.step()
                target.step()
                stats.loss("td_loss", out["loss"])
        if demos is not None and s.expert.dagger_every_frames and frames >= next_dagger:
            next_dagger = _after(frames, s.expert.dagger_every_frames)
            demos.play_learner(net, s.expert.episodes_per_object, s.expert.eps, s.expert.horizon)
        collector.update_policy_weights_()
        stats.timing(n, t_collected - stats.t_last, time.perf_counter() - t_collected)
        bar.update(min(n, bar.total - bar.n))
        if frames >= next_log:
            next_log = _after(frames, s.logger.log_every_frames)
            stats.log(logger, frames, egreedy.eps.item())
        if frames >= next_val or frames >= end or out_of_time():
            next_val = _after(frames, s.logger.val_every_frames)
            validate()
        if frames >= next_ckpt and frames < end:
            next_ckpt = _after(frames, s.logger.checkpoint_every_frames)
            data = _checkpoint_data(config, net, loss, optim, egreedy, world, frames, history, best, demos)
            data["wall_s"] = budget.elapsed()
            save_checkpoint(data, run.periodic_checkpoint(frames), frames)
            logger.flush()
            run.checkpointed(run.periodic_checkpoint(frames), frames)
        stats.t_last = time.perf_counter()
    if not history or history[-1]["frames"] != frames:
        validate()
    bar.close()
    collector.shutdown()
    final = _checkpoint_data(config, net, loss, optim, egreedy, world, frames, history, best, demos)
    final["wall_s"] = budget.elapsed()
    kept = history[-1]
    if s.logger.keep_best and best is not None:
        final.update(model=best["model"], model_last=final["model"], selected=best["summary"])
        kept = best["summary"]
    final["validation"] = {key: kept[key] for key in VALIDATION_KEYS}
    save_checkpoint(final, run.final_checkpoint, frames)
    from deepcov.figures.training import plot_dqn_history, shapes_title

    title = f"team of {k} ({s.loss.mixer}), observation {s.env.observation}, {shapes_title(config.world)}"
    plot_dqn_history(history, run.root, title)
    logger.close()
    return TrainResult(steps=frames, validation=final["validation"])


def policy_from_checkpoint(data: dict, config: RunConfig, world: World) -> U.TeamQPolicy:
    """The greedy team of a team checkpoint ``data`` (stored config ``config``): ``(team, team_state) -> [B, K]``
    (and, for K = 1, ``(world, state) -> [B]``). CheckpointError (one line) when its world is not ``world``'s
    (objects aside) or its weights do not fit."""
    expect_learner(data, "team")

    def bare(c):
        return c.model_copy(update={"shapes": None, "points": None, "agents": 1})

    if bare(config.world) != bare(world.config):
        raise CheckpointError("it was trained on another world than the one it is asked to act in")
    s: TeamSettings = config.settings
    k = config.world.agents
    net = _network(world, s, k)
    load_state(net, data.get("model"), "model")
    net.to(world.device).eval()
    return U.TeamQPolicy(net, s.env.observation, k)


# ----------------------------------------------------------------- helpers
def _network(world: World, s: TeamSettings, k: int):
    m = s.model
    return U.make_network(world, k, s.env.observation, m.network, m.hidden, m.head)


def _checkpoint_data(config, net, loss, optim, egreedy, world, frames, history, best, demos) -> dict:
    # the learner's labelled states are not kept (hundreds of MB): a resumed run has the joint optimum's own
    return dict(
        demonstrations=None if demos is None else demos.state_dict(states=False),
        **checkpoint_header(config),
        model=net.state_dict(),
        loss=loss.state_dict(),
        optimizer=optim.state_dict(),
        egreedy=egreedy.state_dict(),
        rng=dict(torch=torch.get_rng_state(), world=world.generator.get_state()),
        frames=frames,
        history=history,
        best=best,
    )


def _restore(run: RunDir, config: RunConfig, net, loss, optim, egreedy, world, demos) -> tuple[int, list, dict | None]:
    path = run.latest_checkpoint()
    if path is None:
        raise ValueError(f"--resume: {run.root} holds no periodic checkpoint")
    data = load_resume_checkpoint(path, config)
    for part, module in (("model", net), ("loss", loss), ("optimizer", optim), ("egreedy", egreedy)):
        load_state(module, data.get(part), part)
    try:
        frames, history, best = int(data["frames"]), list(data["history"]), data.get("best")
        torch.set_rng_state(data["rng"]["torch"])
        world.generator.set_state(data["rng"]["world"])
        if demos is not None:
            demos.load_state_dict(data["demonstrations"])
    except (KeyError, TypeError, ValueError, RuntimeError) as err:
        raise CheckpointError(f"its training progress is malformed ({type(err).__name__})") from None
    return frames, history, best


def _demonstrations(config: RunConfig, device) -> tuple[TeamDemonstrations | None, float]:
    """The joint optimum's demonstrations of the ``expert`` settings (or None) and the seconds they took, on a
    world of their own seeded from the run's seed (a resumed run rebuilds the same ones)."""
    e: ExpertSettings = config.settings.expert
    if not e.objects:
        return None, 0.0
    t0 = time.perf_counter()
    world = World(config.world, device, seed=stream_seed(config.seed, "demonstrations"))
    gen = torch.Generator().manual_seed(stream_seed(config.seed, "pretraining"))
    observation, k = config.settings.env.observation, config.world.agents
    with tqdm(total=e.objects, unit="object", dynamic_ncols=True, desc="joint-optimum demonstrations") as bar:
        demos = TeamDemonstrations(
            world, k, observation, e.objects, gen, progress=bar.update, max_learner_states=e.max_learner_states
        )
    demos.demonstrate(e.episodes_per_object, e.eps, e.horizon)
    return demos, time.perf_counter() - t0


def _anneal(egreedy: EGreedyModule, frames: int) -> None:
    done = min(frames / egreedy.annealing_num_steps, 1.0)
    egreedy.eps.fill_(
        max(egreedy.eps_end.item(), egreedy.eps_init.item() - (egreedy.eps_init - egreedy.eps_end).item() * done)
    )


def _round_up(n: int, k: int) -> int:
    return -(-n // k) * k


def _after(frames: int, every: int) -> int:
    return (frames // every + 1) * every


class _TeamStats(TrainingStats):
    """``TrainingStats`` with each env's running return: the team env reports the reward of a step, not of the
    episode."""

    def __init__(self, num_envs: int, device):
        super().__init__()
        self.running = torch.zeros(num_envs, device=device)  # the return so far of each env's episode

    def team_episodes(self, batch) -> None:
        reward = batch["next", "agents", "reward"][..., 0, 0]  # [N, T] the team's, unscaled
        done = batch["next", "done"].squeeze(-1)
        steps = batch["next", "steps"].squeeze(-1)
        for t in range(reward.shape[1]):
            self.running += reward[:, t]
            ended = done[:, t]
            self.episodes(self.running[ended].clone(), steps[:, t][ended])
            self.running[ended] = 0.0
