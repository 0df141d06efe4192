"""K agents in the 2D world (team.md): K = 1 is today's world, agent-agent collisions, the joint optimum
against a brute-force joint search."""

from __future__ import annotations

import pytest
import torch

from deepcov.sim import oracle
from deepcov.sim.config import WorldConfig
from deepcov.sim.team import TeamWorld, resolve_moves
from deepcov.sim.team_oracle import fixed_world, joint_optimum, joint_search, lower_bound
from deepcov.sim.world import World

# Tiny worlds where the brute-force joint search over (K cells, mask) is fast.
TINY2 = WorldConfig(
    workspace=8.0, grid=4, range_m=4.0, n_points=5, n_samples=201, cameras_deg=(-60.0, 0.0, 60.0), max_steps=30,
    shape_ranges=dict(a=(1.0, 5.0), b=(2.0, 6.0), c=(0.5, 1.5)),
)  # fmt: skip
TINY3 = WorldConfig(
    workspace=6.0, grid=3, range_m=4.0, n_points=5, n_samples=201, cameras_deg=(-80.0, 80.0), max_steps=30,
    shape_ranges=dict(a=(1.0, 5.0), b=(1.0, 5.0), c=(0.3, 1.2)),
)  # fmt: skip
# Crowded cases of TINY3 where the first witnesses collide (found by a scan): the joint search decides.
CROWDED = [
    pytest.param((3.786019802093506, 4.657098770141602, 1.141593337059021), [7, 6, 0], marks=pytest.mark.slow),
    ((4.5103349685668945, 4.999229431152344, 1.1434776782989502), [4, 2]),
    pytest.param((2.547659397125244, 3.1821115016937256, 0.43543535470962524), [8, 6, 5], marks=pytest.mark.slow),
]


@pytest.mark.parametrize("fixed", [False, True])
def test_one_agent_is_todays_world(fixed):
    cfg = WorldConfig(shapes=[(8, 8, 2), (10, 10, 2.5)]) if fixed else WorldConfig()
    world, team = World(cfg, seed=3), TeamWorld(World(cfg, seed=3), 1)
    state, tstate = world.reset(batch_size=32), team.reset(batch_size=32)
    gen = torch.Generator().manual_seed(0)
    for _ in range(12):
        action = torch.randint(45, (32,), generator=gen)
        step, tstep = world.step(state, action), team.step(tstate, action[:, None])
        assert torch.equal(step.reward, tstep.reward)
        assert torch.equal(step.state.cell, tstep.state.cell[:, 0])
        assert torch.equal(step.state.covered, tstep.state.covered)
        assert torch.equal(step.terminated, tstep.terminated) and torch.equal(step.truncated, tstep.truncated)
        assert torch.equal(step.collided, tstep.collided[:, 0]) and torch.equal(step.blocked, tstep.blocked[:, 0])
        state, tstate = step.state, tstep.state


def test_same_cell_and_swap_are_refused():
    # row 0 of the grid: cells 0, 1, 2, 3
    cell = torch.tensor([[0, 2], [0, 1], [0, 1], [0, 1]])
    dest = torch.tensor([[1, 1], [1, 0], [1, 2], [1, 1]])  # same cell; swap; follow; into a staying agent
    final, bumped = resolve_moves(cell, dest)
    assert final.tolist() == [[0, 2], [0, 1], [1, 2], [0, 1]]
    assert bumped.tolist() == [[True, True], [True, True], [False, False], [True, False]]


def test_refusals_cascade():
    # 0 -> 1 follows 1 -> 2, but 2 -> 3 meets 4 -> 3: agents 2 and 3 stay, so 1 and then 0 stay too
    cell = torch.tensor([[0, 1, 2, 4]])
    dest = torch.tensor([[1, 2, 3, 3]])
    final, bumped = resolve_moves(cell, dest)
    assert final.tolist() == [[0, 1, 2, 4]]
    assert bumped.all()


def test_collision_costs_w2_and_turns_the_camera():
    world = World(WorldConfig(shapes=[(8, 8, 2)]))
    team = TeamWorld(world, 2)
    state = team.reset(start_cells=torch.tensor([[90, 92]]))  # top row, one cell between them
    right, left = 1 * 5 + 2, 5 * 5 + 3  # move 1 = +x, move 5 = -x
    step = team.step(state, torch.tensor([[right, left]]))
    assert step.state.cell.tolist() == [[90, 92]]
    assert step.collided.tolist() == [[True, True]] and step.bumped.tolist() == [[True, True]]
    assert step.state.camera.tolist() == [[2, 3]]
    seen = world.fixed_table[0, [90, 92], [2, 3]].any(0)
    c = world.config
    assert float(step.reward[0]) == pytest.approx(c.w3 * int(seen.sum()) - 2 * c.w2 - c.w1)


def test_reset_draws_distinct_free_starts_and_checks_given_ones():
    team = TeamWorld(World(seed=0), 4)
    state = team.reset(batch_size=64)
    cells = state.cell
    assert (cells[:, :, None] == cells[:, None, :]).sum((1, 2)).eq(4).all()
    assert state.object.free.gather(1, cells).all()
    with pytest.raises(ValueError, match="same cell"):
        team.reset(shapes=torch.tensor([[8.0, 8.0, 2.0]]), start_cells=torch.tensor([[90, 90, 91, 92]]))


def _check(world, shape, starts, **kw):
    plan = joint_optimum(world, shape, starts, **kw)
    steps, _ = joint_search(TeamWorld(world, len(starts)), shape, starts)
    assert plan.steps == steps
    assert plan.lower_bound <= steps
    fixed = TeamWorld(fixed_world(world, shape), len(starts))
    state = fixed.reset(start_cells=torch.tensor([starts]))
    for i, action in enumerate(plan.actions):  # the plan covers everything in exactly ``steps`` steps
        out = fixed.step(state, action[None])
        state = out.state
        assert bool(out.terminated[0]) == (i == steps - 1)
    return plan


SLOW = pytest.mark.slow


@pytest.mark.parametrize(
    ("config", "k"), [pytest.param(TINY2, 2, marks=SLOW), (TINY3, 2), pytest.param(TINY3, 3, marks=SLOW)]
)
def test_joint_optimum_matches_brute_force(config, k):
    world = World(config, seed=k)
    gen = torch.Generator().manual_seed(k)
    for _ in range(6):
        state = world.reset(batch_size=1)
        free = state.free[0].nonzero().squeeze(1)
        if free.numel() < k:
            continue
        starts = free[torch.randperm(free.numel(), generator=gen)[:k]].tolist()
        _check(world, state.shape[0], starts)


@pytest.mark.parametrize(("shape", "starts"), CROWDED)
@pytest.mark.filterwarnings("ignore:points that cannot be covered")
def test_joint_optimum_when_witnesses_collide(shape, starts):
    world = World(TINY3)
    plan = _check(world, shape, starts, tries=1)
    assert plan.method in ("witness", "search")
    assert _check(world, shape, starts, tries=0).method == "search"  # the search alone agrees


def test_one_agent_optimum_is_the_oracle():
    world = World()
    best = oracle.optimal_steps(world, torch.tensor([[8.0, 8.0, 2.0]]))[0]
    for start in (0, 9, 45):
        assert lower_bound(world, (8.0, 8.0, 2.0), [start]) == int(best[start])
    assert joint_optimum(world, (8.0, 8.0, 2.0), [45]).steps == int(best[45])


@pytest.mark.slow
def test_more_agents_never_take_longer():
    world = World()
    steps = [joint_optimum(world, (8.0, 8.0, 2.0), [0, 9, 45, 99][:k]).steps for k in (1, 2, 3, 4)]
    assert steps == sorted(steps, reverse=True)
    assert steps == [6, 3, 2, 2]


def test_greedy_team_of_one_is_the_greedy_policy():
    from deepcov.sim.policies import GreedyPolicy
    from deepcov.sim.team import TeamGreedy

    world = World(seed=5)
    team = TeamWorld(world, 1)
    state = team.reset(batch_size=16)
    assert torch.equal(TeamGreedy()(team, state)[:, 0], GreedyPolicy()(world, state.agent(world, 0)))


def test_the_joint_search_folded_chunk_by_chunk_finds_the_same_plan():
    # the layer's children folded into its new states after every chunk (as a large case does once 8M are
    # pending) keep each state's earliest child: the same optimum and the same plan as one fold per layer
    world = World(WorldConfig(n_points=4, max_steps=12))
    for shape, starts in [((8.0, 8.0, 2.0), [0, 9])]:
        team = TeamWorld(world, 2)
        whole = joint_search(team, shape, starts)
        folded = joint_search(team, shape, starts, chunk=45 * 45 * 3, merge_every=1)
        assert whole[0] == folded[0] > 0 and torch.equal(whole[1], folded[1])


def test_a_joint_search_past_its_budget_is_left_unknown_with_one_warning(monkeypatch):
    from deepcov.sim import team_oracle

    world = World(WorldConfig(n_points=4, max_steps=12))
    assert joint_search(TeamWorld(world, 2), (8.0, 8.0, 2.0), [0, 9], max_children=45 * 45)[0] == -3
    monkeypatch.setattr(team_oracle, "SEARCH_CHILDREN", 45 * 45)
    with pytest.warns(UserWarning, match=r"bell \(8.0, 8.0, 2.0\) from cells \[0, 9\].*lower bound is \d+ steps"):
        plan = joint_optimum(world, (8.0, 8.0, 2.0), [0, 9], tries=0)
    assert (plan.steps, plan.method) == (-3, "too large") and plan.lower_bound > 0


def test_the_case_that_took_the_machine_down_ends_with_one_line(monkeypatch):
    # a held-out bell whose search once grew past 24 GB before its first answer: with the budget lowered, the
    # same path ends quickly with the lower bound and one warning
    from deepcov.sim import team_oracle

    monkeypatch.setattr(team_oracle, "SEARCH_CHILDREN", 1 << 20)
    with pytest.warns(UserWarning, match=r"bell \(17.106, 9.883, 1.969\) from cells \[11, 10\].*lower bound is 10"):
        plan = joint_optimum(World(WorldConfig()), (17.106, 9.883, 1.969), [11, 10])
    assert (plan.steps, plan.lower_bound, plan.method) == (-3, 10, "too large")
