"""The teammate encodings of the team's observation: "nearest" (each agent's 3 nearest teammates, relative, sorted,
with a present flag; the same length for every K) against a hand-computed case, and "ordered" (the default, the
others' positions in agent order) as it always was, so the shipped team2 acts as before."""

from __future__ import annotations

import pytest
import torch

from deepcov.sim.observations import get_builder, plain_size
from deepcov.sim.team import TeamWorld, observation_bounds, observation_size, observe
from deepcov.sim.world import World, WorldConfig


@pytest.fixture(scope="module")
def world():
    return World(WorldConfig(shapes=[[8.0, 8.0, 2.0]]), seed=0)


def test_three_agents_read_their_nearest_teammates_sorted(world):
    # a 10 x 10 grid of 2 m cells in a 20 m workspace: cells 0, 7, 20 are at (1, 1), (15, 1), (1, 5) m
    state = TeamWorld(world, 3).reset(start_cells=torch.tensor([[0, 7, 20]]))
    mates = observe(world, state, teammates="nearest")[0, :, -9:]
    expected = torch.tensor(
        [
            [0.0, 0.2, 1, 0.7, 0.0, 1, 0, 0, 0],  # agent 0: agent 2 is 0.2 away, agent 1 0.7; no third
            [-0.7, 0.0, 1, -0.7, 0.2, 1, 0, 0, 0],  # agent 1: agent 0 (0.70), then agent 2 (0.73)
            [0.0, -0.2, 1, 0.7, -0.2, 1, 0, 0, 0],  # agent 2: agent 0, then agent 1
        ],
        dtype=world.dtype,
    )
    torch.testing.assert_close(mates, expected)


def test_the_length_does_not_depend_on_k_and_one_agent_has_no_teammates(world):
    single = plain_size(world.config)
    for k in (1, 2, 3, 5):
        state = TeamWorld(world, k).reset(batch_size=4)
        obs = observe(world, state, teammates="nearest")
        assert obs.shape == (4, k, single + 9) == (4, k, observation_size(world, k, "plain", "nearest"))
        present = obs[..., -9:].view(4, k, 3, 3)[..., 2]
        assert (present.sum(-1) == min(k - 1, 3)).all()  # five agents: the nearest three only
    one = observe(world, TeamWorld(world, 1).reset(batch_size=4), teammates="nearest")
    assert (one[..., -9:] == 0).all()
    low, high = observation_bounds(world, 4, "nearest")
    assert low.shape == high.shape == (single + 9,) and low[-9:].tolist() == [-1, -1, 0] * 3


def test_the_ordered_encoding_is_the_others_positions_in_agent_order(world):
    state = TeamWorld(world, 3).reset(start_cells=torch.tensor([[0, 7, 20]]))
    build = get_builder("after")
    obs = observe(world, state, build)
    pos = torch.tensor([[1.0, 1.0], [15.0, 1.0], [1.0, 5.0]], dtype=world.dtype) / 20
    for j in range(3):
        others = torch.cat([pos[i] for i in range(3) if i != j])
        torch.testing.assert_close(obs[0, j], torch.cat([build(world, state.agent(world, j))[0], others]))
    assert obs.shape[-1] == observation_size(world, 3, "after") == observation_size(world, 3, "after", "ordered")


def test_the_shipped_team2_reads_the_ordered_encoding_as_before():
    """team2 (trained before the encodings had a name) loads as "ordered" and its Q is its network's on the others'
    positions in agent order, built here by hand."""
    from deepcov.learners import checkpoint_config, policy_for_checkpoint
    from deepcov.runs import shipped
    from deepcov.runs.checkpoints import load_checkpoint

    data = load_checkpoint(shipped.checkpoint("team2"))
    config = checkpoint_config(data)
    assert config.settings.env.teammates == "ordered" and config.settings.env.team_sizes is None
    world = World(config.world.model_copy(update={"shapes": [[8.0, 8.0, 2.0]]}), seed=0)
    policy = policy_for_checkpoint(data, world)
    assert policy.plays(2) and not policy.plays(1) and not policy.plays(3)
    state = TeamWorld(world, 2).reset(start_cells=torch.tensor([[0, 7], [20, 0]]))
    build = get_builder("after")
    pos = world.cell_centres[state.cell] / 20
    by_hand = torch.stack(
        [torch.cat([build(world, state.agent(world, j)), pos[:, 1 - j].to(world.dtype)], -1) for j in range(2)], 1
    )
    with torch.no_grad():
        torch.testing.assert_close(policy.q_values(TeamWorld(world, 2), state), policy.net(by_hand))
