"""PettingZoo adapter: one team episode (``deepcov.sim.team``) as a ``pettingzoo.ParallelEnv``.

``CoverageParallelEnv(n_agents=K, **world fields)`` wraps a ``TeamWorld`` with batch size 1 and only translates:
a dict of actions in (agent name -> action 0..44, move * n_cameras + camera), the team's reward to every agent
(cooperative: one shared reward), the flags and per-agent observations (``deepcov.sim.team.observe``) out.
Every agent's episode ends together. Passes ``pettingzoo.test.parallel_api_test`` (tests/envs/test_team_envs.py).
PettingZoo is imported only here.
"""

from __future__ import annotations

import functools

import numpy as np
import torch
from gymnasium import spaces
from pettingzoo import ParallelEnv

from deepcov.envs.gym_env import to_numpy, world_config
from deepcov.sim.team import TeamWorld, observation_bounds, observe
from deepcov.sim.world import World


class CoverageParallelEnv(ParallelEnv):
    """K cameras sharing one coverage episode (team.md).

    n_agents: K; config / world fields: as ``gym_env.world_config``. ``reset(options={"shape": (a, b, c),
    "start_cells": [k1, ..., kK]})`` fixes the object and the starts. Agents are ``"agent_0"`` .. ``"agent_{K-1}"``.
    """

    metadata = {"name": "deepcov_team_v0", "render_modes": []}

    def __init__(self, n_agents: int = 2, config=None, **overrides):
        self.world = World(world_config(config, caller="CoverageParallelEnv", **overrides))
        self.team = TeamWorld(self.world, n_agents)
        self.possible_agents = [f"agent_{i}" for i in range(n_agents)]
        self.agents: list[str] = []
        low, high = observation_bounds(self.world, n_agents)
        self._obs_space = spaces.Box(to_numpy(low, np.float32), to_numpy(high, np.float32), dtype=np.float32)
        self._act_space = spaces.Discrete(self.world.config.n_actions)
        self.state_ = None

    @functools.cache  # noqa: B019 (PettingZoo asks for the same space object every time)
    def observation_space(self, agent: str) -> spaces.Box:
        return self._obs_space

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> spaces.Discrete:
        return self._act_space

    def _observations(self) -> dict[str, np.ndarray]:
        obs = to_numpy(observe(self.world, self.state_)[0], np.float32)  # [K, D]
        return {a: obs[i] for i, a in enumerate(self.possible_agents)}

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self.world.seed(seed)
        options = options or {}
        shape = options.get("shape", options.get("points"))
        starts = options.get("start_cells")
        self.state_ = self.team.reset(
            batch_size=1,
            shapes=None if shape is None else torch.as_tensor(shape, dtype=torch.float64)[None],
            start_cells=None if starts is None else torch.as_tensor(starts)[None],
        )
        self.agents = list(self.possible_agents)
        info = {"cells": to_numpy(self.state_.cell[0], np.int64)}
        return self._observations(), {a: dict(info) for a in self.agents}

    def step(self, actions: dict[str, int]):
        action = torch.tensor([[int(actions[a]) for a in self.possible_agents]])
        out = self.team.step(self.state_, action)
        self.state_ = out.state
        reward = float(out.reward[0])
        term, trunc = bool(out.terminated[0]), bool(out.truncated[0])
        obs = self._observations()
        collided = out.collided[0].tolist()
        infos = {a: {"collided": collided[i], "n_new": int(out.state.n_new[0])} for i, a in enumerate(self.agents)}
        rewards = {a: reward for a in self.agents}
        terms = {a: term for a in self.agents}
        truncs = {a: trunc for a in self.agents}
        if term or trunc:
            self.agents = []
        return obs, rewards, terms, truncs, infos

    def state(self) -> np.ndarray:
        """The global state: every agent's observation, concatenated."""
        return to_numpy(observe(self.world, self.state_)[0].reshape(-1), np.float32)
