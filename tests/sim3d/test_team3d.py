"""Several cameras in the 3D world (world3d.md §13): K = 1 is World3D bit for bit, agent-agent collisions as in
2D (team.md §1), shared coverage, and the value of a second greedy camera."""

from __future__ import annotations

import pytest
import torch
from tiny import tiny_3d

from deepcov.sim3d.cases import Case3D, build_cases
from deepcov.sim3d.planners import GreedyNBV
from deepcov.sim3d.team import TeamGreedy3D, TeamWorld3D, run_team3d, team_starts
from deepcov.sim3d.world import Pose, World3D, count, unpack

pytestmark = pytest.mark.xdist_group("test_team3d")

CASES = [("house", 1), ("arch", 2), ("block", 3), ("tower", 4), ("ring", 5), ("blob", 6), ("courtyard", 7)]
PLUS_X, MINUS_X = 1, 2  # world3d.md §4's moves


@pytest.fixture(scope="module")
def built():
    return build_cases([Case3D(family=f, seed=s) for f, s in CASES], tiny_3d())


def _twin_worlds(built, seed, **changes):
    config = built.world.config.model_copy(update=changes)
    return World3D(config, built.world.scenes, seed=seed), World3D(config, built.world.scenes, seed=seed)


def _row_of_three(world):
    """(scene, a, b, c): three free cells in a row along +x, each move between them possible."""
    nxt = world.next_cell
    for scene in range(world.n_scenes):
        for a in range(world.config.n_cells):
            b = int(nxt[a, PLUS_X])
            c = int(nxt[b, PLUS_X]) if b >= 0 else -1
            if c >= 0 and bool(world.passable[scene, a, PLUS_X]) and bool(world.passable[scene, b, PLUS_X]):
                return scene, a, b, c
    raise AssertionError("no three free cells in a row")


def _poses(cells, pan=0):
    cells = torch.tensor(cells)
    return Pose(cells, torch.full_like(cells, pan), torch.ones_like(cells), torch.zeros_like(cells))


def test_one_camera_is_the_world_bit_for_bit(built):
    world, twin = _twin_worlds(built, seed=3, max_steps=30)
    team = TeamWorld3D(twin, 1)
    scene = torch.arange(48) % world.n_scenes
    state, tstate = world.reset(scene), team.reset(scene)
    gen = torch.Generator().manual_seed(0)
    truncated = collided = 0
    for _ in range(40):
        action = torch.randint(world.config.n_actions, (48,), generator=gen)
        step, tstep = world.step(state, action), team.step(tstate, action[:, None])
        for name in ("cell", "pan", "tilt", "zoom"):
            assert torch.equal(getattr(step.state, name), getattr(tstep.state, name)[:, 0]), name
        assert torch.equal(step.state.covered, tstep.state.covered) and torch.equal(step.state.steps, tstep.state.steps)
        assert torch.equal(step.reward, tstep.reward) and torch.equal(step.new, tstep.new)
        assert torch.equal(step.terminated, tstep.terminated) and torch.equal(step.truncated, tstep.truncated)
        assert torch.equal(step.collided, tstep.collided[:, 0]) and torch.equal(step.blocked, tstep.blocked[:, 0])
        assert not tstep.bumped.any()
        truncated += int(step.truncated.sum())
        collided += int(step.collided.sum())
        state, tstate = step.state, tstep.state
    assert truncated and collided  # the comparison saw both flags set


def test_one_camera_draws_the_worlds_start_and_greedy_team_of_one_is_greedy(built):
    world, twin = _twin_worlds(built, seed=11)
    scene = torch.arange(20) % world.n_scenes
    state, tstate = world.reset(scene), TeamWorld3D(twin, 1).reset(scene)
    assert torch.equal(state.cell, tstate.cell[:, 0]) and torch.equal(state.pan, tstate.pan[:, 0])
    team = TeamWorld3D(world, 1)
    assert torch.equal(TeamGreedy3D()(team, tstate)[:, 0], GreedyNBV()(world, state))


def test_same_destination_and_swap_are_refused_following_is_not(built):
    world = built.world
    scene, a, b, c = _row_of_three(world)
    team = TeamWorld3D(world, 2)
    turn = 1  # pan change: one step counter-clockwise
    right, left = (int(world.encode_action(torch.tensor(m), torch.tensor(turn), 0, 0)) for m in (PLUS_X, MINUS_X))
    w = world.config
    # both into b (one cell between them); a swap; a follows b, which moves on
    starts = _poses([[a, c], [a, b], [a, b]])
    state = team.reset(torch.full((3,), scene), starts)
    out = team.step(state, torch.tensor([[right, left], [right, left], [right, right]]))
    assert out.state.cell.tolist() == [[a, c], [a, b], [b, c]]
    assert out.collided.tolist() == [[True, True], [True, True], [False, False]]
    assert out.bumped.tolist() == out.collided.tolist()
    assert out.state.pan.tolist() == [[1, 1]] * 3  # the camera still turns
    for row, n_collided in enumerate((2, 2, 0)):
        assert float(out.reward[row]) == pytest.approx(w.w3 * int(out.new[row]) - w.w2 * n_collided - w.w1)


def test_bad_teams_and_starts_are_refused(built):
    world = built.world
    scene, a, b, _ = _row_of_three(world)
    with pytest.raises(ValueError, match="at least 1"):
        TeamWorld3D(world, 0)
    team = TeamWorld3D(world, 2)
    with pytest.raises(ValueError, match="2 cameras"):
        team.reset(torch.tensor([scene]), torch.tensor([[a]]))
    with pytest.raises(ValueError, match="same cell"):
        team.reset(torch.tensor([scene]), torch.tensor([[a, a]]))
    blocked = int((~world.free[scene]).nonzero()[0])
    with pytest.raises(ValueError, match="collides"):
        team.reset(torch.tensor([scene]), torch.tensor([[a, blocked]]))
    with pytest.raises(ValueError, match="pan"):
        team.reset(torch.tensor([scene]), _poses([[a, b]], pan=world.config.pan_steps))
    drawn = TeamWorld3D(world, 4).reset(torch.arange(64) % world.n_scenes)
    assert (drawn.cell[:, :, None] == drawn.cell[:, None, :]).sum((1, 2)).eq(4).all()
    assert world.free[drawn.scene[:, None], drawn.cell].all()


def _overlapping_poses(world, scene):
    """Two poses at different free cells whose views share the most targets: Pose [1, 2]."""
    o = world.config.n_orientations
    sees = unpack(world.visible[scene], world.n_points).float()  # [C * O, N]
    shared = sees @ sees.T
    cell = torch.arange(shared.shape[0]) // o
    usable = world.free[scene][cell]
    shared[(cell[:, None] == cell[None]) | ~usable[:, None] | ~usable[None]] = 0
    p, q = divmod(int(shared.argmax()), shared.shape[0])
    n_t, n_z = len(world.config.tilts_deg), world.config.n_zooms
    pose = torch.tensor([[p, q]])
    orient = pose % o
    return Pose(pose // o, orient // (n_t * n_z), (orient // n_z) % n_t, orient % n_z)


def test_what_either_camera_sees_is_covered_for_both_and_counted_once(built):
    world = built.world
    team = TeamWorld3D(world, 2)
    scene = torch.arange(64) % world.n_scenes
    state = team.reset(scene)
    stay = world.encode_action(torch.zeros(64, 2, dtype=torch.long), 0, 0, 0)
    out = team.step(state, stay)
    alone = [world.step(state.agent(k), stay[:, k]) for k in range(2)]  # each camera on its own
    assert torch.equal(out.state.covered, alone[0].state.covered | alone[1].state.covered)
    assert torch.equal(out.new, count(alone[0].state.covered | alone[1].state.covered))
    # two views sharing targets: the shared ones count once, in the new targets and in the reward
    pose = _overlapping_poses(world, 0)
    state = team.reset(torch.tensor([0]), pose)
    stay = world.encode_action(torch.zeros_like(pose.zoom), 0, 0, pose.zoom)
    out = team.step(state, stay)
    views = [world.visible[0, world.pose_index(pose.cell[0, k], pose.pan[0, k], pose.tilt[0, k], pose.zoom[0, k])]
             for k in range(2)]  # fmt: skip
    assert int(count(views[0] & views[1])) > 0
    assert int(out.new[0]) == int(count(views[0] | views[1])) < int(count(views[0]) + count(views[1]))
    c = world.config
    assert float(out.reward[0]) == pytest.approx(c.w3 * int(out.new[0]) - c.w1)
    # a second step from the same poses sees nothing new for the team
    again = team.step(out.state, stay)
    assert not again.new.any() and torch.equal(again.state.covered, out.state.covered)


def test_two_greedy_cameras_need_fewer_steps_than_one(built):
    world = built.world
    steps = {}
    for k in (1, 2):
        team = TeamWorld3D(world, k)
        state = team.reset(built.start.scene, team_starts(world, built.start, k, seed=31))
        result = run_team3d(team, state, TeamGreedy3D())
        assert result["success"].all()
        assert torch.equal(result["fraction_covered"], torch.ones(len(built)))
        steps[k] = result["steps"].double()
    assert steps[2].mean() < steps[1].mean()
    assert (steps[2] <= steps[1]).float().mean() >= 0.5


def test_team_starts_extend_each_other_and_stay_in_the_start_component(built):
    world = built.world
    two, three = (team_starts(world, built.start, k, seed=5) for k in (2, 3))
    assert torch.equal(two.cell, three.cell[:, :2]) and torch.equal(two.pan, three.pan[:, :2])
    assert torch.equal(three.cell[:, 0], built.start.cell) and torch.equal(three.pan[:, 0], built.start.pan)
    state = TeamWorld3D(world, 3).reset(built.start.scene, three)  # distinct, free, on the lattice
    assert state.cell.shape == (len(built), 3)
