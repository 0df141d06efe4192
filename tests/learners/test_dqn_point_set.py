"""The point-set Q-network: the boundary points of ``plain`` and ``points`` read as a set, generic layers only."""

import pytest
import torch

from deepcov.learners.dqn.builders import PointSetNet, make_network
from deepcov.learners.dqn.settings import DQNSettings
from deepcov.sim.observations import get_builder, point_layout
from deepcov.sim.world import World, WorldConfig


def test_point_layout_by_hand():
    """K = 5 cameras, P = 11 points: position 0-1, camera 2-6, mask 7-17, (a, b, c) 18-20, offsets 21-42."""
    layout = point_layout(WorldConfig(), "points")
    assert layout["glob"].tolist() == [0, 1, 2, 3, 4, 5, 6, 18, 19, 20]
    assert layout["covered"].tolist() == list(range(7, 18))
    assert layout["rel"][0].tolist() == [21, 22] and layout["rel"][10].tolist() == [41, 42]
    assert "rel" not in point_layout(WorldConfig(), "plain")
    with pytest.raises(ValueError, match="per-point layout"):
        point_layout(WorldConfig(), "after")


def test_point_layout_reads_the_builders_columns():
    world = World(WorldConfig(), seed=3)
    state = world.reset(batch_size=16)
    state = world.step(state, torch.randint(0, 45, (16,), generator=torch.Generator().manual_seed(0))).state
    obs = get_builder("points")(world, state)
    layout = point_layout(world.config, "points")
    assert torch.equal(obs[:, layout["covered"]].bool(), state.covered)
    rel = (state.points - state.position[:, None]) / world.config.workspace
    assert torch.allclose(obs[:, layout["rel"].flatten()].reshape(16, -1, 2), rel)


@pytest.mark.parametrize("observation", ["plain", "points"])
def test_q_values_for_every_action(observation):
    world = World(WorldConfig(), seed=0)
    net = make_network(world, observation, "point_set", [32, 32], 8)
    assert isinstance(net, PointSetNet)
    obs = get_builder(observation)(world, world.reset(batch_size=7))
    q = net(obs)
    assert q.shape == (7, 45) and bool(q.isfinite().all())
    assert torch.allclose(net(obs[2]), q[2], atol=1e-6)  # an unbatched observation gives the same values


def test_a_covered_points_offset_does_not_matter_an_uncovered_ones_does():
    """Covered points drop out of the per-action sums: moving a covered point's offset leaves Q unchanged."""
    world = World(WorldConfig(), seed=0)
    torch.manual_seed(0)
    net = make_network(world, "points", "point_set", [32, 32], 8)
    layout = point_layout(world.config, "points")
    obs = get_builder("points")(world, world.reset(batch_size=4))
    obs[:, layout["covered"][3]] = 1.0  # point 3 covered, point 5 not
    obs[:, layout["covered"][5]] = 0.0
    moved_covered, moved_open = obs.clone(), obs.clone()
    moved_covered[:, layout["rel"][3]] += 0.3
    moved_open[:, layout["rel"][5]] += 0.3
    assert torch.allclose(net(moved_covered), net(obs), atol=1e-6)
    assert not torch.allclose(net(moved_open), net(obs), atol=1e-4)


def test_point_set_refused_for_other_observations_and_normalize():
    with pytest.raises(ValueError, match="point_set reads env.observation plain or points"):
        DQNSettings.model_validate({"env": {"observation": "after"}, "model": {"network": "point_set"}})
    with pytest.raises(ValueError, match="normalize"):
        DQNSettings.model_validate(
            {"env": {"observation": "points"}, "model": {"network": "point_set", "normalize": True}}
        )
