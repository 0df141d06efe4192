"""The shipped DQNs (after, plain, points, objects): tensors and plain data only, made by the config they name."""

import sys
from pathlib import Path

import pytest
import torch

from deepcov.learners import checkpoint_config, load_run_config, policy_for_checkpoint
from deepcov.runs import shipped
from deepcov.sim.world import World

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))

import make_checkpoints  # noqa: E402


@pytest.mark.parametrize(
    "name, observation, network",
    [
        ("dqn", "after", "action_in"),
        ("dqn_first", "after", "action_in"),
        ("dqn_plain", "plain", "dueling"),
        ("dqn_points", "points", "dueling"),
        ("dqn_objects", "after_points", "action_in"),
    ],
)
def test_shipped_checkpoint_loads_weights_only_and_matches_its_config(name, observation, network):
    data = torch.load(shipped.checkpoint(name), map_location="cpu", weights_only=True)
    stored = checkpoint_config(data)
    assert stored.settings.env.observation == observation and stored.settings.model.network == network
    # the config file, as shipped, is the one the checkpoint was trained with
    assert stored.model_dump() == load_run_config(ROOT / make_checkpoints.CHECKPOINTS[name]).model_dump()
    world = World(stored.world, seed=0)
    state = world.reset(batch_size=8)
    actions = policy_for_checkpoint(data, world)(world, state)
    assert actions.shape == (8,) and bool(((actions >= 0) & (actions < world.config.n_actions)).all())
