"""Double DQN on the batched TorchRL coverage env, read top to bottom.

make env -> make Q-network and ε-greedy policy -> Collector -> ReplayBuffer -> DQNLoss (double DQN, target
network); the loop itself (collect, extend, update, log, validate, checkpoint) is the off-policy learners' one,
``deepcov.learners.offpolicy.loop``, and ``DQNLearner`` its hooks. A new random object is drawn every episode
(``world.shapes: null``). Builders live in ``builders``; observation builders in ``deepcov.sim.observations``.
The settings are grouped as TorchRL's own configs are: ``env``, ``collector``, ``buffer``, ``optim``, ``loss``,
``model``, ``logger`` (``DQNSettings``).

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

import torch
import torch.nn.functional as F
from tensordict.nn import TensorDictSequential
from torchrl.envs import MultiStepTransform
from torchrl.modules import EGreedyModule
from torchrl.objectives import HardUpdate, SoftUpdate

from deepcov.eval.scoring import Validation, reference_world
from deepcov.learners.base import TrainResult
from deepcov.learners.dqn import builders as U
from deepcov.learners.dqn import resume as R
from deepcov.learners.dqn.egreedy import EGreedyCollectorLearner, anneal
from deepcov.learners.dqn.expert import oracle_demonstrations, pretrain
from deepcov.learners.dqn.settings import DQNSettings
from deepcov.learners.offpolicy import loop
from deepcov.learners.offpolicy.loop import Collected, Warmup
from deepcov.learners.offpolicy.steps import gradient_step
from deepcov.runs.checkpoints import CheckpointError, expect_learner, load_state
from deepcov.runs.config import RunConfig
from deepcov.runs.rundir import Budget, RunDir
from deepcov.sim.cases import validation_set
from deepcov.sim.episodes import record_episode
from deepcov.sim.world import World
from deepcov.util.seeding import stream_seed

_anneal = anneal  # its old name (tests/learners/test_dqn.py)


def train(
    config: RunConfig, run: RunDir, *, resume: bool = False, device: str | None = None, budget: Budget | None = None
) -> TrainResult:
    """Train the DQN into ``run`` until ``total_frames``, ``time_limit_s`` or the ``budget`` ends;
    ``resume`` continues its last periodic checkpoint. Ctrl-C stops between two steps
    (KeyboardInterrupt) with the last periodic checkpoint intact."""
    return loop.train(config, run, DQNLearner, resume=resume, device=device, budget=budget)


class DQNLearner(EGreedyCollectorLearner):
    """The DQN's hooks of the off-policy loop: a Collector on the batched env, n-step transitions, the TD loss
    with its auxiliary and demonstration losses, validation against the grid oracle."""

    name = "dqn"

    def __init__(self, config: RunConfig, device, resume: bool):
        self.config = config
        s: DQNSettings = config.settings
        self.s = s
        # env and model
        self.world = World(config.world, device, seed=stream_seed(config.seed, "world"))
        self.aux, self.aux_collision = s.loss.aux_gain_weight > 0, s.loss.aux_collision_weight > 0
        self.env = U.make_env(
            self.world, s.env.num_envs, s.env.observation, gain=self.aux, collision=self.aux_collision
        )
        self.net = net = _network(self.world, s).to(device)
        self.demos, demos_s = oracle_demonstrations(config, device, World)
        if self.demos is not None and not resume:  # before the loss, whose target network starts as a copy of net
            demos_s += pretrain(net, self.demos, s.expert, s.optim.lr, stream_seed(config.seed, "pretraining"))
        self.setup_s = demos_s  # the oracle's demonstrations count against the time limit
        actor = U.make_actor(net, self.env)
        c = s.collector
        self.egreedy = EGreedyModule(self.env.action_spec_unbatched, c.eps_init, c.eps_end, c.eps_frames, device=device)
        self.policy = TensorDictSequential(actor, self.egreedy)

        # loss, target network, optimizer, buffer
        self.loss = U.make_loss(actor, self.env, s.loss.loss_function, s.loss.gamma, s.loss.double_dqn)
        if s.loss.target_update == "soft":
            self.target = SoftUpdate(self.loss, tau=s.loss.tau)
        else:
            self.target = HardUpdate(self.loss, value_network_update_interval=s.loss.hard_update_interval)
        self.optim = torch.optim.Adam(self.loss.parameters(), lr=s.optim.lr)
        self.buffer = U.make_buffer(self.world, self.env, s.buffer.buffer_size, s.buffer.batch_size, device)

        # validation cases, scored against the grid oracle (for continuous kinematics a reference only)
        self.val_world = World(config.world, device, seed=0)
        cases = validation_set(reference_world(self.val_world), s.logger.val_cases, s.logger.val_seed)
        self.validation = Validation(self.val_world, cases)
        self.greedy = U.GreedyQPolicy(net, s.env.observation)
        # n-step returns: rewards summed over n steps, ("next", ...) n steps ahead, gamma ** n bootstrap
        self.multistep = MultiStepTransform(s.loss.n_steps, s.loss.gamma) if s.loss.n_steps > 1 else None
        self.resumed = None

    # ------------------------------------------------------------- checkpoints
    def load_state_dict(self, data: dict) -> None:
        R.restore(data, self.net, self.loss, self.optim, self.egreedy, self.buffer)
        self.resumed = data  # the RNG states and episodes in flight wait for the collector (start)

    def state_dict(self) -> dict:
        return R.learner_state(self.net, self.loss, self.optim, self.egreedy, self.world)

    def periodic_state(self) -> dict:
        keep = self.s.buffer.checkpoint_buffer
        state = R.run_state(self.env, self.collector, self.multistep, self.target, self.val_world, self.demos, keep)
        return dict(run_state=state, buffer=self.buffer.state_dict()) if keep else dict(run_state=state)

    def start(self, frames: int, end: int) -> None:
        super().start(frames, end)
        s = self.s
        if self.resumed is not None:  # after the collector, whose first reset draws from the generators
            R.continue_run(
                self.resumed,
                self.world,
                self.env,
                self.collector,
                self.multistep,
                self.target,
                self.val_world,
                self.demos,
            )
        self.warmup = Warmup.of(s, self.resumed, self.buffer)
        self.next_fig = loop.after(frames, s.logger.figure_every_frames)

    def collect(self, frames: int) -> Collected:
        batch = next(self.batches)
        got = Collected.of_batch(batch)
        batch = batch.exclude("collector", "action_value")  # the acting policy's Q-values are not replayed
        batch["next", "reward"] = batch["next", "reward"] * self.s.loss.reward_scale
        if self.multistep is not None:
            batch = self.multistep.inv(batch)  # [N, T] -> the T transitions whose n-step window is complete
        if batch is not None:
            # the auxiliary targets of the state itself are enough
            got.transitions.append(batch.exclude(("next", "gain"), ("next", "collision")).reshape(-1))
        return got

    def update(self, sample, frames: int) -> dict[str, torch.Tensor]:
        s, net = self.s, self.net
        out = self.loss(sample)
        total, logged = out["loss"], {}
        if self.aux:
            aux_loss = (U.predict_gain(net, sample["observation"]) - sample["gain"]).pow(2).mean()
            total = total + s.loss.aux_gain_weight * aux_loss
            logged["aux_gain_loss"] = aux_loss
        if self.aux_collision:
            logits = U.predict_collision(net, sample["observation"])
            collision_loss = F.binary_cross_entropy_with_logits(logits, sample["collision"].to(logits.dtype))
            total = total + s.loss.aux_collision_weight * collision_loss
            logged["aux_collision_loss"] = collision_loss
        if self.demos is not None:
            expert_loss = self.demos.loss(net, s.expert.batch_size, s.expert.margin)
            total = total + s.expert.weight * expert_loss
            logged["expert_margin_loss"] = expert_loss
        lr = s.optim.lr * (1 - (1 - s.optim.lr_end_factor) * min(frames / s.collector.total_frames, 1.0))
        gradient_step(total, self.optim, self.loss.parameters(), s.optim.max_grad_norm, self.target, lr)
        return dict(logged, td_loss=out["loss"], q_values=sample["chosen_action_value"].mean())

    def after_validation(self, frames: int, logger) -> None:
        if frames >= self.next_fig:
            self.next_fig = loop.after(frames, self.s.logger.figure_every_frames)
            figure = episode_figure(self.val_world, self.greedy, self.validation, frames)
            logger.figure("validation/greedy_episode", figure, frames)

    def finished(self, history: list[dict], run: RunDir) -> None:
        from deepcov.figures.training import plot_dqn_history, shapes_title

        plot_dqn_history(history, run.root, f"observation {self.s.env.observation}, {shapes_title(self.config.world)}")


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


def episode_figure(world: World, policy, validation: Validation, frames: int):
    """The greedy episode of the first validation case, drawn as in the paper's Fig. 6 (``deepcov.sim.draw``)."""
    from deepcov.sim import draw  # matplotlib: only when a figure is due

    shape, cell = validation.cases.objects[0].tolist(), int(validation.cases.start_cells[0])
    with torch.no_grad():
        episode = record_episode(world, shape, cell, policy=policy)
    validation.solve(torch.tensor([0]))
    title = f"frames {frames}: {len(episode.cameras)} steps (oracle {int(validation.optimum[0])})"
    return draw.episode_figure(world, episode, title=title)
