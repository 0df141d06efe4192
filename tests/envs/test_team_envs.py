"""The team's environments: PettingZoo's parallel API test, TorchRL's spec check, a partial reset, and
TorchRL's multi-agent value-decomposition loss (QMixerLoss) on the env's keys."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from deepcov.envs.torchrl_team import CoverageTeamTorchRLEnv
from deepcov.sim.team import TeamWorld, observe
from deepcov.sim.world import World


@pytest.mark.parametrize("k", [1, 3])
def test_pettingzoo_parallel_api(k):
    pytest.importorskip("pettingzoo")
    from pettingzoo.test import parallel_api_test

    from deepcov.envs.pettingzoo_env import CoverageParallelEnv

    parallel_api_test(CoverageParallelEnv(n_agents=k), num_cycles=120)


def test_pettingzoo_given_starts_and_shared_reward():
    pytest.importorskip("pettingzoo")
    from deepcov.envs.pettingzoo_env import CoverageParallelEnv

    env = CoverageParallelEnv(n_agents=2, shapes=[(8, 8, 2)])
    obs, infos = env.reset(options={"shape": (8, 8, 2), "start_cells": [90, 92]})
    assert infos["agent_0"]["cells"].tolist() == [90, 92]
    _, rewards, _, _, infos = env.step({"agent_0": 1 * 5 + 2, "agent_1": 5 * 5 + 2})  # both into cell 91
    assert infos["agent_0"]["collided"] and infos["agent_1"]["collided"]
    assert rewards["agent_0"] == rewards["agent_1"] < -200


@pytest.mark.parametrize("k", [1, 2, 4])
def test_torchrl_team_specs(k):
    from torchrl.envs.utils import check_env_specs

    env = CoverageTeamTorchRLEnv(World(seed=0), n_agents=k, num_envs=3)
    check_env_specs(env)
    assert env.action_keys == [("agents", "action")] and env.reward_keys == [("agents", "reward")]
    roll = env.rollout(5)
    assert roll["next", "agents", "reward"].shape == (3, 5, k, 1)


def test_torchrl_team_partial_reset():
    world = World(seed=1)
    env = CoverageTeamTorchRLEnv(world, n_agents=2, num_envs=4)
    td = env.reset()
    td["agents", "action"] = torch.zeros(4, 2, dtype=torch.long)
    env.step(td)
    before = env.state.cell.clone()
    mask = torch.tensor([True, False, True, False])[:, None]
    out = env.reset(TensorDict(_reset=mask, batch_size=[4]))
    assert torch.equal(env.state.cell[1], before[1]) and torch.equal(env.state.t, torch.tensor([0, 1, 0, 1]))
    assert torch.equal(out["agents", "observation"][[0, 2]], observe(world, env.state)[[0, 2]])


def test_qmixer_loss_runs_on_the_team_env():
    from tensordict.nn import TensorDictModule, TensorDictSequential
    from torchrl.data import Categorical
    from torchrl.modules import QMixer, QValueModule
    from torchrl.modules.models.multiagent import MultiAgentMLP
    from torchrl.objectives import QMixerLoss

    k, world = 2, World(seed=2)
    env = CoverageTeamTorchRLEnv(world, n_agents=k, num_envs=4)
    d, a = env.observation_spec["agents", "observation"].shape[-1], world.config.n_actions
    net = MultiAgentMLP(d, a, n_agents=k, centralized=False, share_params=True, depth=1, num_cells=32)
    qnet = TensorDictSequential(
        TensorDictModule(net, in_keys=[("agents", "observation")], out_keys=[("agents", "action_value")]),
        QValueModule(
            action_value_key=("agents", "action_value"),
            out_keys=[("agents", "action"), ("agents", "action_value"), ("agents", "chosen_action_value")],
            spec=Categorical(a),
            action_space="categorical",
        ),
    )
    mixer = TensorDictModule(
        QMixer(state_shape=(k * d,), mixing_embed_dim=8, n_agents=k, device="cpu"),
        in_keys=[("agents", "chosen_action_value"), "state"],
        out_keys=["chosen_action_value"],
    )
    roll = env.rollout(6, policy=qnet).reshape(-1)
    roll["next", "reward"] = roll["next", "agents", "reward"].mean(-2)  # QMixerLoss reads one team reward
    loss = QMixerLoss(qnet, mixer, action_space="categorical", delay_value=True)
    value = loss(roll)["loss"]
    value.backward()
    assert torch.isfinite(value)


def test_team_world_masked_reset_keeps_other_entries():
    team = TeamWorld(World(seed=3), 3)
    state = team.reset(batch_size=5)
    new = team.reset_where(state, torch.tensor([False, True, False, False, True]))
    assert torch.equal(new.cell[[0, 2, 3]], state.cell[[0, 2, 3]])
    assert torch.equal(new.object.shape[[0, 2, 3]], state.object.shape[[0, 2, 3]])
