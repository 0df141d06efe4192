"""The continuous-action 3D world against hand-computed geometry, the lattice world's tables and its plans."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import torch

pytest.importorskip("manifold3d")

from deepcov.eval.scoring3d import run_episodes  # noqa: E402
from deepcov.sim3d.cases import Built, build_cases, draw_cases  # noqa: E402
from deepcov.sim3d.config import World3DConfig  # noqa: E402
from deepcov.sim3d.continuous import ContinuousWorld3D  # noqa: E402
from deepcov.sim3d.mesh import Mesh  # noqa: E402
from deepcov.sim3d.observations import ContinuousLookahead, Lookahead, observation_size  # noqa: E402
from deepcov.sim3d.planners import GreedyNBV  # noqa: E402
from deepcov.sim3d.scene import make_scene  # noqa: E402
from deepcov.sim3d.world import Pose, State3D, World3D, unpack  # noqa: E402

SMALL = World3DConfig(cell=1.0, n_points=24, pan_steps=4, tilts_deg=(-45.0, 0.0), max_steps=40)
HAND = World3DConfig()  # cells of 0.5 m, pans of 45 degrees, zoom 1: 40 degrees to 5 m


def box(lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """An axis-aligned box's 8 corners and 12 faces, counter-clockwise seen from outside."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    v = np.array([[x, y, z] for z in (z0, z1) for y in (y0, y1) for x in (x0, x1)], dtype=float)
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    return v, np.array([f for a, b, c, d in quads for f in ((a, b, c), (a, c, d))])


def hand_world() -> ContinuousWorld3D:
    """Cube A [-0.5, 0.5]^2 x [0, 1], cube C behind it at x in [-2, -1], a thin plate off to the side at x 1.48 to
    1.52, y -2 to -1; target a on A's +x face, target c on C's +x face (hidden behind A from the +x axis)."""
    parts = [box((-0.5, -0.5, 0), (0.5, 0.5, 1)), box((-2, -0.5, 0), (-1, 0.5, 1)), box((1.48, -2, 0), (1.52, -1, 2))]
    vertices = np.concatenate([v for v, _ in parts])
    faces = np.concatenate([f + 8 * i for i, (_, f) in enumerate(parts)])
    points = np.array([[0.5, 0.25, 0.25], [-1.0, 0.25, 0.25]]), np.array([[1.0, 0, 0], [1.0, 0, 0]])
    config = HAND.model_copy(update={"n_points": 2})
    return ContinuousWorld3D(config, [make_scene(Mesh(vertices, faces, "hand"), config, points=points)])


def cell_at(config, x, y, z) -> int:
    nx, ny, _ = config.lattice
    i, j, k = (int((v + off) / config.cell) for v, off in ((x, config.half_width), (y, config.half_width), (z, 0)))
    return i + nx * (j + ny * k)


def start(world, x, y, z, pan=4) -> State3D:
    """One episode at the cell centre (x, y, z), pan step ``pan`` (4: looking along -x), level tilt, zoom 0."""
    one = torch.tensor([cell_at(world.config, x, y, z)])
    return world.reset(torch.zeros(1, dtype=torch.long), Pose(one, torch.tensor([pan]), torch.tensor([2]), one * 0))


def act(*values) -> torch.Tensor:
    return torch.tensor([values], dtype=torch.float32)


def test_a_target_in_front_is_seen_and_one_behind_the_mesh_is_not():
    world = hand_world()
    assert world.targets[0, :2].tolist() == [True, True]  # c is seen from between the cubes
    s = start(world, 1.75, 0.25, 0.25)
    out = world.step(s, act(0, 0, 0, 0, 0, 1))  # stay, zoom 1 (reaches 5 m): a at 1.25 m, c at 2.75 m behind A
    assert unpack(out.state.covered, 2)[0].tolist() == [True, False]
    assert out.new.tolist() == [1] and out.reward.tolist() == [-1 + 2]
    turned = world.step(s, act(0, 0, 0, 45, 0, 1))  # a 45-degree turn: a lies 45 degrees off the axis, out of view
    assert unpack(turned.state.covered, 2)[0].tolist() == [False, False]
    between = world.step(start(world, -0.75, 0.25, 0.25), act(0, 0, 0, 0, 0, 0))  # between the cubes: c at 0.25 m
    assert unpack(between.state.covered, 2)[0].tolist() == [False, True]


def test_a_move_through_the_mesh_or_too_near_it_is_refused_and_costs_w2():
    world = hand_world()
    through = world.step(
        start(world, 1.75, -1.25, 0.25), act(-0.5, 0, 0, 0, 0, 0)
    )  # both ends clear, crosses the plate
    assert through.collided.tolist() == [True] and not through.blocked.any()
    assert through.state.position.tolist() == [[1.75, -1.25, 0.25]] and through.reward.tolist() == [-101.0]
    s = world.step(start(world, 0.75, 0.25, 0.25), act(-0.3, 0, 0, 0, 0, 0))  # ends 0.05 m from cube A
    assert s.collided.tolist() == [True]
    free = world.step(start(world, 1.75, 0.25, 0.25), act(-0.3, 0.1, 0.2, 0, 0, 0))
    assert not free.collided.any()
    assert torch.allclose(free.state.position, torch.tensor([[1.45, 0.35, 0.45]]))
    out = world.step(start(world, 2.25, 0.25, 0.25), act(0.5, 0, 0, 0, 0, 0))  # would leave the workspace
    assert out.blocked.tolist() == [True] and out.collided.tolist() == [False]
    assert out.state.position.tolist() == [[2.25, 0.25, 0.25]] and out.reward.tolist() == [-1.0 + 2 * out.new.item()]


def test_the_true_pose_keeps_its_nearest_lattice_pose_and_offset():
    world = hand_world()
    out = world.step(start(world, 1.75, 0.25, 0.25, pan=0), act(-0.2, 0.1, 0.4, 30, -20, 0.6))
    s = out.state
    assert torch.allclose(s.position, torch.tensor([[1.55, 0.35, 0.65]]))
    assert s.pan_deg.tolist() == [30.0] and s.tilt_deg.tolist() == [-20.0] and s.zoom.tolist() == [1]
    assert s.cell.tolist() == [cell_at(HAND, 1.55, 0.35, 0.65)] and s.pan.tolist() == [1] and s.tilt.tolist() == [1]
    expected = torch.tensor([[(1.55 - 1.75) / 0.5, (0.35 - 0.25) / 0.5, (0.65 - 0.75) / 0.5, -15 / 45, 10 / 30]])
    assert torch.allclose(world.pose_offset(s), expected, atol=1e-5)
    back = world.step(s, act(0, 0, 0, -45, -45, 0))  # the pan wraps; the tilt change is clipped to one level
    assert back.state.pan_deg.tolist() == [345.0] and back.state.tilt_deg.tolist() == [-50.0]
    low = world.step(back.state, act(0, 0, 0, 0, -30, 0))  # then clamped at the lowest level
    assert low.state.tilt_deg.tolist() == [-60.0] and low.state.tilt.tolist() == [0]


def test_actions_map_to_the_unit_box_and_back_and_are_clipped():
    world = hand_world()
    a = act(0.5, -0.25, 0.1, 45, -30, 1)
    assert torch.allclose(world.to_unit(a), torch.tensor([[1.0, -0.5, 0.2, 1.0, -1.0, 1.0]]))
    assert torch.allclose(world.from_unit(world.to_unit(a)), a)
    assert torch.equal(world.as_action(act(9, -9, 0, 90, 0, 5)), act(0.5, -0.5, 0, 45, 0, 1))
    with pytest.raises(ValueError, match="NaN"):
        world.as_action(act(float("nan"), 0, 0, 0, 0, 0))
    with pytest.raises(ValueError, match="evenly spaced"):
        ContinuousWorld3D(HAND.model_copy(update={"tilts_deg": (-60.0, 0.0, 30.0)}), world.scenes)


@pytest.fixture(scope="module")
def small():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return build_cases(draw_cases(7, 5), SMALL, "score")


def test_tracing_at_every_lattice_pose_reproduces_the_visibility_table(small):
    lattice = small.world
    world = ContinuousWorld3D(SMALL, lattice.scenes)
    o = SMALL.n_orientations
    for m in range(lattice.n_scenes):
        cells = lattice.free[m].nonzero().squeeze(1).repeat_interleave(o)
        orient = torch.arange(o).repeat(len(cells) // o)
        pan, tilt, zoom = orient // 4, (orient // 2) % 2, orient % 2
        covered = torch.zeros(len(cells), lattice.visible.shape[-1], dtype=torch.uint8)
        state = State3D(torch.full_like(cells, m), cells, pan, tilt, zoom, covered, torch.zeros_like(cells))
        assert torch.equal(world.seen(world.continuous(state)), lattice.seen(state))


def test_lattice_actions_step_as_in_the_lattice_world(small):
    lattice = small.world
    world = ContinuousWorld3D(SMALL, lattice.scenes)
    gen = torch.Generator().manual_seed(2)
    a, b = small.start, world.continuous(small.start)
    for _ in range(12):
        action = torch.randint(SMALL.n_actions, (a.batch_size,), generator=gen)
        ours, theirs = world.step(b, world.lattice_actions[action]), lattice.step(a, action)  # float actions
        for f in ("cell", "pan", "tilt", "zoom", "covered", "steps"):
            assert torch.equal(getattr(ours.state, f), getattr(theirs.state, f)), f
        for f in ("reward", "terminated", "truncated", "collided", "blocked", "new"):
            assert torch.equal(getattr(ours, f), getattr(theirs, f)), f
        assert torch.equal(world.step(b, action).state.covered, ours.state.covered)  # long actions: the same
        a, b = theirs.state, ours.state


def test_greedy_plans_replay_with_the_same_coverage_and_steps(small):
    world = ContinuousWorld3D(SMALL, small.world.scenes)
    continuous = Built(world, world.continuous(small.start), small.coverable, small.names)
    ours, theirs = run_episodes(continuous, GreedyNBV()), run_episodes(small, GreedyNBV())
    keys = ("steps", "success", "fraction_covered", "collisions")
    assert [[r[k] for k in keys] for r in ours] == [[r[k] for k in keys] for r in theirs]


def test_the_bound_and_the_planners_of_continuous_cases_are_the_lattices(small):
    from deepcov.eval.scoring3d import bounds, on_lattice

    assert on_lattice(small) is small
    world = ContinuousWorld3D(SMALL, small.world.scenes)
    continuous = Built(world, world.continuous(small.start), small.coverable, small.names)
    lattice = on_lattice(continuous)
    assert type(lattice.world) is World3D and type(lattice.start) is State3D
    for f in ("scene", "cell", "pan", "tilt", "zoom", "covered", "steps"):
        assert torch.equal(getattr(lattice.start, f), getattr(small.start, f)), f
    assert [b["bound"] for b in bounds(continuous)] == [b["bound"] for b in bounds(small)]


def test_the_observation_is_the_lattice_one_and_the_offset(small):
    world = ContinuousWorld3D(SMALL, small.world.scenes)
    state = world.step(world.continuous(small.start), world.from_unit(torch.full((len(small), 6), 0.3))).state
    obs = ContinuousLookahead(world)(state)
    assert obs.shape == (len(small), observation_size(SMALL) + 5)
    assert torch.equal(obs[:, : observation_size(SMALL)], Lookahead(world)(state))
    assert torch.equal(obs[:, -5:], world.pose_offset(state))
    assert isinstance(world, World3D)


def test_greedys_plan_on_a_held_out_case_replays_step_for_step():
    from deepcov.runs import shipped
    from deepcov.sim3d.cases import read_cases

    config, cases = read_cases(shipped.resolve_cases("world3d/heldout"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        built = build_cases(cases[:1], config, "score")
    world = ContinuousWorld3D(config, built.world.scenes)
    lattice, ours, planner, steps = built.start, world.continuous(built.start), GreedyNBV(), 0
    while True:
        action = planner(built.world, lattice)
        theirs, mine = built.world.step(lattice, action), world.step(ours, action)
        for f in ("cell", "pan", "tilt", "zoom", "covered"):
            assert torch.equal(getattr(theirs.state, f), getattr(mine.state, f)), f
        assert torch.equal(theirs.reward, mine.reward) and torch.equal(theirs.terminated, mine.terminated)
        lattice, ours, steps = theirs.state, mine.state, steps + 1
        if bool(theirs.done.all()):
            break
    assert bool(mine.terminated.all()) and steps == 25  # greedy's 25 steps on block:30013610, as in World3D
