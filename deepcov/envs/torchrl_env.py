"""TorchRL adapter: a batched, stateful ``EnvBase`` over one ``World``.

``CoverageTorchRLEnv(world, num_envs)`` has ``batch_size=[num_envs]``; it holds the
current ``State`` and only translates: actions in, the world's reward and done flags
out, the observation from a pluggable builder (``deepcov.observations``). A partial
reset (the ``"_reset"`` mask a collector sends) re-draws only the masked entries through
``World.reset(state, mask)``. No geometry, reward or kinematics lives here.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from deepcov.observations import get_builder, observation_size
from deepcov.world import State, World


class CoverageTorchRLEnv(EnvBase):
    """``num_envs`` coverage episodes stepped together (SPEC §4-§7).

    world: the batched core (its device is the env's device); num_envs: batch size N;
    observation: name of a builder in ``deepcov.observations.BUILDERS``.
    Keys: ``observation`` [N, D] float, ``action`` [N] long in 0..44, ``reward`` [N, 1],
    ``done``/``terminated``/``truncated`` [N, 1] bool, ``steps`` [N, 1] long (steps taken).
    """

    batch_locked = True

    def __init__(self, world: World, num_envs: int, observation: str = "plain"):
        super().__init__(device=world.device, batch_size=torch.Size([num_envs]))
        self.world = world
        self.observation_kind = observation
        self.build = get_builder(observation)
        self.state: State | None = None
        n, dim, dt = num_envs, observation_size(world, observation), world.dtype
        self.observation_spec = Composite(
            observation=Unbounded(shape=(n, dim), dtype=dt, device=self.device),
            steps=Bounded(0, world.config.max_steps, shape=(n, 1), dtype=torch.long, device=self.device),
            shape=(n,),
            device=self.device,
        )
        self.action_spec = Categorical(world.config.n_actions, shape=(n,), device=self.device)
        self.reward_spec = Unbounded(shape=(n, 1), dtype=dt, device=self.device)
        flag = Categorical(2, shape=(n, 1), dtype=torch.bool, device=self.device)
        self.done_spec = Composite(
            done=flag, terminated=flag.clone(), truncated=flag.clone(), shape=(n,), device=self.device
        )

    def _observation(self) -> TensorDict:
        return TensorDict(
            observation=self.build(self.world, self.state),
            steps=self.state.t[:, None],
            batch_size=self.batch_size,
            device=self.device,
        )

    def _reset(self, tensordict: TensorDictBase | None) -> TensorDictBase:
        mask = None if tensordict is None else tensordict.get("_reset", None)
        if self.state is None or mask is None:
            self.state = self.world.reset(batch_size=self.batch_size[0])
        else:
            self.state = self.world.reset(self.state, mask.reshape(-1))
        out = self._observation()
        no = torch.zeros(*self.batch_size, 1, dtype=torch.bool, device=self.device)
        out.update(done=no, terminated=no.clone(), truncated=no.clone())
        return out

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        step = self.world.step(self.state, tensordict.get("action"))
        self.state = step.state
        out = self._observation()
        out.update(
            reward=step.reward[:, None],
            done=step.done[:, None],
            terminated=step.terminated[:, None],
            truncated=step.truncated[:, None],
        )
        return out

    def _set_seed(self, seed: int | None) -> None:
        self.world.seed(seed)
        self.state = None
