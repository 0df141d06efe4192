"""TorchRL multi-agent adapter: a batched team (``deepcov.sim.team``) with grouped specs as VMAS presents them.

``CoverageTeamTorchRLEnv(world, n_agents=K, num_envs=N)`` has ``batch_size=[N]`` and one group, ``"agents"``,
of shape [N, K]: ``("agents", "observation")`` [N, K, D] float (``deepcov.sim.team.observe``),
``("agents", "action")`` [N, K] long in 0..44 (categorical, as ``VmasEnv(categorical_actions=True)``),
``("agents", "reward")`` [N, K, 1] (the team's reward, the same for every agent: the task is cooperative).
``done``/``terminated``/``truncated`` [N, 1] are the team's, at the root, and so is ``state`` [N, K * D]
(every observation, for a mixer such as QMIX). A partial reset (``"_reset"`` [N, 1]) re-draws only the
masked entries. ``group_map`` is ``{"agents": ["agent_0", ...]}``, the keys TorchRL's multi-agent losses
(``QMixerLoss``, ``ClipPPOLoss`` with ``MultiAgentMLP``) read. No geometry or reward lives here.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from deepcov.sim.observations import get_builder
from deepcov.sim.team import TeamState, TeamWorld, observation_size, observe
from deepcov.sim.world import World


class CoverageTeamTorchRLEnv(EnvBase):
    """N team episodes of K agents stepped together (team.md).

    ``reset(TensorDict(shape=[N, 3], start_cells=[N, K]))`` fixes the objects and starts. ``observation``: the
    single-agent observation builder each agent's vector starts with (``deepcov.sim.observations``; ``plain`` by
    default, the team learner's ``after``).
    """

    batch_locked = True

    def __init__(self, world: World, n_agents: int = 2, num_envs: int = 1, observation: str = "plain"):
        super().__init__(device=world.device, batch_size=torch.Size([num_envs]))
        self.world, self.team = world, TeamWorld(world, n_agents)
        self.n_agents = n_agents
        self.observation_kind = observation
        self.build = get_builder(observation)
        self.state: TeamState | None = None
        self.group_map = {"agents": [f"agent_{i}" for i in range(n_agents)]}
        d = observation_size(world, n_agents, observation)
        n, k, dt, dev = num_envs, n_agents, world.dtype, self.device
        self.observation_spec = Composite(
            agents=Composite(observation=Unbounded(shape=(n, k, d), dtype=dt, device=dev), shape=(n, k), device=dev),
            state=Unbounded(shape=(n, k * d), dtype=dt, device=dev),
            steps=Bounded(0, world.config.max_steps, shape=(n, 1), dtype=torch.long, device=dev),
            shape=(n,),
            device=dev,
        )
        self.action_spec = Composite(
            agents=Composite(
                action=Categorical(world.config.n_actions, shape=(n, k), device=dev), shape=(n, k), device=dev
            ),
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

    def _observation(self) -> TensorDict:
        obs = observe(self.world, self.state, self.build)
        return TensorDict(
            agents=TensorDict(observation=obs, batch_size=(*self.batch_size, self.n_agents), device=self.device),
            state=obs.flatten(1),
            steps=self.state.t[:, None],
            batch_size=self.batch_size,
            device=self.device,
        )

    def _reset(self, tensordict: TensorDictBase | None) -> TensorDictBase:
        mask = None if tensordict is None else tensordict.get("_reset", None)
        given = {}
        if tensordict is not None:
            shapes = tensordict.get("shape", tensordict.get("points", None))
            cells = tensordict.get("start_cells", None)
            given = dict(shapes=shapes, start_cells=cells)
        if self.state is None or mask is None:
            self.state = self.team.reset(batch_size=self.batch_size[0], **given)
        else:
            mask = mask.reshape(-1)
            given = {key: None if v is None else v[mask] for key, v in given.items()}
            self.state = self.team.reset_where(self.state, mask, **given)
        out = self._observation()
        no = torch.zeros(*self.batch_size, 1, dtype=torch.bool, device=self.device)
        out.update(done=no, terminated=no.clone(), truncated=no.clone())
        return out

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        step = self.team.step(self.state, tensordict.get(("agents", "action")))
        self.state = step.state
        out = self._observation()
        reward = step.reward[:, None, None].expand(-1, self.n_agents, 1)
        out.set(("agents", "reward"), reward.clone())
        out.update(done=step.done[:, None], terminated=step.terminated[:, None], truncated=step.truncated[:, None])
        return out

    def _set_seed(self, seed: int | None) -> None:
        self.world.seed(seed)
        self.state = None
