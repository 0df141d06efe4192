"""The 3D planners against the exact optimum, the exact optimum against plain breadth-first search, the
bound under both, and the tours against brute force."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import torch
from tiny import tiny_3d

from deepcov.eval import scoring3d
from deepcov.sim3d.bound import min_views, step_bound
from deepcov.sim3d.cases import Case3D, build_cases
from deepcov.sim3d.oracle import fewest_steps, pose_transitions
from deepcov.sim3d.planners import CoverThenTour, Geometry, GreedyNBV, _held_karp, _ortools_tour, open_tour
from deepcov.sim3d.world import Pose, unpack

pytestmark = pytest.mark.xdist_group("test_planners3d")


@pytest.fixture(scope="module")
def built():
    cases = [Case3D(family=f, seed=s) for f, s in [("house", 1), ("arch", 2), ("block", 3), ("tower", 4)]]
    return build_cases(cases, tiny_3d())


def _row(built, i):
    return built.start.index(torch.tensor([i]))


def _brute_force(world, start, limit):
    """Breadth-first search over (pose, seen) with ``World3D.step`` itself, no pruning."""
    scene = int(start.scene[0])
    frontier = {
        (int(start.cell[0]), int(start.pan[0]), int(start.tilt[0]), int(start.zoom[0]), (0,) * start.covered.shape[1])
    }
    a = world.config.n_actions
    for depth in range(1, limit + 1):
        rows = torch.tensor([r[:4] for r in frontier]).repeat_interleave(a, dim=0)
        covered = torch.tensor([r[4] for r in frontier], dtype=torch.uint8).repeat_interleave(a, dim=0)
        state = world.reset(torch.full((len(rows),), scene), Pose(*rows.T)).replace(covered=covered)
        out = world.step(state, torch.arange(a).repeat(len(frontier)))
        if bool(out.terminated.any()):
            return depth
        s = out.state
        frontier = set(
            zip(
                s.cell.tolist(),
                s.pan.tolist(),
                s.tilt.tolist(),
                s.zoom.tolist(),
                map(tuple, s.covered.tolist()),
                strict=True,
            )
        )
    return None


def test_exact_search_matches_breadth_first_search_without_pruning():
    # one tilt and one zoom, 4 targets: every (pose, seen) state is enumerable
    config = tiny_3d(n_points=4, tilts_deg=(0.0,), fovs_deg=(80.0,), ranges_m=(2.5,))
    built = build_cases([Case3D(family="house", seed=1), Case3D(family="ring", seed=2)], config)
    for i in range(len(built)):
        start = _row(built, i)
        brute = _brute_force(built.world, start, 15)
        assert brute is not None
        assert fewest_steps(built.world, start, upper=15) == brute
        assert fewest_steps(built.world, start, upper=brute - 1) is None  # nothing shorter exists


def test_pose_transitions_agree_with_the_world(built):
    world = built.world
    table = pose_transitions(world, 1)
    poses = torch.arange(0, table.shape[0], 7)
    o = world.config.n_orientations
    for a in (0, 5, 40, 125):
        cell, orient = poses // o, poses % o
        n_t, n_z = len(world.config.tilts_deg), world.config.n_zooms
        pose = Pose(cell, orient // (n_t * n_z), (orient // n_z) % n_t, orient % n_z)
        state = world.reset(torch.full_like(cell, 1), pose)
        moved, _, _ = world.move(state, torch.full_like(cell, a))
        assert torch.equal(world.pose_index(moved.cell, moved.pan, moved.tilt, moved.zoom), table[poses, a])


@pytest.mark.slow
def test_planners_succeed_and_sit_between_the_bound_and_the_optimum(built):
    greedy = scoring3d.run_episodes(built, GreedyNBV())
    tour = scoring3d.run_episodes(built, CoverThenTour())
    bounds = scoring3d.bounds(built)
    ratios = []
    for i, (g, t, b) in enumerate(zip(greedy, tour, bounds, strict=True)):
        assert g["success"] and t["success"]
        assert t["steps"] <= g["steps"]  # cover-then-tour keeps greedy's walk among its candidates
        best = fewest_steps(built.world, _row(built, i), upper=t["steps"])
        assert best is not None and b["bound"] <= best <= t["steps"]
        ratios.append(t["steps"] / best)
    assert np.mean(ratios) <= 1.25


def test_the_cover_sees_every_target_and_the_solver_proves_it(built):
    world = built.world
    cover = min_views(world, 0)
    sees = unpack(world.visible[0, cover.views], world.n_points)
    assert bool((sees.any(0) | ~world.targets[0]).all())
    assert cover.optimal and cover.lower == len(cover.views) and cover.gap == 0
    bound = step_bound(world, _row(built, 0), cover, Geometry(world))
    assert bound >= len(cover.views)


def _length(cost, order):
    """The cost of the open path 0 -> order[0] -> order[1] -> ..."""
    return cost[0, order[0]] + sum(cost[a, b] for a, b in zip(order, order[1:], strict=False))


def test_held_karp_finds_the_best_open_path():
    rng = np.random.default_rng(0)
    for k in (2, 3, 5, 6):
        cost = rng.integers(1, 9, size=(k + 1, k + 1)).astype(float)
        order = _held_karp(cost)

        best = min(itertools.permutations(range(1, k + 1)), key=lambda o, c=cost: _length(c, o))
        assert sorted(order) == list(range(1, k + 1))
        assert _length(cost, order) == _length(cost, best)


def test_ortools_tours_visit_every_view_and_come_near_the_exact_tour():
    rng = np.random.default_rng(1)
    points = rng.uniform(0, 10, size=(10, 2))
    cost = np.ceil(np.linalg.norm(points[:, None] - points[None], axis=-1)) + 1
    exact, heuristic = _held_karp(cost), _ortools_tour(cost)
    assert sorted(heuristic) == list(range(1, 10))
    assert _length(cost, heuristic) <= 1.1 * _length(cost, exact)
    assert open_tour(cost[:1, :1]) == []
