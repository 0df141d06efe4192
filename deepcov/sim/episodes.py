"""Recorded episodes of one environment: what the figures, GIFs and notebooks draw.

``record_episode`` steps the world one environment at a time (drawing, not a hot path) with given
actions or a policy; ``record`` is the checked entry point (a start cell in range and free, and the
oracle's optimal plan when no policy is given).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import numpy as np
import torch

from deepcov.sim import oracle
from deepcov.sim.world import World


def to_numpy(x) -> np.ndarray:
    """A tensor (any device) or array-like as a numpy array."""
    return x.detach().cpu().numpy() if isinstance(x, torch.Tensor) else np.asarray(x)


@dataclasses.dataclass(frozen=True)
class Episode:
    """One recorded episode of a single environment, for ``episode_figure``.

    positions: [T + 1, 2] metres, x_0 (start) .. x_T; cameras: [T] camera index of step t = 1..T;
    seen: [T, P] bool, points covered from the view of step t; collided: [T] bool; angles: [T] the view's angle,
    degrees (the camera's, or in the continuous-action world any angle: ``cameras`` then holds the nearest camera).
    """

    shape: np.ndarray
    positions: np.ndarray
    cameras: np.ndarray
    seen: np.ndarray
    collided: np.ndarray
    angles: np.ndarray

    @property
    def first_covered(self) -> np.ndarray:
        """[P] int: the step t (1..T) that first covered each point, 0 where never covered."""
        ever = self.seen.any(0)
        return np.where(ever, self.seen.argmax(0) + 1, 0)


def record_episode(
    world: World, shape, start_cell: int, actions=None, policy=None, max_steps: int | None = None, covered=None
) -> Episode:
    """Run one episode on ``world`` and record it: the given ``actions`` (a sequence), or ``policy``
    (``policy(world, state) -> [1]`` actions) until done or ``max_steps`` (default: the world's).

    covered: bool [P], points already covered at the start (the notebooks' "what if" episodes); an
    episode that starts with every target covered takes no step."""
    if (actions is None) == (policy is None):
        raise ValueError("record_episode needs exactly one of actions and policy")
    shape_t = world.as_objects(to_numpy(shape))
    state = world.reset(shapes=shape_t, start_cell=torch.tensor([start_cell], device=world.device))
    if covered is not None:
        state = state.replace(covered=torch.as_tensor(covered).to(world.device).reshape(1, -1) & state.targets)
    positions, cameras, seen, collided, angles = [state.position[0]], [], [], [], []
    limit = len(actions) if actions is not None else (max_steps or world.config.max_steps)
    for t in range(limit):  # one environment, one step at a time: drawing, not a hot path
        if covered is not None and bool((state.covered | ~state.targets).all()):
            break
        action = torch.tensor([actions[t]], device=world.device) if actions is not None else policy(world, state)
        step = world.step(state, action)
        state = step.state
        positions.append(state.position[0])
        cameras.append(int(state.camera[0]))
        angles.append(float(state.angle[0]) if hasattr(state, "angle") else float(world.camera_deg[state.camera[0]]))
        seen.append(step.seen[0])
        collided.append(bool(step.collided[0]))
        if policy is not None and bool(step.done[0]):
            break
    return Episode(
        shape=to_numpy(shape_t[0]),
        positions=to_numpy(torch.stack(positions)),
        cameras=np.array(cameras, dtype=int),
        seen=np.array([to_numpy(s).astype(bool) for s in seen]).reshape(len(seen), -1),
        collided=np.array(collided, dtype=bool),
        angles=np.array(angles, dtype=float),
    )


def record(world: World, shape: Sequence, start_cell: int, policy: Callable | None = None) -> Episode:
    """One episode from ``start_cell``: ``policy`` (greedy, until done or ``max_steps``), or with
    ``policy=None`` the oracle's optimal plan (``oracle.optimal_plan``). Raises ValueError (one line)
    for a start cell out of range or colliding."""
    free = world.objects(world.as_objects(shape))["free"][0]
    if not 0 <= start_cell < world.config.n_cells:
        raise ValueError(f"start cell {start_cell} is outside 0..{world.config.n_cells - 1}")
    if not bool(free[start_cell]):
        raise ValueError(f"start cell {start_cell} collides with the {world.describe_object(shape)}")
    if policy is None:
        return record_episode(world, shape, start_cell, actions=oracle.optimal_plan(world, shape, start_cell))
    with torch.no_grad():
        return record_episode(world, shape, start_cell, policy=policy)
