"""The lower bound on steps (world3d.md §8): every step takes one view, so no episode is shorter than the
fewest views that see every target (a set cover, solved as an integer program by HiGHS through SciPy,
time-limited, its gap reported), nor than the steps from the start to the nearest pose that sees the
target farthest from it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from deepcov.sim3d.world import State3D, World3D, count, unpack


@dataclass(frozen=True)
class Cover:
    """A set of views that sees every target, and what the solver proved about it."""

    views: list[int]  # pose indices (cell * O + orientation)
    lower: int  # the solver's proven lower bound on the number of views
    optimal: bool  # lower == len(views)
    seconds: float

    @property
    def gap(self) -> float:
        """(views - lower) / views: 0 when the cover is proven to be the fewest."""
        return (len(self.views) - self.lower) / max(len(self.views), 1)


def candidate_views(world: World3D, scene: int) -> tuple[np.ndarray, np.ndarray]:
    """(poses [V], sees [V, N] bool): the free poses that see some target, one pose per distinct set seen."""
    o = world.config.n_orientations
    table = world.visible[scene] & world.targets_packed[scene]  # [C * O, W]
    useful = (count(table) > 0) & world.free[scene].repeat_interleave(o)
    poses = useful.nonzero().flatten()
    rows, first = np.unique(table[poses].cpu().numpy(), axis=0, return_index=True)
    keep = np.sort(first)
    sees = unpack(torch.as_tensor(table[poses][keep]), world.n_points).cpu().numpy()
    return poses[keep].cpu().numpy(), sees & world.targets[scene].cpu().numpy()


_CACHE: dict[tuple[int, int, float], Cover] = {}


def min_views(world: World3D, scene: int, time_limit: float = 10.0) -> Cover:
    """The fewest views that see every coverable target of ``scene`` (cached per world and scene)."""
    key = (id(world), scene, time_limit)
    if key not in _CACHE:
        _CACHE[key] = _solve(world, scene, time_limit)
    return _CACHE[key]


def _solve(world: World3D, scene: int, time_limit: float) -> Cover:
    import time

    from scipy.optimize import Bounds, LinearConstraint, milp
    from scipy.sparse import csr_matrix

    start = time.perf_counter()
    poses, sees = candidate_views(world, scene)
    targets = world.targets[scene].cpu().numpy()
    a = csr_matrix(sees[:, targets].T.astype(np.float64))  # [targets, views]
    n = len(poses)
    result = milp(
        np.ones(n),
        constraints=LinearConstraint(a, lb=1.0, ub=np.inf),
        integrality=np.ones(n),
        bounds=Bounds(0, 1),
        options={"time_limit": time_limit, "disp": False},
    )
    if result.x is None:
        raise RuntimeError(f"set cover of scene {scene}: HiGHS found no cover ({result.message})")
    views = [int(poses[i]) for i in np.flatnonzero(result.x > 0.5)]
    dual = getattr(result, "mip_dual_bound", None)
    lower = len(views) if result.status == 0 else int(np.ceil((dual or 0) - 1e-6))
    return Cover(views, lower, lower == len(views), time.perf_counter() - start)


def step_bound(world: World3D, state: State3D, cover: Cover, geometry) -> int:
    """A lower bound on the steps to see every target from ``state`` (batch 1, at its start)."""
    scene = int(state.scene[0])
    o = world.config.n_orientations
    orient = int(world.orientation(state.pan, state.tilt, state.zoom)[0])
    steps = geometry.steps_from(scene, int(state.cell[0]), orient).clamp(min=1)  # [C * O]
    steps = torch.where(world.free[scene].repeat_interleave(o), steps, 1 << 30)
    sees = unpack(world.visible[scene], world.n_points) & world.targets[scene]  # [C * O, N]
    nearest = torch.where(sees, steps[:, None], 1 << 30).amin(0)[world.targets[scene]]
    return max(cover.lower, int(nearest.max()) if nearest.numel() else 0)
