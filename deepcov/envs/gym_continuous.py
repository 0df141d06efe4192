"""Gymnasium adapters of the continuous-action world (continuous.md): ``deepcov/CoverageContinuous-v0``.

The coverage envs of ``gym_env`` and ``gym_vector`` with ``ContinuousWorld`` inside and a ``Box`` action:
(dx, dy, θ) scaled to [-1, 1]^3 (``ContinuousWorld.from_unit``: -1 and 1 are -s and s metres, the lowest and
the highest camera angle), the symmetric box that Stable-Baselines3's checker asks for. Observations, reset
options, info and autoreset are those of the lattice envs.
"""

from __future__ import annotations

import numpy as np
import torch
from gymnasium import spaces

from deepcov.envs.gym_env import CoverageEnv
from deepcov.envs.gym_vector import CoverageVectorEnv
from deepcov.sim.continuous import ContinuousWorld


def unit_box() -> spaces.Box:
    """The action space: (dx, dy, θ) in [-1, 1]^3 (continuous.md §2)."""
    return spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)


def unit_actions(world: ContinuousWorld, actions, n: int) -> torch.Tensor:
    """``n`` actions of the unit box as the world's [n, 3] (metres, degrees); ValueError (one line) outside it."""
    try:
        raw = np.asarray(actions, dtype=np.float64).reshape(n, 3)
    except (TypeError, ValueError):
        raise ValueError(f"actions must be {n} x 3 numbers (dx, dy, angle in [-1, 1])") from None
    if not np.isfinite(raw).all() or (np.abs(raw) > 1).any():
        raise ValueError("actions (dx, dy, angle) must be finite and lie in [-1, 1]")
    return world.from_unit(torch.as_tensor(raw))


class ContinuousCoverageEnv(CoverageEnv):
    """One episode of the continuous-action world; constructor, observations and info as ``CoverageEnv``'s.
    Action: ``Box(-1, 1, (3,))``, (dx, dy, θ) scaled (module docstring)."""

    world_class = ContinuousWorld

    @staticmethod
    def action_space_of(world) -> spaces.Box:
        return unit_box()

    def world_action(self, action) -> torch.Tensor:
        return unit_actions(self.world, action, 1)


class ContinuousCoverageVectorEnv(CoverageVectorEnv):
    """``num_envs`` episodes of the continuous-action world driven by one batched world (``CoverageVectorEnv``'s
    autoreset and info); ``action_space`` is the batch of ``Box(-1, 1, (3,))``, float32 [N, 3]."""

    world_class = ContinuousWorld
    action_space_of = staticmethod(ContinuousCoverageEnv.action_space_of)

    def world_actions(self, actions: np.ndarray) -> torch.Tensor:
        if actions.shape != (self.num_envs, 3):
            raise ValueError(f"actions must be [{self.num_envs}, 3], got an array of shape {actions.shape}")
        return unit_actions(self.world, actions, self.num_envs)
