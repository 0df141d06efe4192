"""TorchRL adapters of the continuous-action worlds (continuous.md, continuous3d.md): the lattice envs with a box
action.

``ContinuousTorchRLEnv(world, num_envs, observation)`` is the batched lattice env over a ``ContinuousWorld``:
the same observations, rewards, done flags and partial resets; its ``action`` is float [N, 3], (dx, dy, θ) in
[-1, 1] (``ContinuousWorld.from_unit``), a ``Bounded`` spec that TorchRL's ``TanhNormal`` actors and
``TD3Loss`` read their bounds from. ``Continuous3DTorchRLEnv(world, num_envs)`` is ``Coverage3DTorchRLEnv`` over
a ``ContinuousWorld3D`` in the same way: ``action`` float [N, 6] in [-1, 1], ``position`` the true one, and two
more keys, ``angles`` [N, 2] (the true pan and tilt, degrees) and ``observation`` [N, D] (the 3D learner's
look-ahead features at the nearest lattice pose and the true pose's offset, ``ContinuousLookahead``).
"""

from __future__ import annotations

import torch
from tensordict import TensorDict
from torchrl.data import Bounded, Unbounded

from deepcov.envs.torchrl_env import CoverageTorchRLEnv
from deepcov.envs.torchrl_env3d import Coverage3DTorchRLEnv
from deepcov.sim.continuous import ContinuousWorld
from deepcov.sim3d.continuous import ContinuousWorld3D


class ContinuousTorchRLEnv(CoverageTorchRLEnv):
    """``num_envs`` continuous-action episodes stepped together; keys as ``CoverageTorchRLEnv``'s, the action
    float [N, 3] in [-1, 1]."""

    def __init__(self, world: ContinuousWorld, num_envs: int, observation: str = "plain"):
        if not isinstance(world, ContinuousWorld):
            raise TypeError("ContinuousTorchRLEnv steps a ContinuousWorld")
        super().__init__(world, num_envs, observation)
        self.action_spec = Bounded(-1.0, 1.0, shape=(num_envs, 3), dtype=world.dtype, device=self.device)

    def world_action(self, action: torch.Tensor) -> torch.Tensor:
        return self.world.from_unit(action)


class Continuous3DTorchRLEnv(Coverage3DTorchRLEnv):
    """``num_envs`` continuous-action 3D episodes stepped together; keys as ``Coverage3DTorchRLEnv``'s and
    ``angles``, ``observation`` (module docstring), the action float [N, 6] in [-1, 1]."""

    def __init__(self, world: ContinuousWorld3D, num_envs: int):
        if not isinstance(world, ContinuousWorld3D):
            raise TypeError("Continuous3DTorchRLEnv steps a ContinuousWorld3D")
        from deepcov.sim3d.observations import ContinuousLookahead

        super().__init__(world, num_envs)
        self.look = ContinuousLookahead(world)
        n, dev, t = num_envs, self.device, world.config.tilts_deg
        self.action_spec = Bounded(-1.0, 1.0, shape=(n, 6), dtype=torch.float32, device=dev)
        low = torch.tensor([0.0, t[0]], device=dev).expand(n, 2)
        high = torch.tensor([360.0, t[-1]], device=dev).expand(n, 2)
        self.observation_spec["angles"] = Bounded(low, high, shape=(n, 2), dtype=torch.float32, device=dev)
        size = self.look(world.reset(torch.zeros(1, dtype=torch.long, device=dev))).shape[-1]
        self.observation_spec["observation"] = Unbounded(shape=(n, size), dtype=torch.float32, device=dev)

    def _observation(self) -> TensorDict:
        out = super()._observation()
        out.update(angles=torch.stack([self.state.pan_deg, self.state.tilt_deg], -1), observation=self.look(self.state))
        return out

    def world_action(self, action: torch.Tensor) -> torch.Tensor:
        return self.world.from_unit(action)
