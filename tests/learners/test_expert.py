"""deepcov.learners.dqn.expert: the oracle's Q* of visited states, its labelled episodes, DQfD's large-margin loss."""

import pytest
import torch

from deepcov.learners.dqn import expert
from deepcov.sim.config import WorldConfig
from deepcov.sim.oracle import case_optimal_steps, optimal_q_values
from deepcov.sim.world import World


@pytest.mark.slow
def test_state_q_values_match_the_oracle_q_star():
    world = World(WorldConfig(), seed=3)
    shapes = world.sample_shapes(2)
    tables = expert.OracleTables(world, shapes)
    for i in range(2):
        ref = optimal_q_values(world, shapes[i], gamma=1.0)  # [C, M, A]
        cells, masks, _ = ref.shape
        cell = torch.arange(cells).repeat_interleave(masks)
        mask = torch.arange(masks).repeat(cells)
        q = expert.state_q_values(world, tables, torch.full((cells * masks,), i), cell, mask).double()
        goal = (torch.arange(masks) & tables.targets[i]) == tables.targets[i]  # terminal: optimal_q_values says 0
        keep = torch.isfinite(ref) & ~goal[None, :, None]
        assert keep.sum() > 1_000_000
        torch.testing.assert_close(q.reshape(ref.shape)[keep], ref[keep], rtol=0, atol=0)


def test_oracle_episodes_take_the_fewest_steps():
    """Greedy on the labels (net None, no random actions) covers each case in exactly the oracle's fewest steps."""
    world, twin = World(WorldConfig(), seed=5), World(WorldConfig(), seed=5)
    tables = expert.OracleTables(world, world.sample_shapes(3))
    assert torch.equal(twin.sample_shapes(3), tables.shapes)  # the twin's generator where play starts drawing
    obs, q = expert.play(world, tables, None, "plain", 16, 0.0, 100, torch.Generator().manual_seed(0))
    obj = torch.randint(0, 3, (16,), generator=torch.Generator().manual_seed(0))  # play's draws, replayed
    start = twin.reset(shapes=tables.shapes[obj]).cell
    fewest = case_optimal_steps(twin, tables.shapes[obj], start)
    assert (fewest > 0).sum() >= 12
    steps = torch.where(fewest > 0, fewest, 100)  # a start walled in a pocket plays until the time limit
    assert len(obs) == len(q) == int(steps.sum())  # one labelled state per step taken
    assert obs.shape[1] == 2 + world.config.n_cameras + world.config.n_points + 3


def test_demonstrations_label_the_optimal_actions():
    world = World(WorldConfig(), seed=7)
    demos = expert.Demonstrations(world, "points", 5, torch.Generator().manual_seed(1), chunk=2)
    assert [len(t.shapes) for t in demos.tables] == [2, 2, 1]
    n = demos.demonstrate(2, 0.2, 40)
    obs, optimal = demos.states()
    assert len(obs) == len(optimal) == n >= 10  # at least every episode's first state
    assert optimal.shape[1] == world.config.n_actions and optimal.any(1).all()
    # the first chunk's states: their labels are Q*'s argmax set, recomputed here from a twin world
    twin = World(WorldConfig(), seed=7)
    tables = expert.OracleTables(twin, twin.sample_shapes(2))
    twin.sample_shapes(3)  # the other chunks' objects
    x, q = expert.play(twin, tables, None, "points", 4, 0.2, 40, torch.Generator().manual_seed(1))
    assert torch.equal(obs[: len(x)], x) and torch.equal(optimal[: len(x)], q == q.amax(1, keepdim=True))


def test_a_learner_plays_on_the_chunks_in_turn_and_its_states_are_kept():
    world = World(WorldConfig(), seed=2)
    demos = expert.Demonstrations(world, "plain", 3, torch.Generator().manual_seed(0), chunk=2)
    n = demos.demonstrate(1, 0.0, 40)
    net = torch.nn.Linear(21, 45)  # an untrained network: its episodes run to the horizon
    added = demos.play_learner(net, 1, 0.0, 5) + demos.play_learner(net, 1, 0.0, 5)
    assert demos.learner_plays == 2 and added == 5 * (2 + 1)  # chunk 0 (2 objects), then chunk 1 (1)
    state = demos.state_dict()
    assert len(state["obs"]) == added and len(demos.states()[0]) == n + added
    assert len(demos.state_dict(states=False)["obs"]) == 0  # the generators only
    # a copy rebuilt from the seed and loaded with the state holds the same states and continues alike
    twin = expert.Demonstrations(World(WorldConfig(), seed=2), "plain", 3, torch.Generator().manual_seed(0), chunk=2)
    twin.demonstrate(1, 0.0, 40)
    twin.load_state_dict(state)
    assert all(torch.equal(a, b) for a, b in zip(twin.states(), demos.states(), strict=True))
    demos.play_learner(net, 1, 0.2, 5)
    twin.play_learner(net, 1, 0.2, 5)
    assert all(torch.equal(a, b) for a, b in zip(twin.states(), demos.states(), strict=True))


def test_the_learners_states_beyond_the_cap_go_oldest_first():
    world = World(WorldConfig(), seed=2)
    demos = expert.Demonstrations(world, "plain", 2, torch.Generator().manual_seed(0), max_learner_states=12)
    n = demos.demonstrate(1, 0.0, 40)
    oracle_obs = demos.states()[0].clone()
    net = torch.nn.Linear(21, 45)
    assert demos.play_learner(net, 1, 0.0, 5) == 10  # 2 objects, 5 steps each: under the cap
    first = demos.states()[0][n:].clone()
    assert demos.play_learner(net, 1, 0.5, 5) == 10
    obs, optimal = demos.states()
    assert len(obs) == len(optimal) == n + 12
    assert torch.equal(obs[:n], oracle_obs)  # the oracle's states always stay
    assert torch.equal(obs[n : n + 2], first[8:])  # the first play's last 2 states, then the second play's 10


def test_margin_loss_by_hand():
    optimal = torch.tensor([[False, True, True, False]])
    # the best optimal action (2.0) beats every other one by at least the margin: no loss
    assert expert.margin_loss(torch.tensor([[1.0, 1.5, 2.0, 0.5]]), optimal, 0.5).item() == 0.0
    # action 0 is 0.25 below the best optimal one; it must be 0.5 below: loss 0.25
    assert expert.margin_loss(torch.tensor([[1.75, 1.5, 2.0, 0.5]]), optimal, 0.5).item() == pytest.approx(0.25)
    # a non-optimal action valued highest: loss = its lead + the margin
    assert expert.margin_loss(torch.tensor([[3.0, 1.0, 2.0, 0.0]]), optimal, 0.5).item() == pytest.approx(1.5)
    # a mean over states, with its gradient on the offending actions only
    q = torch.tensor([[1.75, 1.5, 2.0, 0.5], [1.0, 1.5, 2.0, 0.5]], requires_grad=True)
    expert.margin_loss(q, optimal.expand(2, -1), 0.5).backward()
    assert q.grad.tolist() == [[0.5, 0.0, -0.5, 0.0], [0.0, 0.0, 0.0, 0.0]]
