"""Gymnasium adapters of the continuous-action worlds (continuous.md, continuous3d.md):
``deepcov/CoverageContinuous-v0`` and ``deepcov/Coverage3DContinuous-v0``.

The coverage envs of ``gym_env``, ``gym_vector`` and ``gym_env3d`` with the continuous world inside and a
``Box`` action scaled to [-1, 1]^n (``from_unit``): in 2D (dx, dy, θ), -1 and 1 being -s and s metres and the
lowest and highest camera angle; in 3D (dx, dy, dz, pan change, tilt change, zoom), ``ContinuousWorld3D``'s
box. The symmetric box is what Stable-Baselines3's checker asks for. Observations, reset options, info and
autoreset are those of the lattice envs; the 3D env's ``position`` is the true one, and its ``angles`` (pan in
[0, 360), tilt) the true orientation in degrees.
"""

from __future__ import annotations

import weakref

import numpy as np
import torch
from gymnasium import spaces

from deepcov.envs.gym_env import CoverageEnv
from deepcov.envs.gym_env3d import Coverage3DEnv, observation_space
from deepcov.envs.gym_vector import CoverageVectorEnv
from deepcov.sim.continuous import ContinuousWorld
from deepcov.sim3d.config import World3DConfig
from deepcov.sim3d.continuous import ContinuousWorld3D
from deepcov.sim3d.world import World3D


def unit_box(dims: int = 3) -> spaces.Box:
    """The action space: the world's action scaled to [-1, 1]^dims ((dx, dy, θ) in 2D, continuous.md §2)."""
    return spaces.Box(-1.0, 1.0, shape=(dims,), dtype=np.float32)


def unit_actions(world, actions, n: int) -> torch.Tensor:
    """``n`` actions of the unit box as the continuous world's [n, D]; ValueError (one line) outside it."""
    d, names = world.action_shape[0], ", ".join(world.action_names)
    try:
        raw = np.asarray(actions, dtype=np.float64).reshape(n, d)
    except (TypeError, ValueError):
        raise ValueError(f"actions must be {n} x {d} numbers ({names} in [-1, 1])") from None
    if not np.isfinite(raw).all() or (np.abs(raw) > 1).any():
        raise ValueError(f"actions ({names}) must be finite and lie in [-1, 1]")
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


_CONTINUOUS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()  # a scene's World3D -> its continuous twin


def continuous_world3d(world: World3D) -> ContinuousWorld3D:
    """The ``ContinuousWorld3D`` of a ``World3D``'s scenes (kept while the lattice world is: ``scene_world``'s
    cache)."""
    if world not in _CONTINUOUS:
        _CONTINUOUS[world] = ContinuousWorld3D(world.config, world.scenes, world.device)
    return _CONTINUOUS[world]


def observation_space3d(config: World3DConfig) -> spaces.Dict:
    """``gym_env3d.observation_space`` and ``angles``: float32 [2], the true pan in [0, 360) and tilt, degrees."""
    space = observation_space(config)
    t = config.tilts_deg
    angles = spaces.Box(np.array([0.0, t[0]], np.float32), np.array([360.0, t[-1]], np.float32), dtype=np.float32)
    return spaces.Dict({**space.spaces, "angles": angles})


class Continuous3DCoverageEnv(Coverage3DEnv):
    """One episode of the continuous-action 3D world (continuous3d.md); constructor, reset options and info as
    ``Coverage3DEnv``'s. Action: ``Box(-1, 1, (6,))``, ``ContinuousWorld3D.from_unit``'s box."""

    observation_space_of = staticmethod(observation_space3d)

    @staticmethod
    def action_space_of(config: World3DConfig) -> spaces.Box:
        return unit_box(6)

    def world_of(self, world: World3D) -> ContinuousWorld3D:
        return continuous_world3d(world)

    def world_action(self, action) -> torch.Tensor:
        return unit_actions(self.world, action, 1)

    def _obs(self) -> dict:
        s = self.state
        angles = torch.stack([s.pan_deg, s.tilt_deg], -1)[0].cpu().numpy().astype(np.float32)
        return {**super()._obs(), "angles": angles}
