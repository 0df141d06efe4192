"""The batched world (world.md §1-§8): steps, rewards, episodes, resets, seeding, the tabular
index; hand-computed cases, then property tests against ``scalar_reference.py``.

Coverage sets quoted below for (8, 8, 2) and its cells come from the world.md §5-§6 rules
(computed with the scalar reference and checked by hand where a comment says why).
Cells are ``i + 10 j`` with centre ((i + 0.5) 2, (j + 0.5) 2); an action is
``move * 5 + camera`` with move m heading (m - 1) 45 degrees (world.md §4).
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pytest
import scalar_reference as ref
import torch
from conftest import requires_cuda
from hypothesis import given, settings
from hypothesis import strategies as st

from deepcov.sim import observations
from deepcov.sim.config import WorldConfig
from deepcov.sim.world import State, World

STAY, EAST, NORTH_EAST, NORTH, NORTH_WEST, WEST, SOUTH_WEST, SOUTH, SOUTH_EAST = range(9)
PAPER = (8.0, 8.0, 2.0)
ALL_POINTS = (1 << 11) - 1


def act(move: int, camera: int) -> int:
    return move * 5 + camera


def make_world(shapes=(PAPER,), dtype: str = "float64", device: str = "cpu", seed: int = 0, **config) -> World:
    return World(WorldConfig(shapes=None if shapes is None else list(shapes), dtype=dtype, **config), device, seed)


def start(world: World, cell: int, n: int = 1) -> State:
    return world.reset(batch_size=n, start_cell=torch.full((n,), cell, dtype=torch.long, device=world.device))


def step(world: World, state: State, *actions: int):
    return world.step(state, torch.tensor(actions, device=world.device))


def mask_of(covered: torch.Tensor) -> int:
    return sum(1 << k for k, c in enumerate(covered.tolist()) if c)


def indices(covered: torch.Tensor) -> list[int]:
    return covered.nonzero().flatten().tolist()


# =========================================================================== world.md §1, §4, §9
@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_paper_object_has_88_free_cells_and_all_points_coverable(dtype):
    world = make_world(dtype=dtype)
    assert int(world.fixed_objects["free"].sum()) == 88  # hand count in test_geometry.py
    assert bool(world.fixed_coverable.all())
    assert world.fixed_table.shape == (1, 100, 5, 11)


def test_cell_centres_and_indices():
    world = make_world()
    assert world.cell_centres.shape == (100, 2)
    assert world.cell_centres[0].tolist() == [1.0, 1.0]
    assert world.cell_centres[42].tolist() == [5.0, 9.0]  # i = 2, j = 4
    assert world.cell_centres[99].tolist() == [19.0, 19.0]


def test_reset_state():
    world = make_world()
    state = start(world, 42, n=3)
    assert state.position.tolist() == [[5.0, 9.0]] * 3
    assert state.cell.tolist() == [42] * 3
    assert not state.covered.any()  # world.md §7: nothing covered at reset
    assert state.camera.tolist() == [-1] * 3 and state.t.tolist() == [0] * 3 and state.n_new.tolist() == [0] * 3
    assert bool(state.targets.all())


def test_start_cell_that_collides_is_refused():
    with pytest.raises(ValueError):
        start(make_world(), 23)  # (7, 5) is inside (8, 8, 2)


def test_start_cells_are_uniform_over_free_cells():
    world = make_world(dtype="float32", seed=1)
    n = 88 * 200
    counts = torch.bincount(world.reset(batch_size=n).cell, minlength=100)
    free = world.fixed_objects["free"][0]
    assert int(counts[~free].sum()) == 0
    observed = counts[free].double()
    chi2 = float(((observed - 200) ** 2 / 200).sum())
    assert (observed > 0).all() and chi2 < 87 + 8 * math.sqrt(2 * 87)  # 87 dof: mean 87, sd 13.2


# =========================================================================== world.md §4 moves
def test_grid_moves_follow_the_headings():
    # From cell 55 (11, 11), well above the object: move m goes to the neighbour at (m - 1) 45 deg.
    world = make_world()
    state = start(world, 55, n=9)
    out = step(world, state, *[act(m, 4) for m in range(9)])
    offsets = [(0, 0), (1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1)]
    assert out.state.cell.tolist() == [55 + di + 10 * dj for di, dj in offsets]
    assert out.state.position.tolist() == [[11.0 + 2 * di, 11.0 + 2 * dj] for di, dj in offsets]
    assert not out.collided.any() and not out.blocked.any()


def test_collision_is_refused_with_its_penalty(device):
    # Cell 22 (5, 5) is free: the hull's edge p_0 -> p_4 is at y = 4.166 below it. Moving east goes to
    # (7, 5), below the hull edge p_4 -> p_5 (6.828 there): a collision; south-east (7, 3) as well.
    # Camera 4 faces -x from (5, 5): p_0 (2, 0.089) is at 238.6 deg, p_1 (3.86, 0.94) at 254 deg, both
    # outside 185 +- 20, and the other points lie to the right: nothing is covered.
    # Reward = -w1 - w2 = -101; the agent stays.
    world = make_world(device=device)
    state = start(world, 22, n=2)
    out = step(world, state, act(EAST, 4), act(SOUTH_EAST, 4))
    assert out.collided.tolist() == [True, True]
    assert out.blocked.tolist() == [False, False]
    assert out.state.cell.tolist() == [22, 22]
    assert out.state.position.tolist() == [[5.0, 5.0]] * 2
    assert out.reward.tolist() == [-101.0, -101.0]
    assert not out.state.covered.any()
    # Coverage is then evaluated where the agent stayed: camera 2 from (5, 5) covers p_1, p_2:
    # reward -1 - 100 + 2 * 2 = -97.
    out = step(world, state, act(EAST, 2), act(STAY, 2))
    assert indices(out.state.covered[0]) == [1, 2] == indices(out.state.covered[1])
    assert out.reward.tolist() == [-97.0, 3.0]


@pytest.mark.parametrize(
    "cell, moves",
    [
        (0, [WEST, SOUTH_WEST, SOUTH, NORTH_WEST, SOUTH_EAST]),  # (1, 1): every move with a -x or -y part
        (99, [EAST, NORTH_EAST, NORTH, NORTH_WEST, SOUTH_EAST]),  # (19, 19): every move with a +x or +y part
    ],
)
def test_blocked_boundary_moves(cell, moves, device):
    # Leaving the grid is not carried out and costs only the step's -w1 = -1. Camera 2 (down) from
    # (1, 1) looks at x in [1 -+ tan 20] near y = 0, left of p_0 = (2, 0.089); from (19, 19) it sees
    # nothing either (the object is far below the 10 m range).
    world = make_world(device=device)
    state = start(world, cell, n=len(moves))
    out = step(world, state, *[act(m, 2) for m in moves])
    assert out.blocked.all() and not out.collided.any()
    assert out.state.cell.tolist() == [cell] * len(moves)
    assert out.reward.tolist() == [-1.0] * len(moves)
    stay = step(world, start(world, cell), act(STAY, 2))
    assert not stay.blocked.any()


def test_continuous_kinematics_is_eq_14(device):
    # x_t = x_(t-1) + 2 (cos, sin)((m - 1) 45 deg), not snapped to cells.
    world = make_world(kinematics="continuous", device=device)
    state = start(world, 74, n=9)  # (9, 15): every move stays above the object (y >= 13 > 8)
    out = step(world, state, *[act(m, 4) for m in range(9)])
    expected = [(9.0, 15.0)] + [
        (9.0 + 2 * math.cos(math.radians(45 * k)), 15.0 + 2 * math.sin(math.radians(45 * k))) for k in range(8)
    ]
    np.testing.assert_allclose(out.state.position.cpu().numpy(), expected, atol=1e-12)
    # (10.414, 16.414) lies in cell (5, 8) = 85; (7.586, 13.586) in (3, 6) = 63.
    assert out.state.cell[NORTH_EAST] == 85 and out.state.cell[SOUTH_WEST] == 63
    assert not out.blocked.any() and not out.collided.any()
    twice = step(world, out.state, *[act(m, 4) for m in range(9)])
    np.testing.assert_allclose(
        twice.state.position.cpu().numpy(), [(2 * x - 9.0, 2 * y - 15.0) for x, y in expected], atol=1e-12
    )


def test_continuous_kinematics_blocked_and_collisions():
    world = make_world(kinematics="continuous")
    corner = start(world, 0, n=3)  # (1, 1)
    out = step(world, corner, act(WEST, 2), act(SOUTH_WEST, 2), act(NORTH, 2))
    # (-1, 1) and (-0.414, -0.414) leave W; (1, 3) does not.
    assert out.blocked.tolist() == [True, True, False]
    np.testing.assert_allclose(out.state.position.numpy(), [(1, 1), (1, 1), (1, 3)], atol=1e-12)
    assert out.reward.tolist()[:2] == [-1.0, -1.0]
    # W is closed: from (18, 10) a step east ends on its boundary x = 20, which is allowed.
    edge = corner.replace(position=torch.tensor([[18.0, 10.0]] * 3, dtype=torch.float64))
    out = step(world, edge, act(EAST, 2), act(EAST, 2), act(EAST, 2))
    assert not out.blocked.any()
    assert out.state.position[0].tolist() == [20.0, 10.0]
    # A destination inside the hull: refused with -w1 - w2 (camera 4 from (5, 5) sees nothing).
    out = step(world, start(world, 22), act(EAST, 4))
    assert out.collided.tolist() == [True] and out.reward.tolist() == [-101.0]
    assert out.state.position.tolist() == [[5.0, 5.0]]


# =========================================================================== world.md §7 rewards, episodes
def test_first_time_coverage_is_rewarded_once(device):
    # (8, 9, 2) from (9, 17) (cell 84): camera index 2 (0 deg, down) covers the peak p_5 = (9, 8)
    # straight below (test_geometry.py): reward -1 + 2 * 1 = 1; the same view again: -1.
    world = make_world(shapes=[(8.0, 9.0, 2.0)], device=device)
    state = start(world, 84)
    first = step(world, state, act(STAY, 2))
    assert indices(first.state.covered[0]) == [5]
    assert first.state.n_new.tolist() == [1] and first.reward.tolist() == [1.0]
    again = step(world, first.state, act(STAY, 2))
    assert again.state.n_new.tolist() == [0] and again.reward.tolist() == [-1.0]
    assert step(world, state, act(STAY, 0)).state.covered.sum() == 0  # index 0 is -85 deg: faces +x


# The views used below, from the world's rules (8, 8, 2): cell 42 (5, 9): camera 0 -> {5},
# 1 -> {4}, 2 -> {0, 1, 2, 3}, 3, 4 -> {}; 43 (7, 9): 4 -> {}; 44 (9, 9): 3 -> {5};
# 45 (11, 9): 2 -> {7, 8, 9, 10}, 3 -> {6}.
PLAN = [act(STAY, 2), act(STAY, 0), act(STAY, 1), act(EAST, 4), act(EAST, 3), act(EAST, 2), act(STAY, 3)]
PLAN_NEW = [4, 1, 1, 0, 0, 4, 1]  # points covered for the first time; 11 in all after step 7
PLAN_CELLS = [42, 42, 42, 43, 44, 45, 45]


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_episode_terminates_at_full_coverage(dtype, device):
    world = make_world(dtype=dtype, device=device)
    state = start(world, 42)
    for t, (action, n_new, cell) in enumerate(zip(PLAN, PLAN_NEW, PLAN_CELLS, strict=True), start=1):
        out = step(world, state, action)
        state = out.state
        assert state.cell.tolist() == [cell] and state.t.tolist() == [t]
        assert state.n_new.tolist() == [n_new]
        assert out.reward.tolist() == [-1.0 + 2.0 * n_new]  # -w1 + w3 n_new
        assert out.terminated.tolist() == [t == len(PLAN)]
        assert not out.truncated.any()
    assert bool(state.covered.all())


def test_termination_counts_only_the_targets():
    world = make_world()
    state = start(world, 42)
    only_peak = state.replace(targets=torch.tensor([[k == 5 for k in range(11)]]))
    out = step(world, only_peak, act(STAY, 0))  # covers p_5 alone
    assert out.terminated.tolist() == [True]
    assert step(world, state, act(STAY, 0)).terminated.tolist() == [False]


# (1, 2, 2) has an uncoverable point. Its x-range is clamped to [0, 8], so the base chord runs from
# p_10 = (8, 0.011) up to p_0 = (0, 0.607) and passes above the tail: at p_9 = (7.185, 0.035) the
# chord is at 0.011 + 0.596 * 0.815 / 8 = 0.072. Every ray reaching p_9 from a cell centre (y >= 1)
# crosses the chord after it, closer to the sensor, so p_9 is never visible (the scalar reference
# agrees, over all 100 cells and 5 cameras).
HIDDEN_TAIL = (1.0, 2.0, 2.0)


def test_uncoverable_points_are_reported_and_not_targets():
    with pytest.warns(UserWarning, match=r"cannot be covered"):
        world = make_world(shapes=[HIDDEN_TAIL])
    expected = [k != 9 for k in range(11)]
    assert world.fixed_coverable[0].tolist() == expected
    state = world.reset(batch_size=2)
    assert state.targets.tolist() == [expected] * 2
    # Every target covered is a full coverage: the episode terminates without p_9.
    nearly = state.replace(covered=torch.tensor([expected] * 2))
    assert step(world, nearly, act(STAY, 4), act(STAY, 4)).terminated.tolist() == [True, True]
    # A user-given object in a world of random objects gets the same targets (world.md §7).
    random_world = make_world(shapes=None)
    given_shape = random_world.reset(shapes=torch.tensor([HIDDEN_TAIL, PAPER], dtype=torch.float64))
    assert given_shape.targets.tolist() == [expected, [True] * 11]


def test_termination_wins_at_the_step_limit():
    world = make_world(max_steps=len(PLAN))
    state = start(world, 42)
    for action in PLAN:
        out = step(world, state, action)
        state = out.state
    assert out.terminated.tolist() == [True] and out.done.tolist() == [True]


@pytest.mark.parametrize("max_steps", [3, 100])
def test_truncation_at_max_steps(max_steps):
    # From cell 42 camera 4 sees nothing: every step is -1, nothing terminates.
    world = make_world(dtype="float32", max_steps=max_steps)
    state = start(world, 42, n=2)
    for t in range(1, max_steps + 1):
        out = step(world, state, act(STAY, 4), act(STAY, 3))
        state = out.state
        assert out.truncated.tolist() == [t == max_steps] * 2
        assert not out.terminated.any()
        assert out.reward.tolist() == [-1.0, -1.0]
    assert state.t.tolist() == [max_steps] * 2
    assert out.done.all()


def test_step_does_not_modify_its_input():
    world = make_world(shapes=None, dtype="float32")
    state = world.reset(batch_size=8)
    before = {f.name: getattr(state, f.name).clone() for f in dataclasses.fields(state)}
    world.step(state, torch.arange(8) * 5)
    for name, value in before.items():
        assert torch.equal(getattr(state, name), value), name


# =========================================================================== world.md §8 tabular index
TENT = [(10 + 0.1 * (k - 5), 5.0 - abs(k - 5)) for k in range(11)]  # centroid (10, 25 / 11)


def test_tabular_index_by_hand():
    world = make_world()
    assert observations.n_distance_bins(world.config) == 59
    assert observations.n_paper_states(world.config) == 100 * 12 * 59 == 70800
    state = start(world, 42)
    # (8, 8, 2): centroid (8, 3.4037) (x = 8 by symmetry); from (5, 9): d = sqrt(3^2 + 5.5963^2)
    # = sqrt(40.318) = 6.3497 -> d / 0.5 = 12.70 -> d^ = 13. Index (42 * 12 + 0) * 59 + 13 = 29749.
    assert observations.paper_index(world, state).tolist() == [29749]
    out = step(world, state, act(STAY, 2))  # covers p_0..p_3: n_new = 4 -> (42 * 12 + 4) * 59 + 13
    assert observations.paper_index(world, out.state).tolist() == [29985]
    # A crafted state: the tent's centroid is (10, 25 / 11 = 2.2727). From cell 99 (19, 19):
    # d = sqrt(9^2 + 16.7273^2) = sqrt(360.80) = 18.9948 -> 37.99 -> 38; with n_new = 3:
    # (99 * 12 + 3) * 59 + 38 = 1191 * 59 + 38 = 70269 + 38 = 70307.
    tent = torch.tensor([TENT], dtype=torch.float64)
    crafted = state.replace(
        points=tent,
        position=torch.tensor([[19.0, 19.0]], dtype=torch.float64),
        cell=torch.tensor([99]),
        n_new=torch.tensor([3]),
    )
    assert observations.paper_index(world, crafted).tolist() == [70307]
    # d^ is clamped to 58: the tent moved by (-30, -30) has its centroid at (-20, -27.73), d = 60.8 m.
    far = crafted.replace(points=tent - 30.0, n_new=torch.tensor([0]))
    assert observations.paper_index(world, far).tolist() == [(99 * 12 + 0) * 59 + 58]


# =========================================================================== resets and seeding
def _fields(state: State) -> dict[str, torch.Tensor]:
    return {f.name: getattr(state, f.name) for f in dataclasses.fields(state)}


@pytest.mark.parametrize("shapes", [None, [PAPER], [PAPER, (10.0, 10.0, 2.5), (5.0, 6.0, 1.4), (14.0, 15.0, 1.0)]])
def test_masked_reset_redraws_only_the_masked_entries(shapes):
    world = make_world(shapes=shapes, dtype="float32", seed=3)
    state = world.reset(batch_size=8)
    actions = torch.Generator().manual_seed(0)
    for _ in range(3):
        state = world.step(state, torch.randint(45, (8,), generator=actions)).state
    mask = torch.tensor([True, False, True, False, False, False, False, True])
    new = world.reset(state, mask)
    for name, value in _fields(new).items():
        assert torch.equal(value[~mask], _fields(state)[name][~mask]), name
    assert new.t[mask].tolist() == [0, 0, 0] and new.camera[mask].tolist() == [-1, -1, -1]
    assert not new.covered[mask].any() and new.n_new[mask].tolist() == [0, 0, 0]
    assert new.free[mask].gather(1, new.cell[mask][:, None]).all()
    assert torch.equal(new.position[mask], world.cell_centres[new.cell[mask]])
    if shapes is None:  # random objects: the masked entries get new ones
        assert not torch.equal(new.shape[mask], state.shape[mask])
    else:  # fixed objects: every entry holds its object's tensors (one object: shared, not copied)
        for name in ("points", "normals", "offsets", "free"):
            assert torch.equal(new.__dict__[name], world.fixed_objects[name][new.object_id]), name
        assert torch.equal(new.targets, world.fixed_coverable[new.object_id])
    unchanged = world.reset(state, torch.zeros(8, dtype=torch.bool))
    assert all(torch.equal(value, _fields(state)[name]) for name, value in _fields(unchanged).items())


def test_masked_reset_with_given_shapes_and_cells():
    world = make_world(shapes=None, dtype="float64", seed=3)
    state = world.reset(batch_size=4)
    mask = torch.tensor([False, True, False, True])
    new = world.reset(
        state, mask, shapes=torch.tensor([PAPER, PAPER], dtype=torch.float64), start_cell=torch.tensor([42, 0])
    )
    assert new.shape[mask].tolist() == [list(PAPER)] * 2
    assert new.cell[mask].tolist() == [42, 0]
    np.testing.assert_allclose(new.points[1].numpy(), ref.boundary_points(*PAPER), atol=1e-9)
    assert torch.equal(new.shape[~mask], state.shape[~mask])


def _rollout(world: World, n: int = 16, steps: int = 5) -> list[dict[str, torch.Tensor]]:
    actions = torch.Generator().manual_seed(11)
    state = world.reset(batch_size=n)
    out = [_fields(state)]
    for _ in range(steps):
        result = world.step(state, torch.randint(45, (n,), generator=actions))
        state = world.reset(result.state, result.done)
        out.append(_fields(state) | {"reward": result.reward})
    return out


def _same(a: list[dict], b: list[dict]) -> bool:
    return all(torch.equal(x[k], y[k]) for x, y in zip(a, b, strict=True) for k in x)


def test_seeding_reproduces_episodes():
    config = WorldConfig(dtype="float32")
    first = _rollout(World(config, seed=7))
    assert _same(first, _rollout(World(config, seed=7)))
    assert not torch.equal(_rollout(World(config, seed=8))[0]["shape"], first[0]["shape"])
    world = World(config, seed=123)
    world.seed(7)  # re-seeding restarts the same stream
    assert _same(first, _rollout(world))


# =========================================================================== properties vs reference
def _compare_episode(world: World, state: State, points: np.ndarray, moves, cameras, kinematics: str) -> None:
    """Step the world and the scalar reference side by side along one action sequence (batch 1)."""
    position = tuple(state.position[0].tolist())
    covered = 0
    for t, (m, k) in enumerate(zip(moves, cameras, strict=True), start=1):
        expected = ref.step(points, position, covered, m, k, kinematics)
        if expected.margin < 1e-10:
            return  # a decision on its threshold: later steps would follow either branch
        out = step(world, state, act(m, k))
        state = out.state
        where = f"step {t} from {position} move {m} camera {k}"
        np.testing.assert_allclose(state.position[0].tolist(), expected.position, atol=1e-9, err_msg=where)
        assert mask_of(state.covered[0]) == expected.covered, where
        assert out.reward.tolist() == [expected.reward], where
        assert out.collided.tolist() == [expected.collided], where
        assert out.blocked.tolist() == [expected.blocked and m != STAY], where
        full = expected.covered == ALL_POINTS
        assert out.terminated.tolist() == [full], where
        assert out.truncated.tolist() == [t >= world.config.max_steps and not full], where
        position, covered = expected.position, expected.covered
        if full or t >= world.config.max_steps:
            return


actions_strategy = st.lists(st.tuples(st.integers(0, 8), st.integers(0, 4)), min_size=1, max_size=12)
shape_strategy = st.tuples(st.floats(1, 18), st.floats(5, 15), st.floats(1, 4))


@settings(max_examples=30)
@given(
    seed=st.integers(0, 2**31),
    plan=actions_strategy,
    kinematics=st.sampled_from(["grid", "continuous"]),
    max_steps=st.integers(1, 12),
)
@pytest.mark.slow
def test_random_object_episodes_match_reference(seed, plan, kinematics, max_steps):
    # Random objects (all 11 points are targets), traced at every step.
    world = make_world(shapes=None, seed=seed, kinematics=kinematics, max_steps=max_steps)
    state = world.reset(batch_size=1)
    a, b, c = state.shape[0].tolist()
    points = ref.boundary_points(a, b, c)
    np.testing.assert_allclose(state.points[0].numpy(), points, atol=1e-9)
    assert not ref.collides(points, tuple(state.position[0].tolist()))  # world.md §4: a free start
    moves, cameras = zip(*plan, strict=True)
    _compare_episode(world, state, points, moves, cameras, kinematics)


@functools.cache
def paper_world() -> World:
    """Built once: its visibility tables are the lookup that grid stepping uses."""
    return make_world(shapes=[PAPER, (10.0, 10.0, 2.5), (5.0, 6.0, 1.4), (14.0, 15.0, 1.0)], max_steps=12)


@settings(max_examples=30)
@given(object_id=st.integers(0, 3), cell=st.integers(0, 99), plan=actions_strategy)
def test_fixed_object_episodes_match_reference(object_id, cell, plan):
    world = paper_world()
    shape = world.config.shapes[object_id]
    points = ref.boundary_points(*shape)
    if ref.collides(points, ref.cell_centre(cell)):
        return
    state = world.reset(shapes=torch.tensor([shape], dtype=torch.float64), start_cell=torch.tensor([cell]))
    assert state.object_id.tolist() == [object_id]
    moves, cameras = zip(*plan, strict=True)
    _compare_episode(world, state, points, moves, cameras, "grid")


@settings(max_examples=15)
@given(
    seed=st.integers(0, 2**31),
    kinematics=st.sampled_from(["grid", "continuous"]),
    dtype=st.sampled_from(["float32", "float64"]),
)
@pytest.mark.slow
def test_step_batch_of_one_equals_batch_of_many(seed, kinematics, dtype):
    world = make_world(shapes=None, seed=seed, kinematics=kinematics, dtype=dtype)
    n = 12
    state = world.reset(batch_size=n)
    actions = torch.Generator().manual_seed(seed)
    for _ in range(4):
        action = torch.randint(45, (n,), generator=actions)
        batched = world.step(state, action)
        for i in range(n):
            one = world.step(state.index(torch.tensor([i])), action[i : i + 1])
            for name in ("reward", "terminated", "truncated", "collided", "blocked"):
                assert torch.equal(getattr(one, name)[0], getattr(batched, name)[i]), name
            for name, value in _fields(one.state).items():
                assert torch.equal(value[0], _fields(batched.state)[name][i]), name
        state = batched.state


# =========================================================================== CPU == CUDA
@requires_cuda
@pytest.mark.parametrize("kinematics", ["grid", "continuous"])
def test_cuda_world_equals_cpu(kinematics):
    shapes = torch.tensor([PAPER, (10.0, 10.0, 2.5), (5.0, 6.0, 1.4), (14.0, 15.0, 1.0)] * 8, dtype=torch.float64)
    cells = torch.tensor([42, 0, 0, 0] * 8)
    actions = torch.randint(45, (20, 32), generator=torch.Generator().manual_seed(0))
    runs = {}
    for device in ("cpu", "cuda"):
        world = make_world(shapes=None, device=device, kinematics=kinematics)
        state = world.reset(shapes=shapes.to(device), start_cell=cells.to(device))
        trace = []
        for a in actions:
            out = world.step(state, a.to(device))
            state = out.state
            trace.append((state.position.cpu(), state.covered.cpu(), out.reward.cpu(), out.done.cpu()))
        runs[device] = trace
    for (p0, c0, r0, d0), (p1, c1, r1, d1) in zip(runs["cpu"], runs["cuda"], strict=True):
        torch.testing.assert_close(p0, p1, rtol=0, atol=1e-12)
        assert torch.equal(c0, c1) and torch.equal(r0, r1) and torch.equal(d0, d1)


def test_reachable_cells_stop_at_a_wall():
    world = World(seed=0)
    free = torch.ones(2, 100, dtype=torch.bool)
    free[0, 5::10] = False  # column i = 5 blocked: diagonal moves cannot pass it either
    free[1, [1, 10, 11]] = False  # cell 0 walled into the corner
    reach = world.reachable_cells(free, torch.tensor([0, 99]))
    left = torch.tensor([i % 10 < 5 for i in range(100)])
    assert torch.equal(reach[0], left)
    assert torch.equal(reach[1], free[1] & (torch.arange(100) != 0))
    assert world.reachable_cells(free[1:], torch.tensor([0]))[0].nonzero().squeeze(1).tolist() == [0]
