"""The lower bound on steps (world3d.md §8).

Every step takes one view, and after t steps the camera is at most t steps from its start. So the views
an episode of T steps takes form a cover of the targets in which at most T - t + 1 views lie t or more
steps from the start, for every t. The bound is the smallest T for which such a cover exists: an integer
program over the candidate views (one per distinct set of targets seen, the nearest to the start), solved
by HiGHS through SciPy, time-limited, its proven bound used (so it stays a lower bound when the solver
stops early). It is at least the fewest views that see every target (``min_views``, the plain set cover,
which the cover-then-tour planner also uses) and at least the steps to the nearest view of the target
farthest from the start.
"""

from __future__ import annotations

import weakref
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


def candidate_views(world: World3D, scene: int, order: torch.Tensor | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(poses [V], sees [V, N] bool): the free poses that see some target, one pose per distinct set seen
    (the first in ``order``, a permutation of the poses, when given)."""
    o = world.config.n_orientations
    table = world.visible[scene]  # [C * O, W]
    useful = (count(table) > 0) & world.free[scene].repeat_interleave(o)
    poses = useful.nonzero().flatten()
    if order is not None:
        poses = order[useful[order]]
    rows, first = np.unique(table[poses].cpu().numpy(), axis=0, return_index=True)
    keep = np.sort(first)
    sees = unpack(torch.as_tensor(table[poses][keep]), world.n_points).cpu().numpy()
    return poses[keep].cpu().numpy(), sees


# per world (weakly: a world's covers go with it), per (scene, time limit)
_CACHE: weakref.WeakKeyDictionary[World3D, dict[tuple[int, float], Cover]] = weakref.WeakKeyDictionary()


def min_views(world: World3D, scene: int, time_limit: float = 10.0) -> Cover:
    """The fewest views that see every coverable target of ``scene`` (cached per world and scene)."""
    covers = _CACHE.setdefault(world, {})
    if (scene, time_limit) not in covers:
        covers[(scene, time_limit)] = _solve(world, scene, time_limit)
    return covers[(scene, time_limit)]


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


def step_bound(world: World3D, state: State3D, cover: Cover, geometry, time_limit: float = 10.0) -> int:
    """A lower bound on the steps to see every target from ``state`` (batch 1, at its start): the module
    docstring's integer program, never below the plain cover's proven bound."""
    scene = int(state.scene[0])
    orient = int(world.orientation(state.pan, state.tilt, state.zoom)[0])
    steps = geometry.steps_from(scene, int(state.cell[0]), orient).clamp(min=1)  # [C * O]
    poses, sees = candidate_views(world, scene, order=torch.argsort(steps, stable=True))
    reach = steps[torch.as_tensor(poses, device=steps.device)].cpu().numpy()
    usable = reach < (1 << 19)  # views in another component of free cells are never reached
    poses, sees, reach = poses[usable], sees[usable], reach[usable]
    targets = world.targets[scene].cpu().numpy()
    if not targets.any():
        return 0
    program, _, _ = reach_program(sees[:, targets], reach, np.zeros(len(reach), dtype=np.int64), 1, time_limit)
    return max(cover.lower, program)


def reach_program(
    sees: np.ndarray, reach: np.ndarray, camera: np.ndarray, k: int, time_limit: float
) -> tuple[int, bool, np.ndarray]:
    """The smallest T for which views, each taken by one of ``k`` cameras, see every target with at most
    T - t + 1 of camera j's views at ``reach`` t or more, for every t and j (the module docstring; team_bound's
    for K cameras): (HiGHS's proven bound on T, solved to optimality, the views of its best solution).

    sees [V, targets] bool, reach [V] (>= 1) and camera [V] per candidate view. T is the sum of binaries
    y_1 >= y_2 >= ... (step t is taken), so the rows read "camera j's views at reach >= t <= y_t + y_{t+1} + ...",
    which holds for t > T too (no view beyond T); written as "<= T - t + 1" it would force T >= t - 1 for every
    level t of the farthest candidate, chosen or not. Horizon: the farthest reach plus the views of a greedy
    cover, less one (that cover taken one view a step once every view is in reach meets every row), so the
    optimum is never cut off.
    """
    from scipy.optimize import Bounds, LinearConstraint, milp
    from scipy.sparse import csr_matrix, hstack, vstack

    n = len(reach)
    top = int(reach.max())
    horizon = top + len(_greedy_cover(sees)) - 1
    levels = np.arange(1, top + 1)
    cover_rows = hstack([csr_matrix(sees.T.astype(np.float64)), csr_matrix((sees.shape[1], horizon))])
    # camera j, level t: sum of its views at reach >= t - sum_{tau >= t} y_tau <= 0
    tail = csr_matrix(np.triu(np.ones((top, horizon))))  # [levels, horizon]: tau >= t
    late = [
        hstack([csr_matrix(((reach[None, :] >= levels[:, None]) & (camera[None, :] == j)).astype(np.float64)), -tail])
        for j in range(k)
    ]
    order = csr_matrix(np.eye(horizon - 1, horizon, 1) - np.eye(horizon - 1, horizon))  # y_{t+1} - y_t <= 0
    a = vstack([cover_rows, *late, hstack([csr_matrix((horizon - 1, n)), order])]).tocsr()
    rows_late = k * top + horizon - 1
    lower = np.concatenate([np.ones(sees.shape[1]), np.full(rows_late, -np.inf)])
    upper = np.concatenate([np.full(sees.shape[1], np.inf), np.zeros(rows_late)])
    cost = np.concatenate([np.zeros(n), np.ones(horizon)])  # minimise T = sum of y
    result = milp(
        cost,
        constraints=LinearConstraint(a, lower, upper),
        integrality=np.ones(n + horizon),
        bounds=Bounds(0, 1),
        options={"time_limit": time_limit, "disp": False},
    )
    proven = result.fun if result.status == 0 else getattr(result, "mip_dual_bound", None)
    program = int(np.ceil(proven - 1e-6)) if proven is not None and np.isfinite(proven) else 0
    chosen = np.flatnonzero(result.x[:n] > 0.5) if result.x is not None else np.zeros(0, dtype=np.int64)
    return program, result.status == 0, chosen


def _greedy_cover(sees: np.ndarray) -> list[int]:
    """Views (rows of ``sees`` [V, targets]) picked one after another, each seeing most targets not yet seen."""
    left = sees.any(0)
    picked = []
    while left.any():
        best = int((sees & left).sum(1).argmax())
        picked.append(best)
        left &= ~sees[best]
    return picked
