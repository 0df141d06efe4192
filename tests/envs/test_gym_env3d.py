"""The 3D gymnasium env: checker, registration, reset options (mesh file, family, seed, start) and their
one-line errors, steps equal to World3D.step, truncation, frames."""

import warnings

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

from deepcov import ENV3D_ID
from deepcov.envs import Coverage3DEnv
from deepcov.envs.gym_env3d import scene_world
from deepcov.sim3d.config import World3DConfig
from deepcov.sim3d.families import family_mesh
from deepcov.sim3d.mesh import MeshError
from deepcov.sim3d.scene import make_scene
from deepcov.sim3d.world import Pose, World3D
from deepcov.util.settings import ConfigError

SMALL = dict(n_points=32, half_width=1.5, height=2.0)
ACTIONS = [0, 34, 12, 22, 20, 18, 36, 125, 60, 7, 90, 3, 100, 41, 41]


@pytest.fixture(scope="module")
def env():
    return Coverage3DEnv(families=["house"], seeds=2, **SMALL)


@pytest.fixture(scope="module")
def box_file(tmp_path_factory):
    trimesh = pytest.importorskip("trimesh")
    path = tmp_path_factory.mktemp("meshes") / "box.stl"
    box = trimesh.creation.box(extents=(0.8, 0.6, 0.7))
    box.apply_translation((0.1, 0.0, 0.35))
    box.export(path)
    return path


@pytest.mark.slow
def test_check_env_passes_without_warnings_through_make():
    env = gymnasium.make(ENV3D_ID, families=["house"], seeds=1, render_mode="rgb_array", **SMALL)
    assert env.spec.max_episode_steps is None and isinstance(env.unwrapped, Coverage3DEnv)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert [str(w.message) for w in caught if "gymnasium" in w.filename or "WARN" in str(w.message)] == []
    assert env.action_space.n == 126


def test_constructor_refuses_unknown_keywords_and_bad_values():
    with pytest.raises(TypeError, match="famlies"):
        Coverage3DEnv(famlies=["house"])
    with pytest.raises(ConfigError, match="n_points"):
        Coverage3DEnv(n_points=0)
    with pytest.raises(ValueError, match="render_mode"):
        Coverage3DEnv(render_mode="human")
    with pytest.raises(MeshError, match="unknown mesh family 'castle'"):
        Coverage3DEnv(families=["castle"])
    env = Coverage3DEnv(config={"n_points": 16, "max_steps": 7}, families="house")
    assert env.config.n_points == 16 and env.config.max_steps == 7 and env.families == ["house"]
    assert Coverage3DEnv(config=World3DConfig(n_points=20)).observation_space["covered"].n == 20


def test_observation_stays_in_space_and_info_reports_coverage(env):
    obs, info = env.reset(seed=0)
    assert info["family"] == "house" and info["seed"] in (0, 1) and info["fraction_covered"] == 0.0
    rng = np.random.default_rng(0)
    covered = 0
    for _ in range(25):
        assert obs in env.observation_space
        obs, reward, term, trunc, info = env.step(int(rng.integers(env.action_space.n)))
        assert set(info) >= {"collided", "new", "fraction_covered"}
        covered += info["new"]
        assert info["covered"] == covered == int(obs["covered"].sum())
        assert info["fraction_covered"] == pytest.approx(covered / obs["targets"].sum())
        np.testing.assert_allclose(obs["position"], env.centres[obs["pose"][0]].numpy())
        if term or trunc:
            break


def test_steps_match_world_step_exactly(env):
    c = env.config
    obs, _ = env.reset(options={"family": "house", "seed": 1})
    world = World3D(c, [make_scene(family_mesh("house", 1, c), c, 1)])
    state = world.reset(torch.tensor([0]), Pose(*(torch.tensor([int(v)]) for v in obs["pose"])))
    np.testing.assert_array_equal(obs["points"], world.scenes[0].points.numpy())
    for a in ACTIONS:
        obs, reward, term, trunc, info = env.step(a)
        out = world.step(state, torch.tensor([a]))
        state = out.state
        assert reward == float(out.reward[0]) and term == bool(out.terminated[0]) and trunc == bool(out.truncated[0])
        assert info["collided"] == bool(out.collided[0]) and info["new"] == int(out.new[0])
        assert obs["pose"].tolist() == [int(state.cell[0]), int(state.pan[0]), int(state.tilt[0]), int(state.zoom[0])]
        np.testing.assert_array_equal(obs["covered"].astype(bool), world.covered_mask(state)[0].numpy())
        assert info["fraction_covered"] == pytest.approx(float(world.fraction_covered(state)[0]))


def test_seed_option_draws_mesh_targets_and_start(env):
    first, info = env.reset(options={"seed": 5})
    again, info2 = Coverage3DEnv(families=["house"], **SMALL).reset(seed=123, options={"seed": 5})
    assert info == info2 and info["seed"] == 5 and info["mesh"] == "house:5"
    for key in first:
        np.testing.assert_array_equal(first[key], again[key])
    other, _ = env.reset(options={"family": "house", "seed": 6})
    assert not np.array_equal(other["points"], first["points"])
    a, _ = env.reset(seed=9)
    b, _ = env.reset(seed=9)
    assert all(np.array_equal(a[k], b[k]) for k in a)


def test_family_and_start_options(env):
    obs, info = env.reset(options={"family": "block", "seed": 0, "start": (0, 3, 1, 1)})
    assert info["family"] == "block" and info["mesh"] == "block:0"
    assert obs["pose"].tolist() == [0, 3, 1, 1] and obs["steps"] == 0
    free = scene_world(env.config, 0, family="block").free[0]
    busy = int((~free).nonzero()[0])
    with pytest.raises(ValueError, match=f"cell {busy} collides"):
        env.reset(options={"family": "block", "seed": 0, "start": (busy, 0, 0, 0)})
    with pytest.raises(ValueError, match="pan 8 is not in 0 .. 7"):
        env.reset(options={"family": "block", "seed": 0, "start": (0, 8, 0, 0)})
    with pytest.raises(ValueError, match="4 integers"):
        env.reset(options={"start": (0.5, 0, 0, 0)})


def test_mesh_file_option(env, box_file):
    obs, info = env.reset(options={"mesh": str(box_file), "seed": 0})
    assert info["mesh"] == str(box_file) and info["family"] is None and info["targets"] > 0
    p = obs["points"]
    assert (p[:, 0] >= -0.3 - 1e-5).all() and (p[:, 0] <= 0.5 + 1e-5).all() and (p[:, 2] <= 0.7 + 1e-5).all()
    assert obs in env.observation_space
    obs, reward, *_ = env.step(0)
    assert isinstance(reward, float)


@pytest.mark.parametrize(
    "options, error, match",
    [
        ({"mesh": "/nonexistent/box.obj"}, MeshError, "no such mesh file"),
        ({"family": "castle"}, MeshError, "unknown mesh family 'castle'"),
        ({"mesh": "a.obj", "family": "house"}, ValueError, "exclusive"),
        ({"shape": (1, 2, 3)}, ValueError, "unknown reset option"),
        ({"seed": -1}, ValueError, "non-negative integer"),
        ({"seed": 1.5}, ValueError, "non-negative integer"),
        ({"mesh": 3}, ValueError, "path to a mesh file"),
    ],
)
def test_bad_reset_options_give_one_line_errors(env, options, error, match):
    with pytest.raises(error, match=match) as caught:
        env.reset(options=options)
    assert "\n" not in str(caught.value)


def test_mesh_files_that_cannot_be_used(env, tmp_path):
    trimesh = pytest.importorskip("trimesh")
    big = tmp_path / "big.obj"
    trimesh.creation.box(extents=(5.0, 1.0, 1.0)).apply_translation((0, 0, 0.5)).export(big)
    with pytest.raises(MeshError, match="does not fit the workspace") as caught:
        env.reset(options={"mesh": str(big)})
    assert "\n" not in str(caught.value)
    text = tmp_path / "notes.txt"
    text.write_text("not a mesh")
    with pytest.raises(MeshError, match="not a mesh file"):
        env.reset(options={"mesh": str(text)})


def test_world_truncates_at_max_steps():
    env = gymnasium.make(ENV3D_ID, families=["house"], seeds=1, max_steps=3, **SMALL)
    env.reset(seed=0)
    flags = [env.step(0)[2:4] for _ in range(3)]  # stay: after the first view nothing new
    assert flags[:2] == [(False, False), (False, False)] and flags[2] == (False, True)


@pytest.mark.slow
def test_render_shows_the_camera_and_the_targets_seen():
    env = Coverage3DEnv(families=["house"], seeds=1, render_mode="rgb_array", **SMALL)
    env.reset(options={"family": "house", "seed": 0})
    before = env.render()
    for a in (34, 12):
        env.step(a)
    after = env.render()
    assert before.shape == after.shape == (480, 480, 3) and before.dtype == np.uint8
    assert (before != after).any()
    with pytest.warns(UserWarning, match="render_mode"):
        assert Coverage3DEnv(**SMALL).render() is None
