"""The continuous-action envs: gymnasium's and Stable-Baselines3's checkers, make_vec, TorchRL's spec check."""

import warnings

import gymnasium
import numpy as np
import pytest
import torch
from torchrl.envs.utils import check_env_specs

import deepcov
from deepcov.envs.torchrl_continuous import ContinuousTorchRLEnv
from deepcov.sim.continuous import ContinuousWorld


@pytest.mark.parametrize("observation", ["plain", "after"])
def test_gymnasium_and_sb3_checkers_pass_without_a_warning(observation):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gymnasium.make(deepcov.ENV_CONTINUOUS_ID, observation=observation).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a checker's warning fails the test
        check_env(env)
        sb3_check_env(env)
    assert env.action_space == gymnasium.spaces.Box(-1.0, 1.0, (3,), np.float32)


def test_an_action_outside_the_box_is_refused_in_one_line():
    env = gymnasium.make(deepcov.ENV_CONTINUOUS_ID)
    env.reset(seed=0)
    for bad in (np.array([1.5, 0.0, 0.0]), np.array([np.nan, 0.0, 0.0]), np.zeros(2)):
        with pytest.raises(ValueError) as err:
            env.step(bad)
        assert "\n" not in str(err.value)


def test_the_gym_env_steps_the_world_with_the_scaled_action():
    env = gymnasium.make(deepcov.ENV_CONTINUOUS_ID, shapes=[(8, 8, 2)]).unwrapped
    env.reset(seed=0, options={"start_cell": 0})
    _, reward, *_ = env.step(np.array([0.5, 1.0, -1.0], dtype=np.float32))  # (1 m, 2 m), -85 degrees
    assert env.state.position.tolist() == [[2.0, 3.0]]
    assert env.state.angle.tolist() == [-85.0]
    assert reward == pytest.approx(-1 + 2 * int(env.state.n_new[0]))


def test_make_vec_steps_a_batch_and_autoresets():
    envs = gymnasium.make_vec(deepcov.ENV_CONTINUOUS_ID, num_envs=4, max_steps=2)
    obs, _ = envs.reset(seed=1)
    assert obs.shape == (4, envs.single_observation_space.shape[0])
    assert envs.action_space.shape == (4, 3)
    for _ in range(2):
        obs, reward, terminated, truncated, _ = envs.step(np.zeros((4, 3), dtype=np.float32))
    assert (terminated | truncated).all()
    obs, reward, terminated, truncated, info = envs.step(np.zeros((4, 3), dtype=np.float32))  # the reset step
    assert (reward == 0).all() and not (terminated | truncated).any()
    with pytest.raises(ValueError, match=r"\[4, 3\]"):
        envs.step(np.zeros(4))


@pytest.mark.parametrize("observation", ["plain", "points", "after"])
def test_torchrl_env_specs(observation):
    env = ContinuousTorchRLEnv(ContinuousWorld(seed=0), 4, observation)
    check_env_specs(env, seed=2)
    assert env.action_spec.shape == (4, 3)
    assert env.action_spec.space.low.min() == -1 and env.action_spec.space.high.max() == 1


def test_torchrl_env_refuses_a_lattice_world():
    from deepcov.sim.world import World

    with pytest.raises(TypeError, match="ContinuousWorld"):
        ContinuousTorchRLEnv(World(), 2)


def test_torchrl_env_scales_its_actions():
    env = ContinuousTorchRLEnv(ContinuousWorld(seed=0), 2, "plain")
    from tensordict import TensorDict

    given = TensorDict(shape=torch.tensor([[8.0, 8.0, 2.0]] * 2), start_cell=torch.tensor([0, 99]), batch_size=[2])
    td = env.reset(given)
    td["action"] = torch.tensor([[1.0, 1.0, 0.0], [-0.25, -1.0, 1.0]])
    env.step(td)
    assert env.state.position.tolist() == [[3.0, 3.0], [18.5, 17.0]]
    assert env.state.angle.tolist() == [0.0, 85.0]
