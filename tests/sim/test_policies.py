"""Baseline policies and the batched episode runner (world.md §4, §7)."""

from __future__ import annotations

import math

import pytest
import torch

from deepcov.sim import oracle
from deepcov.sim.config import WorldConfig
from deepcov.sim.policies import GreedyPolicy, random_policy, rollout
from deepcov.sim.world import World

SHAPES = torch.tensor([(8.0, 8.0, 2.0), (10.0, 10.0, 2.5), (5.0, 6.0, 1.4), (14.0, 15.0, 1.0)])


def _starts(world, shapes, per_shape=8, seed=0):
    """A batch with ``per_shape`` random free start cells for each shape."""
    shapes = shapes.repeat_interleave(per_shape, 0)
    world.seed(seed)
    return world.reset(shapes=shapes)


def test_random_policy_is_uniform_and_reproducible():
    world = World()
    state = world.reset(batch_size=4000)
    a = random_policy(torch.Generator().manual_seed(3))(world, state)
    b = random_policy(torch.Generator().manual_seed(3))(world, state)
    assert a.dtype == torch.long and a.shape == (4000,)
    assert torch.equal(a, b)
    counts = torch.bincount(a, minlength=45)
    assert counts.numel() == 45 and counts.min() > 40  # ~89 each


def test_greedy_takes_the_best_covering_action():
    """From a fresh state of a fixed object the first action covers as many points as any action can."""
    world = World(WorldConfig(shapes=[(8.0, 8.0, 2.0)]), seed=0)
    state = world.reset(batch_size=88 * 2)
    action = GreedyPolicy()(world, state)
    nxt = world.next_cells(world.fixed_objects["free"])[0]  # [C, 9]
    seen = world.fixed_table[0].sum(-1)  # [C, K] points seen from each view
    best = seen[nxt[state.cell]].amax(dim=(1, 2))  # [B]
    got = world.step(state, action).state.covered.sum(-1)
    assert torch.equal(got, best)
    nothing = best == 0  # far corners: nothing in view from any neighbour, so the agent moves
    assert nothing.any() and (action[nothing] // world.config.n_cameras > 0).all()


def test_greedy_heads_for_the_nearest_uncovered_point():
    """Nothing left to see from here: the move brings the agent closer to the missing point."""
    world = World()
    shape = torch.tensor([[8.0, 8.0, 2.0]])
    state = world.reset(shapes=shape, start_cell=torch.tensor([9]))  # bottom right corner
    covered = torch.ones(1, 11, dtype=torch.bool)
    covered[0, 0] = False  # the leftmost point, far away
    state = state.replace(covered=covered)
    action = GreedyPolicy()(world, state)
    out = world.step(state, action)
    assert out.state.covered.sum() == 10  # nothing covered
    move, camera = divmod(int(action), world.config.n_cameras)
    assert move == 5  # heading 180 degrees, straight at the point on the left
    assert camera == 4  # 85 degrees faces -x
    point = state.points[0, 0]
    before = torch.linalg.vector_norm(state.position[0] - point)
    after = torch.linalg.vector_norm(out.state.position[0] - point)
    assert after < before - 1.9


@pytest.mark.parametrize("kinematics", ["grid", "continuous"])
def test_greedy_never_collides_and_beats_random(kinematics):
    world = World(WorldConfig(kinematics=kinematics))
    state = _starts(world, SHAPES)
    greedy = rollout(world, GreedyPolicy(), state)
    rand = rollout(world, random_policy(torch.Generator().manual_seed(0)), state)
    assert (greedy["collisions"] == 0).all()
    assert greedy["steps"].float().mean() < 0.5 * rand["steps"].float().mean()
    assert greedy["success"].float().mean() > rand["success"].float().mean()


def test_greedy_on_the_paper_object_from_every_start():
    """(8, 8, 2), fixed-object table: every start succeeds without collision, at most 2x the optimum on average."""
    world = World(WorldConfig(shapes=[(8.0, 8.0, 2.0)]))
    free = world.fixed_objects["free"][0]
    starts = free.nonzero().squeeze(1)
    state = world.reset(batch_size=starts.numel(), start_cell=starts)
    result = rollout(world, GreedyPolicy(), state)
    optimum = oracle.optimal_steps(world, world.fixed_shapes)[0, starts]
    assert result["success"].all() and (result["collisions"] == 0).all()
    assert (result["steps"] >= optimum).all()
    assert result["steps"].float().mean() < 2 * optimum.float().mean()


@pytest.mark.parametrize("kinematics", ["grid", "continuous"])
def test_greedy_batch_of_one_equals_batch_of_many(kinematics):
    world = World(WorldConfig(kinematics=kinematics))
    state = _starts(world, SHAPES, per_shape=3)
    # Mid-episode states: a few greedy steps first.
    for _ in range(2):
        state = world.step(state, GreedyPolicy()(world, state)).state
    many = GreedyPolicy()(world, state)
    chunked = GreedyPolicy(chunk=5)(world, state)
    ones = torch.cat([GreedyPolicy()(world, state.index(torch.tensor([i]))) for i in range(state.batch_size)])
    assert torch.equal(many, ones)
    assert torch.equal(many, chunked)


def test_rollout_reports_episodes():
    world = World()
    state = _starts(world, SHAPES, per_shape=4)
    result = rollout(world, random_policy(torch.Generator().manual_seed(1)), state)
    assert set(result) == {"steps", "success", "collisions", "covered", "return"}
    assert all(v.shape == (16,) for v in result.values())
    limit = world.config.max_steps
    assert ((result["steps"] == limit) | result["success"]).all()
    assert torch.equal(result["success"], result["covered"] == 11)
    # Return = -w1 steps - w2 collisions + w3 covered points (world.md §7).
    c = world.config
    expected = -c.w1 * result["steps"] - c.w2 * result["collisions"] + c.w3 * result["covered"]
    assert torch.allclose(result["return"], expected.to(result["return"].dtype))


def test_rollout_of_the_optimal_plan_matches_the_oracle():
    world = World()
    shape = (10.0, 10.0, 2.5)
    steps = oracle.optimal_steps(world, torch.tensor([shape]))[0]
    start = int(steps.argmax())
    plan = oracle.optimal_plan(world, shape, start)

    def replay(world, state):
        return torch.full((state.batch_size,), plan[int(state.t[0])], dtype=torch.long)

    state = world.reset(shapes=torch.tensor([shape]), start_cell=torch.tensor([start]))
    result = rollout(world, replay, state)
    assert result["success"].item() and result["steps"].item() == steps[start].item()
    assert result["return"].item() == pytest.approx(-len(plan) + 2 * 11)
    assert not math.isnan(result["return"].item())


def test_policies_run_on_every_device(device):
    world = World(WorldConfig(shapes=[(8.0, 8.0, 2.0)]), device=device, seed=0)
    state = world.reset(batch_size=32)
    greedy = rollout(world, GreedyPolicy(), state)
    assert greedy["steps"].device.type == device
    assert greedy["success"].all() and (greedy["collisions"] == 0).all()
    gen = torch.Generator(device=device).manual_seed(0)
    assert random_policy(gen)(world, state).device.type == device
