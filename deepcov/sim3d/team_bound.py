"""A lower bound on the steps of K cameras (world3d.md §8's step bound, generalised to §13's teams).

The argument. Let camera k start at pose s_k and write r_k(v) = max(1, d(s_k, v)) for the pose steps d of
``distances`` (a move and a camera change per step). After step tau every camera k is at a pose v with
d(s_k, v) <= tau: a step changes a pose by at most one pose step, and a refused move (a collision with the mesh
or another camera) only keeps the camera where it was. Nothing is seen at reset, so the views of an episode of T
steps are the poses after steps 1..T, one per camera per step; the view camera k takes at step tau has
r_k(v) <= tau. Hence camera k's views V_k satisfy, for every t >= 1, |{v in V_k : r_k(v) >= t}| <= T - t + 1
(those views are taken at steps t..T, one per step), and the union of the V_k sees every target. The bound is
the smallest integer T for which such sets exist: an integer program (``bound.reach_program``) with a binary
x[v, k] per camera and candidate view, T as its objective, one covering row per target and one row per camera
and level t (T written as a sum of ordered binaries y_1 >= y_2 >= ..., so that a level beyond T asks for no
view there rather than for T >= t - 1).

Its candidates: for camera k, one free pose per distinct set of targets seen, the nearest to s_k (swapping a view
for one that sees the same targets and is no farther from s_k keeps every row satisfied), leaving out the poses
s_k cannot reach. HiGHS solves it through SciPy within a time limit; when the solver stops early its proven dual
bound is used, so the result stays a lower bound. For K = 1 it is ``bound.step_bound``'s program exactly.

Two cheap bounds are kept beside it (they hold without the solver): every step takes at most K views, so
T >= ceil(fewest views / K) (the set cover's proven lower bound); and the target whose nearest view is farthest
from every camera needs T >= min over cameras and views of it of r_k(v). Adding a camera never raises the bound
(a K-camera solution is a (K + 1)-camera one in which the new camera takes nothing), and the integer program is
never below the cheap bounds (t = 1 summed over the cameras gives the first, t = r gives the second).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np
import torch

from deepcov.sim3d.bound import Cover, candidate_views, min_views, reach_program

UNREACHED = 1 << 19  # pose steps at or above this: another component of free cells (distances.FAR)


@dataclass(frozen=True)
class TeamBound:
    """A lower bound on a team's steps and its parts."""

    steps: int  # max of the three below: the bound
    program: int  # the integer program's proven bound
    views: int  # ceil(the set cover's proven bound / K)
    reach: int  # the farthest target's nearest view from the nearest camera
    optimal: bool  # the integer program was solved to optimality
    seconds: float
    views_of: list[list[int]] = dataclasses.field(default_factory=list)  # per camera: the program's views (poses)


def reaches(world, geometry, state) -> list[torch.Tensor]:
    """Per camera of ``state`` (a ``TeamState3D`` of batch 1), r_k over every pose: [C * O] long, at least 1."""
    scene = int(state.scene[0])
    orient = world.orientation(state.pan[0], state.tilt[0], state.zoom[0])
    return [
        geometry.steps_from(scene, int(state.cell[0, k]), int(orient[k])).clamp(min=1) for k in range(state.n_agents)
    ]


def team_bound(world, state, geometry, cover: Cover | None = None, time_limit: float = 10.0) -> TeamBound:
    """The lower bound of the module docstring on the steps to see every target from ``state`` (a ``TeamState3D``
    of batch 1, at its start); ``geometry``: a ``planners.Geometry`` of ``world``; ``cover``: ``min_views``'s
    (computed when not given)."""
    start = time.perf_counter()
    scene = int(state.scene[0])
    targets = world.targets[scene].cpu().numpy()
    if not targets.any():
        return TeamBound(0, 0, 0, 0, True, time.perf_counter() - start)
    cover = cover or min_views(world, scene, time_limit)
    k = state.n_agents
    sees_cols, reach_cols, camera_of, pose_cols = [], [], [], []
    for j, steps in enumerate(reaches(world, geometry, state)):
        poses, sees = candidate_views(world, scene, order=torch.argsort(steps, stable=True))
        reach = steps[torch.as_tensor(poses, device=steps.device)].cpu().numpy()
        near = reach < UNREACHED
        sees_cols.append(sees[near][:, targets])
        reach_cols.append(reach[near])
        camera_of.append(np.full(int(near.sum()), j))
        pose_cols.append(poses[near])
    sees, reach, camera = np.concatenate(sees_cols), np.concatenate(reach_cols), np.concatenate(camera_of)
    # the cheap bounds: views per step, and the farthest target's nearest view
    views = math.ceil(cover.lower / k)
    nearest = np.where(sees, reach[:, None], UNREACHED).min(0)  # [targets]
    far = int(nearest.max())
    if far >= UNREACHED:
        raise ValueError(f"scene {scene}: some target is seen from no pose the cameras reach")
    program, optimal, chosen = reach_program(sees, reach, camera, k, time_limit)
    poses = np.concatenate(pose_cols)
    views_of = [[int(poses[c]) for c in chosen if camera[c] == j] for j in range(k)]
    steps = max(program, views, far)
    return TeamBound(steps, program, views, far, optimal, time.perf_counter() - start, views_of)
