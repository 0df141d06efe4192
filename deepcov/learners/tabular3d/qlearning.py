"""Tabular Q-learning on one 3D case, the algorithm: a sparse table, the 2D learner's update rule, the loop.

The state is (pose, targets seen), keyed ``pose * 2^n + mask`` (``case``): with the 800 poses and 12 targets
of a small case that is 3.3 M states by 126 actions, a dense table of 1.6 GB. Most are never reached, so the
table holds a row only for a state the learner has acted from: a row map (int32 over every key, -1 where no
row; ``settings.MAX_KEYS`` bounds it) points into a float32 ``[rows, A]`` tensor that doubles when full. A
state without a row has Q = 0, the table's initial value, so bootstrapping from it reads 0.

Update rule and schedule: those of the 2D tabular learner in batched mode (``deepcov.learners.tabular``):
N environments step together, all on one ε, then ε <- ε d^N; ``Q[s, a] += α mean_i(y_i - Q[s, a])`` over
duplicate (s, a) in one step (``q_update``) with ``y = r + γ max_a' Q[s', a']``, a terminal transition (every
target seen) bootstrapping nothing and a truncated one (max_steps) bootstrapping from s'. The dynamics are
the ``CaseTables`` lookups (computed by ``World3D``); the greedy validation plays the real ``World3D``.
"""

from __future__ import annotations

import numpy as np
import torch

from deepcov.eval.scoring3d import run_episodes
from deepcov.learners.tabular.qlearning import EpisodeLog, q_update
from deepcov.learners.tabular3d.case import CaseTables, fingerprint, load_case, popcount, pose_of
from deepcov.learners.tabular3d.policy import Tabular3DPolicy, dense_values, table_from_rows
from deepcov.runs.checkpoints import checkpoint_header
from deepcov.runs.config import RunConfig
from deepcov.runs.rundir import Budget
from deepcov.sim3d.planners import GreedyNBV
from deepcov.util.seeding import stream_seed

TABULAR3D_FORMAT = 1


class TableFull(ValueError):
    """The table reached ``settings.max_rows``."""


class SparseQ:
    """The Q table: rows for the states acted from, found through a row map over every key."""

    def __init__(self, n_keys: int, n_actions: int, max_rows: int, device, capacity: int = 4096):
        self.row_of = torch.full((n_keys,), -1, dtype=torch.int32, device=device)
        capacity = min(capacity, max_rows)
        self.q = torch.zeros(capacity, n_actions, device=device)
        self.keys = torch.zeros(capacity, dtype=torch.long, device=device)
        self.visits = torch.zeros(capacity, dtype=torch.int32, device=device)
        self.rows, self.max_rows = 0, max_rows

    def peek(self, key: torch.Tensor) -> torch.Tensor:
        """Rows of ``key`` [B], -1 where none: long [B]."""
        return self.row_of[key].long()

    def rows_for(self, key: torch.Tensor) -> torch.Tensor:
        """Rows of ``key`` [B], made (zeros) where none: long [B]."""
        row = self.peek(key)
        missing = row < 0
        if bool(missing.any()):
            fresh = key[missing].unique()
            self._grow(self.rows + fresh.numel())
            ids = torch.arange(self.rows, self.rows + fresh.numel(), device=key.device)
            self.row_of[fresh] = ids.int()
            self.keys[ids] = fresh
            self.rows += fresh.numel()
            row = self.peek(key)
        return row

    def _grow(self, need: int) -> None:
        if need > self.max_rows:
            raise TableFull(
                f"the Q table reached settings.max_rows = {self.max_rows} rows (raise it, or fewer episodes)"
            )
        size = self.q.shape[0]
        if need <= size:
            return
        size = min(max(need, 2 * size), self.max_rows)
        grow = size - self.q.shape[0]
        self.q = torch.cat([self.q, self.q.new_zeros(grow, self.q.shape[1])])
        self.keys = torch.cat([self.keys, self.keys.new_zeros(grow)])
        self.visits = torch.cat([self.visits, self.visits.new_zeros(grow)])

    def table(self) -> dict:
        """The checkpoint form (``policy.table_from_rows``)."""
        r = self.rows
        return table_from_rows(self.keys[:r], self.q[:r], self.visits[:r])

    def load(self, table: dict) -> None:
        keys = table["keys"].to(self.keys.device)
        self.row_of.fill_(-1)
        self.rows = 0
        self._grow(keys.numel())
        r = keys.numel()
        self.keys[:r], self.q[:r] = keys, dense_values(table).to(self.q)
        self.visits[:r] = table["visits"].to(self.visits)
        self.row_of[keys] = torch.arange(r, dtype=torch.int32, device=keys.device)
        self.rows = r

    @property
    def nbytes(self) -> int:
        """Bytes of the table's rows (values, keys and visit counts), the row map aside."""
        return self.rows * (self.q.shape[1] * 4 + 8 + 4)


class Trainer:
    """One training run of the 3D tabular reference: the case, its table, schedule, generators, logs."""

    def __init__(self, config: RunConfig, device: str = "cpu"):
        self.config, self.s = config, config.settings
        self.built = load_case(config, device)
        self.world = self.built.world
        self.world.seed(stream_seed(config.seed, "world"))  # random starts (settings.start: random)
        self.device = self.world.device
        self.tables = CaseTables(self.world, 0)
        self.n = self.tables.n_targets
        self.fingerprint = fingerprint(self.world, 0)
        self.start_pose = int(pose_of(self.world, self.built.start))
        self.table = SparseQ(self.tables.n_keys, self.world.config.n_actions, self.s.max_rows, self.device)
        self.epsilon = self.s.epsilon0
        self.episode = 0
        self.env_steps = 0
        self.n_envs = self.s.n_envs
        self.torch_rng = torch.Generator(device=self.device)
        self.torch_rng.manual_seed(stream_seed(config.seed, "exploration"))
        self.batch: dict | None = None
        self.log = EpisodeLog(self.s.log_every)
        self.evals: list[dict] = []
        self.timing = dict(optimum_s=0.0, eval_s=0.0, log_s=0.0, checkpoint_s=0.0)
        self.budget = Budget()
        self.planners = {"greedy": run_episodes(self.built, GreedyNBV())[0]["steps"]}
        self.optimum: int | None = None
        if self.s.exact_optimum:
            self.optimum = self._optimum()

    def _optimum(self) -> int | None:
        import time

        from deepcov.sim3d.oracle import MAX_TARGETS, fewest_steps

        if self.n > MAX_TARGETS:
            return None
        clock = time.perf_counter()
        found = fewest_steps(self.world, self.built.start, self.planners["greedy"])
        self.timing["optimum_s"] += time.perf_counter() - clock
        return found

    # --------------------------------------------------------------- checkpoints
    def case_info(self) -> dict:
        return dict(
            name=self.built.names[0],
            fingerprint=self.fingerprint,
            n_targets=self.n,
            start_pose=self.start_pose,
            optimum=self.optimum,
            greedy_steps=self.planners["greedy"],
        )

    def training_state(self) -> dict:
        return dict(
            epsilon=self.epsilon,
            episode=self.episode,
            env_steps=self.env_steps,
            torch_rng=self.torch_rng.get_state(),
            world_rng=self.world.generator.get_state(),
            batch=None if self.batch is None else {k: v.cpu() for k, v in self.batch.items()},
            episodes={k: torch.from_numpy(v) for k, v in self.log.arrays(self.episode).items()},
            evals=self.evals,
        )

    def load_training_state(self, table: dict, data: dict) -> None:
        self.table.load(table)
        self.epsilon, self.episode, self.env_steps = data["epsilon"], data["episode"], data["env_steps"]
        self.torch_rng.set_state(data["torch_rng"])
        self.world.generator.set_state(data["world_rng"])
        batch = data["batch"]
        self.batch = None if batch is None else {k: v.to(self.device) for k, v in batch.items()}
        self.log = EpisodeLog(self.s.log_every, data["episodes"])
        self.evals = list(data["evals"])

    def checkpoint(self, final: bool = False, **extra) -> dict:
        out = dict(
            **checkpoint_header(self.config),
            tabular3d_format=TABULAR3D_FORMAT,
            case=self.case_info(),
            table=self.table.table(),
            epsilon=self.epsilon,
            episode=self.episode,
            env_steps=self.env_steps,
            **extra,
        )
        if not final:
            out["training"] = self.training_state()
        return out

    # --------------------------------------------------------------- evaluation
    def policy(self) -> Tabular3DPolicy:
        return Tabular3DPolicy(self.table.table(), self.fingerprint, self.n)

    def evaluate(self) -> dict:
        """One greedy episode from the case's start on the World3D: the validation summary."""
        policy = self.policy()
        r = run_episodes(self.built, policy)[0]
        steps = r["steps"] if r["success"] else None
        ratio = steps / self.optimum if steps is not None and self.optimum else None
        return dict(
            success_rate=float(r["success"]),
            mean_steps=steps,
            ratio_to_optimal=ratio,
            collisions=float(r["collisions"]),
            fallbacks=policy.fallbacks,
            table_rows=self.table.rows,
        )

    def running(self) -> bool:
        return self.episode < self.s.episodes and not self.budget.spent(self.env_steps)

    # --------------------------------------------------------------- the loop
    def _starts(self, k: int) -> torch.Tensor:
        """Start poses of k fresh episodes: long [k]."""
        if self.s.start == "case":
            return torch.full((k,), self.start_pose, dtype=torch.long, device=self.device)
        scene = torch.zeros(k, dtype=torch.long, device=self.device)
        return pose_of(self.world, self.world.reset(scene))

    def run(self, hooks) -> None:
        s, n, tables, table = self.s, self.n_envs, self.tables, self.table
        gamma, alpha, decay_n = s.gamma, s.alpha, s.epsilon_decay**n
        max_steps = self.world.config.max_steps
        a_count = self.world.config.n_actions
        if self.batch is None:
            zeros = torch.zeros(n, device=self.device)
            self.batch = dict(
                pose=self._starts(n),
                mask=torch.zeros(n, dtype=torch.long, device=self.device),
                t=torch.zeros(n, dtype=torch.long, device=self.device),
                reward=zeros,
                discounted=zeros.clone(),
                collisions=torch.zeros(n, dtype=torch.long, device=self.device),
            )
        b = self.batch
        pose, mask, t = b["pose"], b["mask"], b["t"]
        acc_r, acc_d, acc_c = b["reward"], b["discounted"], b["collisions"]
        ones = torch.ones(n, dtype=torch.int32, device=self.device)
        while self.running():
            row = table.rows_for((pose << self.n) | mask)
            greedy = table.q[row].argmax(-1)
            explore = torch.rand(n, generator=self.torch_rng, device=self.device) < self.epsilon
            random_a = torch.randint(a_count, (n,), generator=self.torch_rng, device=self.device)
            action = torch.where(explore, random_a, greedy)
            nxt, after, reward, terminated, collided = tables.step(pose, mask, action)
            t1 = t + 1
            nxt_row = table.peek((nxt << self.n) | after)
            best = torch.where(nxt_row >= 0, table.q[nxt_row.clamp(min=0)].max(-1).values, 0.0)
            bootstrap = best * (~terminated)  # truncation bootstraps
            q_update(table.q, row, action, reward + gamma * bootstrap, alpha)
            table.visits.index_add_(0, row, ones)
            self.epsilon *= decay_n
            self.env_steps += n
            acc_r = acc_r + reward
            acc_d = acc_d + gamma ** t.to(reward.dtype) * reward
            acc_c = acc_c + collided.long()
            done = terminated | (t1 >= max_steps)
            pose, mask, t = nxt, after, t1
            idx = done.nonzero().squeeze(1)
            finished = idx.numel()
            if finished:
                take = min(finished, s.episodes - self.episode)
                self.log.add(
                    reward=acc_r[idx],
                    discounted=acc_d[idx],
                    steps=t[idx],
                    success=terminated[idx],
                    collisions=acc_c[idx],
                    covered=popcount(mask[idx], self.n),
                    epsilon=np.full(finished, self.epsilon),
                    env_step=np.full(finished, self.env_steps),
                )
                keep = ~done
                acc_r, acc_d, acc_c = acc_r * keep, acc_d * keep, acc_c * keep
                pose = pose.clone()
                pose[idx] = self._starts(finished)
                mask, t = mask * keep, t * keep
                self.episode += take
            self.batch = dict(pose=pose, mask=mask, t=t, reward=acc_r, discounted=acc_d, collisions=acc_c)
            if finished:
                hooks.after(self, take)
