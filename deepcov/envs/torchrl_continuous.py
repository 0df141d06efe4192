"""TorchRL adapter of the continuous-action world (continuous.md): ``CoverageTorchRLEnv`` with a box action.

``ContinuousTorchRLEnv(world, num_envs, observation)`` is the batched lattice env over a ``ContinuousWorld``:
the same observations, rewards, done flags and partial resets; its ``action`` is float [N, 3], (dx, dy, θ) in
[-1, 1] (``ContinuousWorld.from_unit``), a ``Bounded`` spec that TorchRL's ``TanhNormal`` actors and
``TD3Loss`` read their bounds from.
"""

from __future__ import annotations

import torch
from torchrl.data import Bounded

from deepcov.envs.torchrl_env import CoverageTorchRLEnv
from deepcov.sim.continuous import ContinuousWorld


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
