"""The 3D TorchRL adapter: specs, partial resets, auto-reset rollouts, fixed scenes and starts, steps equal
to World3D.step."""

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs

from deepcov.envs.gym_env3d import scene_world
from deepcov.envs.torchrl_env3d import Coverage3DTorchRLEnv
from deepcov.sim3d.config import World3DConfig
from deepcov.sim3d.world import Pose, World3D

CONFIG = World3DConfig(n_points=32, half_width=1.5, height=2.0, max_steps=5)


@pytest.fixture(scope="module")
def world():
    scenes = [scene_world(CONFIG, s, family="house").scenes[0] for s in (0, 1)]
    return World3D(CONFIG, scenes, seed=0)


def test_check_env_specs(world):
    env = Coverage3DTorchRLEnv(world, 4)
    check_env_specs(env, seed=1)
    assert env.action_spec.space.n == 126
    assert env.observation_spec["points"].shape == (4, 32, 3)


def test_rollout_auto_resets_at_truncation(world):
    env = Coverage3DTorchRLEnv(world, 3)
    env.set_seed(3)
    r = env.rollout(12, break_when_any_done=False)
    assert r.shape == (3, 12)
    steps = r["next", "steps"].squeeze(-1)
    assert (steps <= 5).all() and r["next", "done"].squeeze(-1)[:, 4].all()
    assert (r["steps"].squeeze(-1)[:, 5] == 0).all()


def test_partial_reset_redraws_only_masked_entries(world):
    env = Coverage3DTorchRLEnv(world, 4)
    td = env.reset()
    td = env.step(td.set("action", torch.full((4,), 34)))["next"]
    before = env.state
    mask = torch.tensor([True, False, True, False])
    out = env.reset(td.set("_reset", mask[:, None]))
    assert env.state.steps.tolist() == [0, 1, 0, 1]
    assert torch.equal(env.state.cell[~mask], before.cell[~mask])
    assert torch.equal(env.state.covered[~mask], before.covered[~mask])
    assert not env.state.covered[mask].any() and not out["done"].any()
    assert torch.equal(out["covered"][~mask], td["covered"][~mask])


def test_fixed_scenes_and_starts_step_as_the_world(world):
    env = Coverage3DTorchRLEnv(world, 2)
    start = torch.tensor([[80, 5, 2, 0], [43, 0, 1, 1]])
    scene = torch.tensor([1, 0])
    td = env.reset(TensorDict(scene=scene, start=start, batch_size=[2]))
    assert torch.equal(td["pose"], start)
    state = world.reset(scene, Pose(*start.unbind(-1)))
    for a in ([0, 0], [34, 125], [12, 60], [36, 7], [125, 90]):
        action = torch.tensor(a)
        td = env.step(td.set("action", action))["next"]
        out = world.step(state, action)
        state = out.state
        assert torch.equal(td["reward"][:, 0], out.reward.float())
        assert torch.equal(td["covered"], world.covered_mask(state))
        assert torch.equal(td["pose"], torch.stack([state.cell, state.pan, state.tilt, state.zoom], -1))
        assert torch.equal(td["done"][:, 0], out.done)
    with pytest.raises(ValueError, match="scene must lie in 0 .. 1"):
        env.reset(TensorDict(scene=torch.tensor([0, 2]), batch_size=[2]))
