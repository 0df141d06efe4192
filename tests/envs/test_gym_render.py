"""The gymnasium env as other people's trainers meet it: registration, observations, frames, video."""

import subprocess
import sys
import warnings

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

from deepcov import ENV_ID
from deepcov.envs import CoverageEnv, CoverageVectorEnv
from deepcov.sim import observations
from deepcov.sim.config import WorldConfig
from deepcov.sim.observations import get_builder, observation_bounds
from deepcov.sim.world import World

PAPER = (8.0, 8.0, 2.0)


@pytest.mark.slow
def test_import_deepcov_registers_the_env_without_torchrl():
    code = (
        "import sys, gymnasium, deepcov; "
        "assert 'torchrl' not in sys.modules and 'torch' not in sys.modules, 'registration imported torch'; "
        f"env = gymnasium.make('{ENV_ID}', observation='points'); "
        "print(env.observation_space.shape)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "(43,)"


@pytest.mark.slow
@pytest.mark.parametrize("observation", ["plain", "points", "rich", "after"])
def test_check_env_passes_for_every_observation(observation):
    env = gymnasium.make(ENV_ID, observation=observation, render_mode="rgb_array")
    assert isinstance(env.observation_space, gymnasium.spaces.Box) and env.observation_space.dtype == np.float32
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert [str(w.message) for w in caught if "gymnasium" in w.filename or "WARN" in str(w.message)] == []
    obs, info = env.reset(seed=1)
    for _ in range(30):
        assert obs in env.observation_space and isinstance(info["tabular_state"], int)
        obs, _, term, trunc, info = env.step(env.action_space.sample())
        if term or trunc:
            obs, info = env.reset()


def test_points_observation_is_plain_plus_relative_points():
    world = World(WorldConfig())
    state = world.reset(shapes=torch.tensor([PAPER]), start_cell=torch.tensor([54]))
    obs = get_builder("points")(world, state)[0]
    plain = observations.plain(world, state)[0]
    assert obs.shape == (21 + 22,) and torch.equal(obs[:21], plain)
    rel = obs[21:].reshape(11, 2) * 20 + state.position[0]
    torch.testing.assert_close(rel, state.points[0])
    assert float(rel[5, 0]) == pytest.approx(8.0) and float(rel[5, 1]) == pytest.approx(8.0)  # the peak (b, a)
    low, high = observation_bounds(world, "points")
    assert bool(((obs >= low) & (obs <= high)).all())


@pytest.mark.slow
def test_render_frame_shows_the_scene():
    env = CoverageEnv(render_mode="rgb_array")
    env.reset(options={"shape": PAPER, "start_cell": 54})
    before = env.render()
    env.step(0 * 5 + 2)  # camera facing down covers p5..p8
    after = env.render()
    assert before.shape == after.shape and before.ndim == 3 and before.shape[2] == 3 and before.dtype == np.uint8
    assert before.shape[0] >= 300
    assert (before != after).any()  # the FOV and the covered points appear
    with pytest.warns(UserWarning, match="render_mode"):
        assert CoverageEnv().render() is None  # no render mode: a warning, no frame


@pytest.mark.slow
def test_record_video_writes_an_episode(tmp_path):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(
        gymnasium.make(ENV_ID, render_mode="rgb_array", shapes=[PAPER], max_steps=4),
        str(tmp_path / "videos"),
        episode_trigger=lambda k: True,
        disable_logger=True,
    )
    env.reset(seed=0)
    done = False
    while not done:
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        done = term or trunc
    env.close()
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000


def test_vector_env_takes_the_observation_and_reports_tabular_state():
    vec = CoverageVectorEnv(3, observation="points", shapes=[PAPER])
    obs, info = vec.reset(seed=0)
    assert obs.shape == (3, 43) and obs in vec.observation_space
    obs, _, _, _, info = vec.step(np.zeros(3, dtype=np.int64))
    assert info["tabular_state"].shape == (3,) and info["_tabular_state"].all()


@pytest.mark.parametrize("network", ["mlp", "dueling"])
def test_dqn_networks_read_the_points_observation(network):
    from deepcov.learners.dqn.builders import GreedyQPolicy, make_network

    world = World(WorldConfig(), seed=0)
    net = make_network(world, "points", network, [32], 16)
    actions = GreedyQPolicy(net, "points")(world, world.reset(batch_size=5))
    assert actions.shape == (5,) and bool(((actions >= 0) & (actions < 45)).all())
    with pytest.raises(ValueError, match="per-action features"):
        make_network(world, "points", "action_in", [32], 16)
