"""Double DQN on the batched TorchRL coverage env, read top to bottom.

make env -> make Q-network and ε-greedy policy -> Collector -> ReplayBuffer -> DQNLoss
(double DQN, target network) -> loop: collect, extend, update, log, validate, checkpoint.
A new random object is drawn every episode (``world.shapes: null``). Builders live in
``builders``; observation builders in ``deepcov.sim.observations``. The settings are grouped as
TorchRL's own configs are: ``env``, ``collector``, ``buffer``, ``optim``, ``loss``, ``model``,
``logger`` (``DQNSettings``).

Checkpoints (atomic, ``RunDir``): model, loss module (online and target networks),
optimizer, ε-greedy state, torch and world RNG states, frame count, validation history,
the best-validated weights so far, and the replay buffer contents when ``buffer.checkpoint_buffer``
is true. With ``logger.keep_best`` the final checkpoint's ``model`` is the best-validated one
(validation cases only; held-out cases are never seen) and ``model_last`` the last. A periodic
checkpoint also holds the run's state (``_run_state``: the episodes in flight, the n-step window,
the target-update counter, the validation world's generator), so a run resumed from one with its
buffer ends bit-identical to the uninterrupted run. Without the buffer a resumed run refills it
before learning again and samples other transitions, so its weights differ (README, "Resume").
"""

from __future__ import annotations

import contextlib
import time

import torch
import torch.nn.functional as F
from tensordict.nn import TensorDictSequential
from torchrl.collectors import Collector
from torchrl.envs import ExplorationType, MultiStepTransform, set_exploration_type
from torchrl.modules import EGreedyModule
from torchrl.objectives import HardUpdate, SoftUpdate
from tqdm import tqdm

from deepcov.eval.scoring import Validation, better, reference_world
from deepcov.learners.base import TrainResult
from deepcov.learners.dqn import builders as U
from deepcov.learners.dqn import resume as R
from deepcov.learners.dqn.expert import Demonstrations, pretrain
from deepcov.learners.dqn.settings import DQNSettings, ExpertSettings
from deepcov.runs.checkpoints import (
    CheckpointError,
    expect_learner,
    load_state,
    save_checkpoint,
)
from deepcov.runs.config import RunConfig
from deepcov.runs.metrics import VALIDATION_KEYS, MetricsLogger
from deepcov.runs.rundir import Budget, RunDir
from deepcov.runs.train_stats import TrainingStats
from deepcov.sim.cases import validation_set
from deepcov.sim.episodes import record_episode
from deepcov.sim.world import World
from deepcov.util.devices import resolve_device
from deepcov.util.interrupt import deferred_interrupt
from deepcov.util.seeding import stream_seed


def train(
    config: RunConfig, run: RunDir, *, resume: bool = False, device: str | None = None, budget: Budget | None = None
) -> TrainResult:
    """Train the DQN into ``run`` until ``total_frames``, ``time_limit_s`` or the ``budget`` ends;
    ``resume`` continues its last periodic checkpoint. Ctrl-C stops between two steps
    (KeyboardInterrupt) with the last periodic checkpoint intact."""
    s: DQNSettings = config.settings
    device = resolve_device(device or s.env.device, "--device" if device else "settings.env.device")
    owned = run.prepare(config, resume)  # run_training has done it already (then a no-op)
    try:
        with deferred_interrupt() as interrupt, contextlib.ExitStack() as cleanup:
            return _train(config, run, resume, device, budget or Budget(), interrupt, cleanup)
    finally:
        if owned:
            run.release()


def _train(config: RunConfig, run: RunDir, resume, device, budget: Budget, interrupt, cleanup) -> TrainResult:
    s: DQNSettings = config.settings
    torch.set_num_threads(s.env.threads)
    torch.manual_seed(stream_seed(config.seed, "torch"))

    # env and model
    world = World(config.world, device, seed=stream_seed(config.seed, "world"))
    aux, aux_collision = s.loss.aux_gain_weight > 0, s.loss.aux_collision_weight > 0
    env = U.make_env(world, s.env.num_envs, s.env.observation, gain=aux, collision=aux_collision)
    net = _network(world, s).to(device)
    demos, demos_s = _demonstrations(config, device)
    if demos is not None and not resume:  # before the loss, whose target network starts as a copy of net
        demos_s += pretrain(net, demos, s.expert, s.optim.lr, stream_seed(config.seed, "pretraining"))
    actor = U.make_actor(net, env)
    egreedy = EGreedyModule(
        env.action_spec_unbatched, s.collector.eps_init, s.collector.eps_end, s.collector.eps_frames, device=device
    )
    policy = TensorDictSequential(actor, egreedy)

    # loss, target network, optimizer, buffer
    loss = U.make_loss(actor, env, s.loss.loss_function, s.loss.gamma, s.loss.double_dqn)
    if s.loss.target_update == "soft":
        target = SoftUpdate(loss, tau=s.loss.tau)
    else:
        target = HardUpdate(loss, value_network_update_interval=s.loss.hard_update_interval)
    optim = torch.optim.Adam(loss.parameters(), lr=s.optim.lr)
    buffer = U.make_buffer(world, env, s.buffer.buffer_size, s.buffer.batch_size, device)

    # validation cases, scored against the grid oracle (for continuous kinematics a reference only)
    val_world = World(config.world, device, seed=0)
    validation = Validation(
        val_world, validation_set(reference_world(val_world), s.logger.val_cases, s.logger.val_seed)
    )
    greedy = U.GreedyQPolicy(net, s.env.observation)
    # n-step returns: rewards summed over n steps, ("next", ...) n steps ahead, gamma ** n bootstrap
    multistep = MultiStepTransform(s.loss.n_steps, s.loss.gamma) if s.loss.n_steps > 1 else None

    frames, history, best, resumed = 0, [], None, None
    if resume:
        resumed = R.load_latest(run, config)
        frames, history, best = R.restore(resumed, net, loss, optim, egreedy, buffer)
    # a resumed run drops the events an interrupted one logged after its last checkpoint
    logger = MetricsLogger(run.root, purge_step=frames + 1 if resume else None)
    if not resume:
        logger.hyperparameters(config)
    end = min(s.collector.total_frames, budget.frames or s.collector.total_frames)  # environment steps of this run

    collector = Collector(
        env,
        policy,
        frames_per_batch=s.collector.frames_per_batch,
        total_frames=_round_up(max(end - frames, 1), s.collector.frames_per_batch),
        init_random_frames=_round_up(max(s.collector.init_random_frames - frames, 0), s.collector.frames_per_batch),
        device=device,
        storing_device=device,
        auto_register_policy_transforms=False,
    )
    if resumed is not None:
        R.continue_run(resumed, world, env, collector, multistep, target, val_world, demos)
    # without its replay buffer, a resumed run learns again once a batch has refilled it
    learn_after = s.collector.init_random_frames
    if resumed is not None and "buffer" not in resumed:
        learn_after = min(len(buffer) + s.collector.frames_per_batch, learn_after)
    next_log, next_val = _after(frames, s.logger.log_every_frames), _after(frames, s.logger.val_every_frames)
    next_fig, next_ckpt = _after(frames, s.logger.figure_every_frames), _after(frames, s.logger.checkpoint_every_frames)
    next_dagger = _after(frames, s.expert.dagger_every_frames or 1)
    bar = tqdm(total=end, initial=frames, unit="frame", dynamic_ncols=True, desc="dqn")
    cleanup.callback(bar.close)  # also when interrupted: the bar ends before the command's last line
    stats = TrainingStats()
    t_start = time.perf_counter() - demos_s  # the oracle's demonstrations count against the time limit

    def out_of_time() -> bool:
        return (
            budget.spent(frames)
            or s.collector.time_limit_s is not None
            and time.perf_counter() - t_start > s.collector.time_limit_s
        )

    def validate() -> None:
        nonlocal best
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            summary = validation(greedy)
        history.append(dict(frames=frames, wall_s=time.perf_counter() - t_start, **summary))
        if better(summary, best and best["summary"]):
            best = dict(summary=history[-1], model={k: v.clone() for k, v in net.state_dict().items()})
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
        done = batch["next", "done"].squeeze(-1)
        stats.episodes(batch["next", "episode_reward"].squeeze(-1)[done], batch["next", "steps"].squeeze(-1)[done])
        batch = batch.exclude("collector", "action_value")  # the acting policy's Q-values are not replayed
        batch["next", "reward"] = batch["next", "reward"] * s.loss.reward_scale
        if multistep is not None:
            batch = multistep.inv(batch)  # [N, T] -> the T transitions whose n-step window is complete
        if batch is not None:
            # the auxiliary targets of the state itself are enough
            buffer.extend(batch.exclude(("next", "gain"), ("next", "collision")).reshape(-1))
        if len(buffer) >= max(learn_after, s.buffer.batch_size):
            for _ in range(s.optim.updates_per_batch):
                interrupt.check()
                sample = buffer.sample()
                out = loss(sample)
                total = out["loss"]
                if aux:
                    aux_loss = (U.predict_gain(net, sample["observation"]) - sample["gain"]).pow(2).mean()
                    total = total + s.loss.aux_gain_weight * aux_loss
                    stats.loss("aux_gain_loss", aux_loss)
                if aux_collision:
                    logits = U.predict_collision(net, sample["observation"])
                    collision_loss = F.binary_cross_entropy_with_logits(logits, sample["collision"].to(logits.dtype))
                    total = total + s.loss.aux_collision_weight * collision_loss
                    stats.loss("aux_collision_loss", collision_loss)
                if demos is not None:
                    expert_loss = demos.loss(net, s.expert.batch_size, s.expert.margin)
                    total = total + s.expert.weight * expert_loss
                    stats.loss("expert_margin_loss", expert_loss)
                optim.zero_grad()
                total.backward()
                torch.nn.utils.clip_grad_norm_(loss.parameters(), s.optim.max_grad_norm)
                for group in optim.param_groups:
                    group["lr"] = s.optim.lr * (
                        1 - (1 - s.optim.lr_end_factor) * min(frames / s.collector.total_frames, 1.0)
                    )
                optim.step()
                target.step()
                stats.loss("td_loss", out["loss"])
                stats.loss("q_values", sample["chosen_action_value"].mean())
        if demos is not None and s.expert.dagger_every_frames and frames >= next_dagger:
            next_dagger = _after(frames, s.expert.dagger_every_frames)
            demos.play_learner(net, s.expert.episodes_per_object, s.expert.eps, s.expert.horizon)
        collector.update_policy_weights_()
        stats.timing(n, t_collected - stats.t_last, time.perf_counter() - t_collected)
        bar.update(min(n, bar.total - bar.n))  # the last batch may run past total_frames: the bar ends at it

        if frames >= next_log:
            next_log = _after(frames, s.logger.log_every_frames)
            stats.log(logger, frames, egreedy.eps.item())
        if frames >= next_val or frames >= end or out_of_time():
            next_val = _after(frames, s.logger.val_every_frames)
            validate()
        if frames >= next_fig:
            next_fig = _after(frames, s.logger.figure_every_frames)
            logger.figure("validation/greedy_episode", episode_figure(val_world, greedy, validation, frames), frames)
        if frames >= next_ckpt and frames < end:
            next_ckpt = _after(frames, s.logger.checkpoint_every_frames)
            data = R.checkpoint_data(config, net, loss, optim, egreedy, world, frames, history, best)
            data["wall_s"] = budget.elapsed()  # this session's time so far, set-up included (benchmarks/dqn_speed.py)
            data["run_state"] = R.run_state(
                env, collector, multistep, target, val_world, demos, s.buffer.checkpoint_buffer
            )
            if s.buffer.checkpoint_buffer:
                data["buffer"] = buffer.state_dict()
            save_checkpoint(data, run.periodic_checkpoint(frames), frames)
            logger.flush()  # what the checkpoint says was logged is on disk
            run.checkpointed(run.periodic_checkpoint(frames), frames)
        stats.t_last = time.perf_counter()
    if not history or history[-1]["frames"] != frames:
        validate()  # the budget ended between two validations
    bar.close()
    collector.shutdown()
    final = R.checkpoint_data(config, net, loss, optim, egreedy, world, frames, history, best)
    final["wall_s"] = budget.elapsed()
    kept = history[-1]
    if s.logger.keep_best and best is not None:
        final.update(model=best["model"], model_last=final["model"], selected=best["summary"])
        kept = best["summary"]
    final["validation"] = {k: kept[k] for k in VALIDATION_KEYS}
    save_checkpoint(final, run.final_checkpoint, frames)
    from deepcov.figures.training import plot_dqn_history, shapes_title

    plot_dqn_history(history, run.root, f"observation {s.env.observation}, {shapes_title(config.world)}")
    logger.close()
    return TrainResult(steps=frames, validation=final["validation"])


def policy_from_checkpoint(data: dict, config: RunConfig, world: World) -> U.GreedyQPolicy:
    """The greedy policy of a DQN checkpoint ``data`` (stored config ``config``): (world, state) -> actions [B].

    CheckpointError (one line) when its world is not ``world``'s (objects aside) or its weights do not fit."""
    expect_learner(data, "dqn")
    if config.world.model_copy(update={"shapes": None}) != world.config.model_copy(update={"shapes": None}):
        raise CheckpointError("it was trained on another world than the one it is asked to act in")
    s: DQNSettings = config.settings
    net = _network(world, s)
    load_state(net, data.get("model"), "model")
    net.to(world.device).eval()
    return U.GreedyQPolicy(net, s.env.observation)


# ----------------------------------------------------------------- helpers
def _network(world: World, s: DQNSettings):
    """The Q-network of the settings (with the auxiliary head where its loss is on)."""
    m = s.model
    gain_head, collision_head = s.loss.aux_gain_weight > 0, s.loss.aux_collision_weight > 0
    return U.make_network(
        world, s.env.observation, m.network, m.hidden, m.head, m.normalize, gain_head, collision_head, m.collision_gate
    )


def _demonstrations(config: RunConfig, device) -> tuple[Demonstrations | None, float]:
    """The oracle's demonstrations of the ``expert`` settings (or None) and the seconds they took. Their objects and
    starts come from a world of their own, seeded from the run's seed, so a resumed run rebuilds the same ones and
    the training world's random stream is untouched."""
    e: ExpertSettings = config.settings.expert
    if not e.objects:
        return None, 0.0
    t0 = time.perf_counter()
    world = World(config.world, device, seed=stream_seed(config.seed, "demonstrations"))
    gen = torch.Generator().manual_seed(stream_seed(config.seed, "pretraining"))
    with tqdm(total=e.objects, unit="object", dynamic_ncols=True, desc="oracle demonstrations") as bar:
        demos = Demonstrations(
            world,
            config.settings.env.observation,
            e.objects,
            gen,
            progress=bar.update,
            max_learner_states=e.max_learner_states,
        )
    demos.demonstrate(e.episodes_per_object, e.eps, e.horizon)
    return demos, time.perf_counter() - t0


def episode_figure(world: World, policy, validation: Validation, frames: int):
    """The greedy episode of the first validation case, drawn as in the paper's Fig. 6 (``deepcov.sim.draw``)."""
    from deepcov.sim import draw  # matplotlib: only when a figure is due

    shape, cell = validation.cases.objects[0].tolist(), int(validation.cases.start_cells[0])
    with torch.no_grad():
        episode = record_episode(world, shape, cell, policy=policy)
    validation.solve(torch.tensor([0]))
    title = f"frames {frames}: {len(episode.cameras)} steps (oracle {int(validation.optimum[0])})"
    return draw.episode_figure(world, episode, title=title)


def _anneal(egreedy: EGreedyModule, frames: int) -> None:
    """epsilon after ``frames`` steps, in closed form: the value ``EGreedyModule.step(frames)`` reaches
    through ``frames`` tensor updates (2-3 ms per 256-frame batch)."""
    done = min(frames / egreedy.annealing_num_steps, 1.0)
    egreedy.eps.fill_(
        max(egreedy.eps_end.item(), egreedy.eps_init.item() - (egreedy.eps_init - egreedy.eps_end).item() * done)
    )


def _round_up(n: int, k: int) -> int:
    return -(-n // k) * k


def _after(frames: int, every: int) -> int:
    return (frames // every + 1) * every
