"""The auxiliary loss: a second head on the dueling trunk predicts the points each action newly covers."""

import pytest
import torch
from test_dqn import tiny
from torchrl.envs.utils import check_env_specs

from deepcov.envs.torchrl_env import CoverageTorchRLEnv
from deepcov.figures.render import read_scalars
from deepcov.learners import dqn, policy_for_checkpoint
from deepcov.learners.dqn.builders import make_network, predict_gain
from deepcov.learners.dqn.settings import DQNSettings
from deepcov.runs.checkpoints import load_checkpoint
from deepcov.runs.rundir import RunDir
from deepcov.sim.observations import lookahead
from deepcov.sim.world import World, WorldConfig


def test_env_gain_counts_what_each_action_newly_covers():
    """Against stepping every action: the count of points covered after it and not before."""
    world = World(WorldConfig(), seed=5)
    env = CoverageTorchRLEnv(world, 6, "plain", gain=True)
    td = env.reset()
    td = env.step(td.set("action", torch.randint(0, 45, (6,), generator=torch.Generator().manual_seed(1))))["next"]
    state = env.state
    step = lookahead(world, state)  # entry b * 45 + a: action a of env b
    newly = (step.state.covered.reshape(6, 45, -1) & ~state.covered[:, None]).sum(-1).float()
    assert torch.equal(td["gain"], newly)
    assert bool((newly > 0).any()) and "gain" not in CoverageTorchRLEnv(world, 6, "plain").reset().keys()
    check_env_specs(CoverageTorchRLEnv(world, 4, "points", gain=True))  # the extra key is in the specs


@pytest.mark.parametrize("normalize", [False, True])
def test_gain_head_reads_the_trunk(normalize):
    world = World(WorldConfig(), seed=0)
    net = make_network(world, "plain", "dueling", [32], 8, normalize=normalize, gain_head=True)
    obs = torch.rand(4, 21)
    assert predict_gain(net, obs).shape == (4, 45) and net(obs).shape == (4, 45)
    plain = make_network(world, "plain", "dueling", [32], 8, normalize=normalize)
    assert not any("gain" in name for name in plain.state_dict())


def test_aux_gain_refused_without_a_dueling_trunk():
    with pytest.raises(ValueError, match="aux_gain_weight needs model.network dueling"):
        DQNSettings.model_validate({"env": {"observation": "after"}, "loss": {"aux_gain_weight": 1.0}})


@pytest.mark.slow
def test_training_with_the_auxiliary_loss_logs_it_and_loads(tmp_path):
    run = RunDir(tmp_path / "run")
    config = tiny(
        env={"observation": "points", "num_envs": 8},
        model={"hidden": [32], "network": "dueling", "normalize": True},
        loss={"aux_gain_weight": 1.0},
        collector={"total_frames": 1024, "init_random_frames": 128},
        logger={"val_every_frames": 1024, "val_cases": 4, "checkpoint_every_frames": 1024, "log_every_frames": 256},
    )
    dqn.train(config, run)
    steps, values = read_scalars(run.root)["losses/aux_gain_loss"]
    assert len(steps) >= 2 and all(v >= 0 for v in values)
    data = load_checkpoint(run.final_checkpoint)
    assert any(name.endswith("gain.weight") for name in data["model"])
    world = World(config.world, seed=0)
    actions = policy_for_checkpoint(data, world)(world, world.reset(batch_size=3))
    assert actions.shape == (3,)
