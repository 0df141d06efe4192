"""The DQN's optional input scaling: a fixed affine map from the observation's known bounds to [-1, 1]."""

import pytest
import torch

from deepcov.learners.dqn.builders import BoundsScaling, GreedyQPolicy, make_network
from deepcov.learners.dqn.settings import DQNSettings
from deepcov.sim.observations import get_builder, observation_bounds
from deepcov.sim.world import World, WorldConfig


@pytest.mark.parametrize("observation", ["plain", "points"])
def test_scaled_inputs_lie_in_minus_one_one(observation):
    world = World(WorldConfig(), seed=0)
    net = make_network(world, observation, "dueling", [32], 16, normalize=True)
    scale = net[0]
    assert isinstance(scale, BoundsScaling) and not list(scale.parameters())
    low, high = observation_bounds(world, observation)
    assert torch.allclose(scale(low), -torch.ones_like(low)) and torch.allclose(scale(high), torch.ones_like(high))
    obs = get_builder(observation)(world, world.reset(batch_size=64))
    assert bool((scale(obs).abs() <= 1 + 1e-6).all())
    actions = GreedyQPolicy(net, observation)(world, world.reset(batch_size=5))
    assert actions.shape == (5,)
    # the scaling is buffers only: a state dict round trip restores the same network
    twin = make_network(world, observation, "dueling", [32], 16, normalize=True)
    twin.load_state_dict(net.state_dict())
    assert torch.equal(twin(obs), net(obs))


def test_normalize_refused_for_action_in():
    with pytest.raises(ValueError, match="normalize"):
        DQNSettings.model_validate({"env": {"observation": "after"}, "model": {"normalize": True}})
