"""TorchRL multi-agent adapter: a batched team of any team world with grouped specs as VMAS presents them.

``TeamTorchRLEnv(world, num_envs=N)`` wraps a team world's adapter (``deepcov.envs.team_worlds``: ``PlaneTeam``
in 2D, ``SpaceTeam`` in 3D) and has ``batch_size=[N]`` and one group, ``"agents"``, of shape [N, K]:
``("agents", "observation")`` [N, K, D] float (the adapter's ``observe``), ``("agents", "action")`` [N, K] long
(categorical, as ``VmasEnv(categorical_actions=True)``), ``("agents", "reward")`` [N, K, 1] (the team's reward,
the same for every agent: the task is cooperative). ``done``/``terminated``/``truncated`` [N, 1] are the team's,
at the root, and so are ``state`` [N, K * D] (every observation, for a mixer such as QMIX), ``steps`` [N, 1] and
the adapter's ``compact`` entries (3D: ``scene`` [N], ``pose`` [N, K, 4], ``covered`` [N, W] uint8). A partial
reset (``"_reset"`` [N, 1]) re-draws only the masked entries; a reset's TensorDict may give the adapter's reset
entries. ``group_map`` is ``{"agents": ["agent_0", ...]}``, the keys TorchRL's multi-agent losses
(``QMixerLoss``, ``ClipPPOLoss`` with ``MultiAgentMLP``) read. No geometry or reward lives here.

``CoverageTeamTorchRLEnv(world, n_agents, num_envs, observation)``: the 2D team (reset entries ``shape`` [N, 3]
or ``points``, ``start_cells`` [N, K]); ``Coverage3DTeamTorchRLEnv(world3d, n_agents, num_envs)``: the 3D team
(reset entries ``scene`` [N], ``start`` [N, K, 4]).
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from deepcov.envs.team_worlds import PlaneTeam, SpaceTeam
from deepcov.sim.world import World
from deepcov.sim3d.world import World3D


class TeamTorchRLEnv(EnvBase):
    """N team episodes of K agents stepped together (module docstring). ``reset_names``: the reset TensorDict's
    key of each of the adapter's reset entries (each a tuple of accepted keys, the first found used)."""

    batch_locked = True
    reset_names: dict[str, tuple[str, ...]] = {}

    def __init__(self, world, num_envs: int = 1):
        team = world.team
        super().__init__(device=team.device, batch_size=torch.Size([num_envs]))
        self.adapter, self.team, self.n_agents = world, team, world.n_agents
        self.state = None
        self.group_map = {"agents": [f"agent_{i}" for i in range(self.n_agents)]}
        n, k, d, dt, dev = num_envs, self.n_agents, world.observation_size, world.dtype, self.device
        self.observation_spec = Composite(
            agents=Composite(observation=Unbounded(shape=(n, k, d), dtype=dt, device=dev), shape=(n, k), device=dev),
            state=Unbounded(shape=(n, k * d), dtype=dt, device=dev),
            steps=Bounded(0, team.max_steps, shape=(n, 1), dtype=torch.long, device=dev),
            **self.compact_specs(n),
            shape=(n,),
            device=dev,
        )
        self.action_spec = Composite(
            agents=Composite(action=Categorical(team.n_actions, shape=(n, k), device=dev), shape=(n, k), device=dev),
            shape=(n,),
            device=dev,
        )
        self.reward_spec = Composite(
            agents=Composite(reward=Unbounded(shape=(n, k, 1), dtype=dt, device=dev), shape=(n, k), device=dev),
            shape=(n,),
            device=dev,
        )
        flag = Categorical(2, shape=(n, 1), dtype=torch.bool, device=dev)
        self.done_spec = Composite(done=flag, terminated=flag.clone(), truncated=flag.clone(), shape=(n,), device=dev)

    def compact_specs(self, n: int) -> dict:
        """The specs of the adapter's ``compact`` entries (none by default)."""
        return {}

    def _observation(self) -> TensorDict:
        obs = self.adapter.observe(self.state)
        return TensorDict(
            agents=TensorDict(observation=obs, batch_size=(*self.batch_size, self.n_agents), device=self.device),
            state=obs.flatten(1),
            steps=self.adapter.steps(self.state)[:, None],
            **self.adapter.compact(self.state),
            batch_size=self.batch_size,
            device=self.device,
        )

    def _given(self, tensordict: TensorDictBase | None) -> dict:
        given = {}
        for entry, keys in self.reset_names.items():
            found = [tensordict.get(key) for key in keys if tensordict is not None and key in tensordict.keys()]
            given[entry] = found[0] if found else None
        return given

    def _reset(self, tensordict: TensorDictBase | None) -> TensorDictBase:
        mask = None if tensordict is None else tensordict.get("_reset", None)
        given = self._given(tensordict)
        if self.state is None or mask is None:
            self.state = self.adapter.reset(self.batch_size[0], given)
        else:
            mask = mask.reshape(-1)
            given = {key: None if v is None else v[mask] for key, v in given.items()}
            self.state = self.adapter.reset_where(self.state, mask, given)
        out = self._observation()
        no = torch.zeros(*self.batch_size, 1, dtype=torch.bool, device=self.device)
        out.update(done=no, terminated=no.clone(), truncated=no.clone())
        return out

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        step = self.team.step(self.state, tensordict.get(("agents", "action")))
        self.state = step.state
        out = self._observation()
        reward = step.reward[:, None, None].expand(-1, self.n_agents, 1)
        out.set(("agents", "reward"), reward.to(self.adapter.dtype).clone())
        out.update(done=step.done[:, None], terminated=step.terminated[:, None], truncated=step.truncated[:, None])
        return out

    def _set_seed(self, seed: int | None) -> None:
        self.adapter.world.seed(seed)
        self.state = None


class CoverageTeamTorchRLEnv(TeamTorchRLEnv):
    """N 2D team episodes of K agents (team.md).

    ``reset(TensorDict(shape=[N, 3], start_cells=[N, K]))`` fixes the objects and starts. ``observation``: the
    single-agent observation builder each agent's vector starts with (``deepcov.sim.observations``; ``plain`` by
    default, the team learner's ``after``); ``teammates``: how the teammates follow it (``deepcov.sim.team.observe``).
    """

    reset_names = {"shapes": ("shape", "points"), "start_cells": ("start_cells",)}

    def __init__(
        self, world: World, n_agents: int = 2, num_envs: int = 1, observation: str = "plain", teammates: str = "ordered"
    ):
        self.world, self.observation_kind = world, observation
        super().__init__(PlaneTeam(world, n_agents, observation, teammates), num_envs)
        self.build = self.adapter.build


class Coverage3DTeamTorchRLEnv(TeamTorchRLEnv):
    """N 3D team episodes of K cameras on ``world``'s scenes (world3d.md §13, team.md §8).

    ``reset(TensorDict(scene=[N], start=[N, K, 4]))`` fixes the scenes and the start poses (cell, pan, tilt,
    zoom); otherwise each scene is drawn uniformly and the starts by ``TeamWorld3D.reset``.
    """

    reset_names = {"scene": ("scene",), "start": ("start",)}

    def __init__(self, world: World3D, n_agents: int = 2, num_envs: int = 1):
        self.world = world
        super().__init__(SpaceTeam(world, n_agents), num_envs)

    def compact_specs(self, n: int) -> dict:
        c, k, dev = self.world.config, self.n_agents, self.device
        top = torch.tensor([c.n_cells - 1, c.pan_steps - 1, len(c.tilts_deg) - 1, c.n_zooms - 1], device=dev)
        w = self.world.visible.shape[-1]
        return dict(
            scene=Bounded(0, self.world.n_scenes - 1, shape=(n,), dtype=torch.long, device=dev),
            pose=Bounded(
                torch.zeros_like(top).expand(n, k, 4),
                top.expand(n, k, 4),
                shape=(n, k, 4),
                dtype=torch.long,
                device=dev,
            ),
            covered=Bounded(0, 255, shape=(n, w), dtype=torch.uint8, device=dev),
        )
