"""The continuous-action 3D envs: gymnasium's and Stable-Baselines3's checkers, the scaled action, TorchRL's specs."""

import warnings

import gymnasium
import numpy as np
import pytest
import torch

pytest.importorskip("manifold3d")

import deepcov  # noqa: E402
from deepcov.envs.gym_continuous import continuous_world3d  # noqa: E402
from deepcov.envs.gym_env3d import scene_world  # noqa: E402
from deepcov.sim3d.config import World3DConfig  # noqa: E402

SMALL = dict(families=["house"], seeds=2, n_points=32)


def test_gymnasium_and_sb3_checkers_pass():
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gymnasium.make(deepcov.ENV3D_CONTINUOUS_ID, **SMALL).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a checker's warning fails the test, but for SB3's advice on [N, 3] keys
        warnings.filterwarnings("ignore", message="Your observation (points|normals) has an unconventional shape")
        check_env(env, skip_render_check=True)
        sb3_check_env(env)
    assert env.action_space == gymnasium.spaces.Box(-1.0, 1.0, (6,), np.float32)


def test_the_gym_env_steps_the_world_with_the_scaled_action():
    env = gymnasium.make(deepcov.ENV3D_CONTINUOUS_ID, **SMALL).unwrapped
    obs, _ = env.reset(seed=1)
    world, state = env.world, env.state
    action = np.array([1.0, 0.0, -0.5, 0.5, 0.0, 1.0], np.float32)
    obs, reward, terminated, truncated, info = env.step(action)
    out = world.step(state, world.from_unit(torch.as_tensor(action)[None]))
    assert reward == out.reward.item() and info["new"] == out.new.item() and info["collided"] == out.collided.item()
    assert np.allclose(obs["position"], out.state.position[0].numpy())
    assert np.allclose(obs["angles"], [out.state.pan_deg.item(), out.state.tilt_deg.item()])
    for bad in (np.full(6, 1.5), np.full(6, np.nan), np.zeros(3)):
        with pytest.raises(ValueError) as err:
            env.step(bad)
        assert "\n" not in str(err.value)


def test_the_torchrl_env_passes_its_spec_check_and_resets_partly():
    from torchrl.envs.utils import check_env_specs

    from deepcov.envs.torchrl_continuous import Continuous3DTorchRLEnv

    world = continuous_world3d(scene_world(World3DConfig(n_points=32), 1, family="house"))
    env = Continuous3DTorchRLEnv(world, 4)
    env.set_seed(0)
    check_env_specs(env)
    td = env.reset()
    td["action"] = torch.zeros(4, 6)
    out = env.step(td)["next"]
    assert out["observation"].shape == (4, env.look(env.state).shape[-1])
    assert torch.equal(out["position"], env.state.position)
    mask = torch.tensor([True, False, False, True])
    env.reset(td.set("_reset", mask[:, None]))
    assert torch.equal(env.state.steps, (~mask).long())  # the masked episodes start again, the others go on
