"""The paper's tabular Q-learning (world.md §8), the algorithm: state indices, the update rule, the loop.

The Q table is a torch tensor ``[n_states, A]`` (A = 45 actions). Two state spaces:

- ``paper``: the paper's state (cell, n_new, d̂), index ``observations.paper_index``
  (world.md §8: 100 * 12 * 59 = 70 800 states). It is not Markov: what a move covers depends on
  the coverage mask, which the state does not hold.
- ``exact``: the exact MDP of a fixed object on the grid, state (object, cell, coverage
  mask), index ``(object * C + cell) * 2**P + mask`` with bit k of ``mask`` set when point
  k is covered (``observations.exact_index``). Q-learning on it converges to the discounted optimum.

Update rule (both modes), with α, γ from the settings:
``Q[s, a] += α (r + γ max_a' Q[s', a'] - Q[s, a])``, where a terminal transition (every
target covered) bootstraps nothing and a truncated one (the 100-step limit, world.md §7)
*does* bootstrap from s', since truncation is not termination.

Modes:

- ``sequential``: one environment, the paper's semantics exactly: ε-greedy with ε ← d ε
  after every environment step, one update per step. For fixed objects on the grid the
  dynamics are first tabulated by ``World.step`` over every (object, cell, mask, action)
  (``TransitionTable``) and the loop runs on those lookups, free of per-step torch
  overhead; otherwise the loop below runs with N = 1, stepping the World itself.
- ``batched``: N environments step together on the batched World and share one table.
  All N actions of a batched step use the same ε, then ε ← ε d**N, so ε after k env steps
  is ε0 d**k in both modes. The N targets are computed from the table *before* the step's
  update; entries hit by several environments in one step move by α times the *mean* TD
  error of their duplicates: ``Q[s, a] += α mean_i(y_i - Q[s, a])`` (``q_update``), which
  equals one update towards the mean target and can never overshoot as a sum would.
"""

from __future__ import annotations

import time

import numpy as np
import torch
from tqdm import tqdm

from deepcov.eval.scoring import Validation
from deepcov.learners.tabular.policy import TabularPolicy, sparse_table
from deepcov.runs.checkpoints import (
    checkpoint_header,
    save_checkpoint,
)
from deepcov.runs.config import RunConfig
from deepcov.runs.metrics import MetricsLogger
from deepcov.runs.rundir import Budget, RunDir
from deepcov.sim.cases import validation_set
from deepcov.sim.observations import exact_index, n_exact_states, n_paper_states, paper_index
from deepcov.sim.transitions import TransitionTable
from deepcov.sim.world import State, World
from deepcov.util.seeding import stream_seed

TABULAR_FORMAT = 1


# ----------------------------------------------------------------------------- state indices
def n_rows(world: World, kind: str) -> int:
    """Rows of the Q table for state space ``kind`` on ``world``."""
    return n_exact_states(world.config) if kind == "exact" else n_paper_states(world.config)


def observe(world: World, state: State, kind: str) -> torch.Tensor:
    """The learner's state index [B] for state space ``kind`` (paper | exact)."""
    return exact_index(world, state) if kind == "exact" else paper_index(world, state)


# ----------------------------------------------------------------------------- update rule
def q_update(q: torch.Tensor, s: torch.Tensor, a: torch.Tensor, target: torch.Tensor, alpha: float) -> None:
    """In place ``Q[s, a] += α mean_i(target_i - Q[s, a])`` over duplicate (s, a) pairs.

    q: [S, A] float; s, a: [N] long; target: [N] (computed before this update).
    """
    flat = s * q.shape[1] + a
    view = q.view(-1)
    delta = target.to(q.dtype) - view[flat]
    _, inverse, counts = torch.unique(flat, return_inverse=True, return_counts=True)
    view.index_put_((flat,), alpha * delta / counts[inverse].to(q.dtype), accumulate=True)


# ----------------------------------------------------------------------------- episode log
EPISODE_FIELDS = ("reward", "discounted", "steps", "success", "collisions", "covered", "epsilon", "env_step")


class EpisodeLog:
    """Per-episode training data: lists of arrays, saved as ``episodes.npz``.

    Fields: reward (undiscounted return), discounted (Σ γ^t r_t), steps (coverage time),
    success (every target covered), collisions, covered (points covered), epsilon (ε at the
    episode's end), env_step (environment steps of the run when it ended). TensorBoard gets
    the return, length and ε averaged over ``every`` episodes, at the last one's env_step
    (groups that end on the same step are merged into one point).
    """

    def __init__(self, every: int = 1, data: dict | None = None):
        self.every = every
        self.parts = {k: [np.asarray(data[k])] if data else [] for k in EPISODE_FIELDS}
        self.count = len(data["steps"]) if data else 0
        self.written = self.count - self.count % every  # episodes already sent to TensorBoard

    def add(self, **fields) -> None:
        """Append episodes: each field an array (or tensor) of the same length."""
        n = None
        for k in EPISODE_FIELDS:
            v = fields[k]
            v = v.detach().cpu().numpy() if isinstance(v, torch.Tensor) else np.asarray(v)
            self.parts[k].append(np.atleast_1d(v))
            n = len(self.parts[k][-1])
        self.count += n

    def arrays(self, limit: int | None = None) -> dict[str, np.ndarray]:
        out = {}
        for k in EPISODE_FIELDS:
            a = np.concatenate(self.parts[k]) if self.parts[k] else np.zeros(0)
            self.parts[k] = [a]
            out[k] = a[:limit]
        return out

    def write(self, logger: MetricsLogger, limit: int) -> None:
        """Send the complete groups of ``every`` episodes up to episode ``limit`` to TensorBoard."""
        end = min(limit, self.count) // self.every * self.every
        if end <= self.written:
            return
        data = self.arrays()

        def groups(k):
            return data[k][self.written : end].astype(np.float64).reshape(-1, self.every).mean(1)

        last = data["env_step"][self.written : end][self.every - 1 :: self.every]  # env step ending each group
        steps, index = np.unique(last, return_inverse=True)
        counts = np.bincount(index)
        reward, length, eps = (np.bincount(index, groups(k)) / counts for k in ("reward", "steps", "epsilon"))
        for i, step in enumerate(steps.tolist()):
            logger.episodes(int(step), reward[i], length[i])
            logger.epsilon(int(step), eps[i])
        self.written = end


# ----------------------------------------------------------------------------- the learner
class Trainer:
    """One training run of the tabular learner: table, schedule, generators, logs."""

    def __init__(self, config: RunConfig, device: str):
        self.config, self.s = config, config.settings
        self.world = World(config.world, device=device, seed=stream_seed(config.seed, "world"))
        self.device = self.world.device
        self.kind = self.s.state
        self.q = torch.zeros(n_rows(self.world, self.kind), config.world.n_actions, device=self.device)
        self.epsilon = self.s.epsilon0
        self.episode = 0  # finished episodes
        self.env_steps = 0
        self.sequential_table = self.s.mode == "sequential" and TransitionTable.fits(config.world)
        self.n_envs = 1 if self.s.mode == "sequential" else self.s.n_envs
        explore = stream_seed(config.seed, "exploration")
        self.np_rng = np.random.Generator(np.random.PCG64(explore))  # sequential table loop
        self.torch_rng = torch.Generator(device=self.device)  # batched loop
        self.torch_rng.manual_seed(explore)
        self.batch: dict | None = None  # in-flight batched state between checkpoints
        self.log = EpisodeLog(self.s.log_every)
        self.evals: list[dict] = []
        self.timing = dict(table_s=0.0, eval_s=0.0, log_s=0.0, checkpoint_s=0.0)  # this session's seconds
        self.fixed_points = self.world.fixed_objects["points"] if self.world.fixed else None
        self.validation = Validation(self.world, validation_set(self.world, self.s.val_cases, self.s.val_seed))
        self.budget = Budget()

    # --------------------------------------------------------------- checkpoints
    def training_state(self) -> dict:
        """Everything a resumed run needs to continue exactly."""
        return dict(
            q=self.q.cpu(),
            epsilon=self.epsilon,
            episode=self.episode,
            env_steps=self.env_steps,
            np_rng=self.np_rng.bit_generator.state,
            torch_rng=self.torch_rng.get_state(),
            world_rng=self.world.generator.get_state(),
            batch=_to_cpu(self.batch),
            episodes={k: torch.from_numpy(v) for k, v in self.log.arrays(self.episode).items()},  # tensors load safely
            evals=self.evals,
        )

    def load_training_state(self, data: dict) -> None:
        if data["q"].shape != self.q.shape:
            raise ValueError(f"a {tuple(data['q'].shape)} table where this run has {tuple(self.q.shape)}")
        self.q = data["q"].to(self.device)
        self.epsilon, self.episode, self.env_steps = data["epsilon"], data["episode"], data["env_steps"]
        self.np_rng.bit_generator.state = data["np_rng"]
        self.torch_rng.set_state(data["torch_rng"])
        self.world.generator.set_state(data["world_rng"])
        self.batch = _to_device(data["batch"], self.device)
        self.log = EpisodeLog(self.s.log_every, data["episodes"])
        self.evals = list(data["evals"])

    def checkpoint(self, final: bool = False, **extra) -> dict:
        out = dict(
            **checkpoint_header(self.config),
            tabular_format=TABULAR_FORMAT,
            state=self.kind,
            table=sparse_table(self.q),
            epsilon=self.epsilon,
            episode=self.episode,
            env_steps=self.env_steps,
            **extra,
        )
        if not final:
            out["training"] = {k: v for k, v in self.training_state().items() if k != "q"}
        return out

    # --------------------------------------------------------------- evaluation
    def policy(self) -> TabularPolicy:
        return TabularPolicy(self.q, self.kind, self.fixed_points)

    def evaluate(self) -> dict:
        """``summarize`` of the greedy policy on the validation cases."""
        return self.validation(self.policy())

    def running(self) -> bool:
        return self.episode < self.s.episodes and not self.budget.spent(self.env_steps)

    # --------------------------------------------------------------- training loops
    def run(self, hooks: Hooks) -> None:
        if self.sequential_table:
            self._run_table(hooks)
        else:
            self._run_batched(hooks)

    def _run_table(self, hooks: Hooks) -> None:
        """Sequential Q-learning on the tabulated dynamics (one Python step per env step)."""
        clock = time.perf_counter()
        table = TransitionTable(self.world)
        self.timing["table_s"] += time.perf_counter() - clock
        s, w = self.s, self.config.world
        a_count, max_steps = w.n_actions, w.max_steps
        next_x = memoryview(table.next_x.numpy())
        obs = next_x if self.kind == "exact" else memoryview(table.paper.numpy())
        reward, term = memoryview(table.reward.numpy()), memoryview(table.terminated.numpy())
        collided = memoryview(table.collided.numpy())
        q = self.q.numpy()  # shares memory with the torch table (CPU)
        rng, alpha, gamma, decay = self.np_rng, s.alpha, s.gamma, s.epsilon_decay
        eps = self.epsilon
        while self.running():
            start = self.world.reset(batch_size=1)
            x = int(exact_index(self.world, start))
            row = int(observe(self.world, start, self.kind))
            ret = disc = 0.0
            g, t, hits, done = 1.0, 0, 0, False
            while not done:
                a = int(rng.integers(a_count)) if rng.random() < eps else int(q[row].argmax())
                k = x * a_count + a
                r, nxt, x = reward[k], obs[k], next_x[k]
                t += 1
                done = term[k] or t >= max_steps
                target = r if term[k] else r + gamma * float(q[nxt].max())  # truncation bootstraps
                q[row, a] += alpha * (target - q[row, a])
                eps *= decay
                ret += r
                disc += g * r
                g *= gamma
                hits += collided[k]
                row = nxt
            self.env_steps += t
            self.epsilon = eps
            covered = (x % 2**w.n_points).bit_count()
            self.log.add(
                reward=ret,
                discounted=disc,
                steps=t,
                success=bool(term[k]),
                collisions=hits,
                covered=covered,
                epsilon=eps,
                env_step=self.env_steps,
            )
            self.episode += 1
            hooks.after(self, 1)

    def _run_batched(self, hooks: Hooks) -> None:
        """N environments on the batched World sharing one table (N = 1 in sequential mode)."""
        s, world, n = self.s, self.world, self.n_envs
        gamma, decay_n = s.gamma, s.epsilon_decay**n
        if self.batch is None:
            state = world.reset(batch_size=n)
            zeros = torch.zeros(n, device=self.device)
            self.batch = dict(state=state, reward=zeros, discounted=zeros.clone(), collisions=zeros.long())
        b = self.batch
        state, acc_r, acc_d, acc_c = b["state"], b["reward"], b["discounted"], b["collisions"]
        row = observe(world, state, self.kind)
        a_count = self.q.shape[1]
        while self.running():
            greedy = self.q[row].argmax(-1)
            explore = torch.rand(n, generator=self.torch_rng, device=self.device) < self.epsilon
            random_a = torch.randint(a_count, (n,), generator=self.torch_rng, device=self.device)
            action = torch.where(explore, random_a, greedy)
            out = world.step(state, action)
            nxt = observe(world, out.state, self.kind)
            bootstrap = self.q[nxt].max(-1).values * (~out.terminated)  # truncation bootstraps
            q_update(self.q, row, action, out.reward + gamma * bootstrap, s.alpha)
            self.epsilon *= decay_n
            self.env_steps += n
            acc_r = acc_r + out.reward
            acc_d = acc_d + gamma ** state.t.to(out.reward.dtype) * out.reward
            acc_c = acc_c + out.collided.long()
            done = out.done
            idx = done.nonzero().squeeze(1)
            finished = idx.numel()
            state = out.state
            if finished:
                take = min(finished, s.episodes - self.episode)
                self.log.add(
                    reward=acc_r[idx],
                    discounted=acc_d[idx],
                    steps=state.t[idx],
                    success=out.terminated[idx],
                    collisions=acc_c[idx],
                    covered=state.covered[idx].sum(-1),
                    epsilon=np.full(finished, self.epsilon),
                    env_step=np.full(finished, self.env_steps),
                )
                keep = ~done
                acc_r, acc_d, acc_c = acc_r * keep, acc_d * keep, acc_c * keep
                state = world.reset(state, done)
                nxt = observe(world, state, self.kind)
                self.episode += take
            row = nxt
            self.batch = dict(state=state, reward=acc_r, discounted=acc_d, collisions=acc_c)
            if finished:
                hooks.after(self, take)


class Hooks:
    """Per-episode bookkeeping of a run: progress bar, metrics, validations, checkpoints."""

    def __init__(self, trainer: Trainer, run: RunDir, logger: MetricsLogger, interrupt=None):
        self.run, self.logger, self.s = run, logger, trainer.s
        self.interrupt = interrupt  # deepcov.util.interrupt.DeferredInterrupt, checked between episodes
        self.bar = tqdm(total=self.s.episodes, initial=trainer.episode, unit="ep", dynamic_ncols=True)
        self.clock = time.perf_counter()
        self.clock_steps = trainer.env_steps
        self.validated_at = None  # episode of the last validation

    def after(self, t: Trainer, n: int) -> None:
        """Called after ``n`` more episodes finished (t.episode already counts them)."""
        if self.interrupt is not None:  # where Ctrl-C stops a run: between episodes
            self.interrupt.check()
        self.bar.update(min(n, self.bar.total - self.bar.n))  # never past its total
        prev, now = t.episode - n, t.episode
        if _crossed(prev, now, self.s.val_every):
            self.interval(t)
        if _crossed(prev, now, self.s.checkpoint_every) and now < self.s.episodes:
            clock = time.perf_counter()
            t.log.write(self.logger, now)
            self.logger.flush()  # what the checkpoint says was logged is on disk
            path = self.run.periodic_checkpoint(now)
            save_checkpoint(t.checkpoint(), path, t.env_steps)
            t.timing["checkpoint_s"] += time.perf_counter() - clock
            self.run.checkpointed(path, now)

    def interval(self, t: Trainer) -> dict:
        """The rate since the last interval and a greedy validation; returns its summary."""
        now = time.perf_counter()
        self.logger.sps(t.env_steps, (t.env_steps - self.clock_steps) / max(now - self.clock, 1e-9))
        clock = time.perf_counter()
        summary = t.evaluate()
        t.timing["eval_s"] += time.perf_counter() - clock
        t.evals.append(dict(episode=t.episode, env_steps=t.env_steps, **summary))
        self.logger.validation(t.env_steps, summary)
        steps = summary["mean_steps"]
        self.bar.set_postfix(
            eps=f"{t.epsilon:.3f}",
            val_success=f"{summary['success_rate']:.2f}",
            val_steps="-" if steps is None else f"{steps:.1f}",
        )
        clock = time.perf_counter()
        t.log.write(self.logger, t.episode)
        t.timing["log_s"] += time.perf_counter() - clock
        self.clock, self.clock_steps, self.validated_at = time.perf_counter(), t.env_steps, t.episode
        return summary

    def finish(self, t: Trainer) -> dict:
        """The final validation (the last one when it was at this episode) and the rest of the log."""
        if self.validated_at == t.episode:
            return t.evals[-1]
        return self.interval(t)

    def close(self) -> None:
        self.bar.close()


def _crossed(prev: int, now: int, every: int) -> bool:
    return every > 0 and now // every > prev // every


def _to_cpu(batch):
    if batch is None:
        return None
    out = dict(batch)
    out["state"] = {k: v.cpu() for k, v in vars(batch["state"]).items()}
    return {k: (v.cpu() if isinstance(v, torch.Tensor) else v) for k, v in out.items()}


def _to_device(batch, device):
    if batch is None:
        return None
    out = {k: (v.to(device) if isinstance(v, torch.Tensor) else v) for k, v in batch.items()}
    out["state"] = State(**{k: v.to(device) for k, v in batch["state"].items()})
    return out
