"""The gymnasium adapters: checker, registration, hand cases, vector = singles, autoreset, seeding."""

import warnings

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode, SyncVectorEnv

from deepcov.envs import ENV_ID, CoverageEnv, CoverageVectorEnv
from deepcov.sim import observations
from deepcov.sim.config import WorldConfig
from deepcov.sim.world import World
from deepcov.util.settings import ConfigError

PAPER = (8.0, 8.0, 2.0)


@pytest.mark.parametrize(
    "kw",
    [
        {},
        {"shapes": [PAPER]},
        {"shapes": [(19.5, 4.0, 0.8), (3.0, 10.0, 5.0)]},  # outside the random ranges
        {"kinematics": "continuous"},
    ],
    ids=["random", "fixed", "fixed-out-of-range", "continuous"],
)
def test_check_env_passes_without_warnings(kw):
    env = gymnasium.make(ENV_ID, **kw).unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    assert [str(w.message) for w in caught if "gymnasium" in w.filename or "WARN" in str(w.message)] == []


def test_observations_stay_in_declared_space():
    env = CoverageEnv(shapes=[(19.5, 4.0, 0.8), PAPER])
    space = env.observation_space
    obs, _ = env.reset(seed=0)
    for _ in range(300):
        assert obs in space
        obs, _, term, trunc, _ = env.step(int(env.action_space.sample()))
        if term or trunc:
            obs, _ = env.reset()
    low, high = space.low[18:21], space.high[18:21]
    np.testing.assert_allclose(low, [0.0, -0.1, -0.2 / 3], rtol=1e-6)  # b = 4, c = 0.8
    np.testing.assert_allclose(high, [18.5 / 17, 1.0, 1.0], rtol=1e-6)  # a = 19.5


def test_make_registers_without_time_limit_and_world_truncates():
    env = gymnasium.make(ENV_ID, shapes=[PAPER], max_steps=3)
    assert isinstance(env.unwrapped, CoverageEnv)
    assert env.spec.max_episode_steps is None
    wrapper, names = env, []
    while wrapper is not wrapper.unwrapped:
        names.append(type(wrapper).__name__)
        wrapper = wrapper.env
    assert "TimeLimit" not in names
    env.reset(seed=0, options={"start_cell": 99})
    flags = [env.step(0)[2:4] for _ in range(3)]  # stay, camera facing +x: sees nothing
    assert flags == [(False, False), (False, False), (False, True)]
    vec = gymnasium.make_vec(ENV_ID, num_envs=3, shapes=[PAPER])
    assert isinstance(vec.unwrapped, CoverageVectorEnv) and vec.num_envs == 3


def test_make_rejects_bad_config_and_render_mode():
    with pytest.raises(ConfigError, match="kinematics"):
        CoverageEnv(kinematics="teleport")
    with pytest.raises(ValueError, match="render_mode"):
        CoverageEnv(render_mode="human")
    with pytest.raises(ValueError, match="unknown observation"):
        CoverageEnv(observation="pixels")


# ---------------------------------------------------------------- hand cases on (8, 8, 2)
# Points p5..p8 = (8, 8), (9.30, 6.48), (10.12, 4.56), (10.97, 2.66). From cell 54 (9, 11)
# with camera 2 (facing down): rays 1 and 2 hit segment 5 (p5, p6) last, ray 3 segment 7
# (p7, p8), ray 0 segment 4 whose p4 (6.70, 6.48) lies outside the FOV, ray 4 misses.
# Reward -1 + 2 * 4 = 7. The centroid is (8, 3.404): d = 7.66 m, d_hat = 15, so the
# tabular state is (54 * 12 + 4) * 59 + 15 = 38483.
def test_hand_case_coverage_reward_and_tabular_state():
    env = CoverageEnv()
    obs, info = env.reset(seed=0, options={"shape": PAPER, "start_cell": 54})
    assert info["cell"] == 54 and info["shape"].tolist() == list(PAPER)
    np.testing.assert_allclose(obs[:2], [9 / 20, 11 / 20])
    obs, reward, term, trunc, info = env.step(0 * 5 + 2)
    assert reward == 7.0 and not term and not trunc
    assert info == {"collided": False, "blocked": False, "covered": 4, "n_new": 4, "tabular_state": 38483}
    assert obs[7:18].tolist() == [0, 0, 0, 0, 0, 1, 1, 1, 1, 0, 0]
    assert obs[2:7].tolist() == [0, 0, 1, 0, 0]


def test_hand_case_collision_and_blocked_move():
    env = CoverageEnv()
    # Cell 24 (9, 5) lies in the hull; from cell 34 (9, 7) move 7 (down), camera 0 faces +x.
    env.reset(options={"shape": PAPER, "start_cell": 34})
    obs, reward, _, _, info = env.step(7 * 5 + 0)
    assert reward == -101.0 and info["collided"] and not info["blocked"] and info["n_new"] == 0
    np.testing.assert_allclose(obs[:2], [9 / 20, 7 / 20])  # stayed
    # From the corner cell 99 (19, 19), move 1 (+x) leaves the grid: blocked, only -w1.
    env.reset(options={"shape": PAPER, "start_cell": 99})
    obs, reward, _, _, info = env.step(1 * 5 + 0)
    assert reward == -1.0 and info["blocked"] and not info["collided"]
    np.testing.assert_allclose(obs[:2], [19 / 20, 19 / 20])


def test_env_rewards_match_the_world():
    env = CoverageEnv()
    world = World(WorldConfig())
    rng = np.random.default_rng(0)
    env.reset(options={"shape": (10.0, 10.0, 2.5), "start_cell": 95})
    state = world.reset(shapes=torch.tensor([[10.0, 10.0, 2.5]]), start_cell=torch.tensor([95]))
    for _ in range(40):
        a = int(rng.integers(45))
        obs, reward, term, trunc, _ = env.step(a)
        step = world.step(state, torch.tensor([a]))
        state = step.state
        assert reward == step.reward.item() and term == bool(step.terminated) and trunc == bool(step.truncated)
        np.testing.assert_array_equal(obs, observations.plain(world, state)[0].numpy())
        if term or trunc:
            break


@pytest.mark.parametrize(
    "options, match",
    [
        ({"shape": PAPER, "start_cell": 24}, "collides"),
        ({"start_cell": 100}, "0 .. 99"),
        ({"start_cell": 1.5}, "integer"),
        ({"shape": (-1.0, 8.0, 2.0)}, "positive"),
        ({"shape": (8.0, 40.0, 2.0)}, "misses the workspace"),
        ({"shape": (30.0, 8.0, 2.0)}, "observation bounds"),
        ({"shape": (8.0, 8.0)}, r"\(a, b, c\)"),
        ({"cell": 3}, "unknown reset option"),
    ],
)
def test_bad_reset_options_are_refused(options, match):
    env = CoverageEnv()
    with pytest.raises(ValueError, match=match):
        env.reset(options=options)


# ---------------------------------------------------------------- vector env
def test_vector_spaces_and_metadata():
    vec = CoverageVectorEnv(4)
    assert vec.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    assert vec.single_observation_space == CoverageEnv().observation_space
    assert vec.single_action_space == gymnasium.spaces.Discrete(45)
    assert vec.action_space == gymnasium.spaces.MultiDiscrete([45] * 4)
    obs, _ = vec.reset(seed=0)
    assert obs in vec.observation_space
    for _ in range(120):  # through truncation and autoreset
        obs, reward, term, trunc, _ = vec.step(vec.action_space.sample())
        assert obs in vec.observation_space
        assert reward.dtype == np.float64 and term.dtype == trunc.dtype == np.bool_


def test_vector_equals_single_envs():
    n, steps = 5, 60
    world = World(WorldConfig(), seed=3)
    shapes = world.sample_shapes(n).double().numpy()
    free = world.objects(torch.as_tensor(shapes, dtype=torch.float32))["free"]
    starts = torch.multinomial(free.float(), 1, generator=torch.Generator().manual_seed(1)).squeeze(1).numpy()
    actions = np.random.default_rng(2).integers(45, size=(steps, n))
    vec = CoverageVectorEnv(n)
    vobs, vinfo = vec.reset(seed=0, options={"shape": shapes, "start_cell": starts})
    singles = [CoverageEnv() for _ in range(n)]
    for i, env in enumerate(singles):
        obs, info = env.reset(options={"shape": shapes[i], "start_cell": int(starts[i])})
        np.testing.assert_array_equal(obs, vobs[i])
        assert info["tabular_state"] == vinfo["tabular_state"][i] and info["cell"] == vinfo["cell"][i]
    alive = np.ones(n, dtype=bool)
    for t in range(steps):
        vobs, vrew, vterm, vtrunc, vinfo = vec.step(actions[t])
        for i in np.flatnonzero(alive):
            obs, reward, term, trunc, info = singles[i].step(int(actions[t, i]))
            np.testing.assert_array_equal(obs, vobs[i])
            assert (reward, term, trunc) == (vrew[i], vterm[i], vtrunc[i])
            assert info == {k: vinfo[k][i].item() for k in info}
            alive[i] = not (term or trunc)


def _scenario(vec):
    """Stagger episodes (max_steps=2): entry 0 reset alone after one step, then step 4 times.

    Starts in the corner cell 99, where "stay, camera facing +x" (action 0) sees nothing.
    """
    actions = np.zeros(vec.num_envs, dtype=np.int64)
    out = [vec.reset(seed=0, options={"start_cell": 99}), vec.step(actions)]
    mask = np.zeros(vec.num_envs, dtype=bool)
    mask[0] = True
    out.append(vec.reset(options={"reset_mask": mask, "start_cell": 99}))
    out += [vec.step(actions) for _ in range(4)]
    return out


def test_vector_autoreset_is_next_step():
    vec = CoverageVectorEnv(3, shapes=[PAPER], max_steps=2)
    (obs0, _), _, (_, rinfo), s1, s2, s3, s4 = _scenario(vec)
    assert rinfo["_cell"].tolist() == [True, False, False]
    # s1: entries 1, 2 reach t = 2 and truncate; entry 0 (reset) is at t = 1.
    assert s1[3].tolist() == [False, True, True] and s1[1].tolist() == [-1.0, -1.0, -1.0]
    # s2: entries 1, 2 restart (reward 0, flags False, reset info); entry 0 truncates.
    obs, reward, term, trunc, info = s2
    assert reward.tolist() == [-1.0, 0.0, 0.0] and term.tolist() == [False] * 3
    assert trunc.tolist() == [True, False, False]
    assert info["_collided"].tolist() == [True, False, False] and info["_cell"].tolist() == [False, True, True]
    assert info["shape"][1:].tolist() == [list(PAPER)] * 2 and info["shape"][0].tolist() == [0, 0, 0]
    assert (obs[1:, 2:18] == 0).all()  # no camera yet, nothing covered
    np.testing.assert_allclose(obs[1:, :2], vec.world.cell_centres[info["cell"][1:]].numpy() / 20)
    # s3: entry 0 restarts, 1 and 2 step normally (from random starts); s4: 1, 2 truncate again.
    assert s3[1][0] == 0.0 and (s3[1][1:] == -1.0 + 2.0 * s3[4]["n_new"][1:]).all()
    assert s3[4]["_n_new"].tolist() == [False, True, True] and s4[3].tolist() == [False, True, True]


def test_vector_info_layout_matches_sync_vector_env():
    """Same keys, masks and dtypes as gymnasium's own NEXT_STEP SyncVectorEnv over CoverageEnv."""
    kw = dict(shapes=[PAPER], max_steps=2)
    ours = _scenario(CoverageVectorEnv(3, **kw))
    sync = SyncVectorEnv([lambda: CoverageEnv(**kw)] * 3, autoreset_mode=AutoresetMode.NEXT_STEP)
    theirs = _scenario(sync)
    for a, b in zip(ours, theirs, strict=True):
        a_info, b_info = a[-1], b[-1]
        assert sorted(a_info) == sorted(b_info)
        for key in a_info:
            assert a_info[key].dtype == b_info[key].dtype and a_info[key].shape == b_info[key].shape, key
            if key.startswith("_") or key == "shape":
                np.testing.assert_array_equal(a_info[key], b_info[key])
        if len(a) == 5:
            for x, y in zip(a[1:4], b[1:4], strict=True):  # rewards, terminations, truncations
                assert x.dtype == y.dtype
            np.testing.assert_array_equal(a[1] == 0, b[1] == 0)  # a reward is 0 exactly on a restart
            np.testing.assert_array_equal(a[2], b[2])
            np.testing.assert_array_equal(a[3], b[3])


def test_vector_seeding_is_reproducible():
    def run(seed):
        vec = CoverageVectorEnv(8)
        rng = np.random.default_rng(0)
        obs, _ = vec.reset(seed=seed)
        trace = [obs]
        for _ in range(110):  # past the 100-step truncation, so autoresets draw objects too
            obs, reward, *_ = vec.step(rng.integers(45, size=8))
            trace += [obs, reward]
        return trace

    a, b, c = run(5), run(5), run(6)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(a[0], c[0])


def test_single_env_seeding_is_reproducible():
    env = CoverageEnv()
    first = [env.reset(seed=11)[0] for _ in range(2)]
    np.testing.assert_array_equal(*first)
    again = env.reset()[0]
    env.reset(seed=11)
    np.testing.assert_array_equal(again, env.reset()[0])


def test_vector_bad_input_is_refused():
    vec = CoverageVectorEnv(2)
    with pytest.raises(RuntimeError, match="reset"):
        vec.step(np.zeros(2, dtype=np.int64))
    with pytest.raises(ValueError, match="one integer"):
        vec.reset(seed=[1, 2])
    vec.reset(seed=0)
    with pytest.raises(ValueError, match="0 .. 44"):
        vec.step(np.array([0, 45]))
    with pytest.raises(ValueError, match="2 integers"):
        vec.step(np.zeros(3, dtype=np.int64))
    with pytest.raises(ValueError, match="reset_mask"):
        vec.reset(options={"reset_mask": np.zeros(2, dtype=bool)})


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_vector_on_cuda_matches_cpu():
    n, rng = 16, np.random.default_rng(4)
    actions = rng.integers(45, size=(30, n))
    runs = []
    for device in ("cpu", "cuda"):
        vec = CoverageVectorEnv(n, device=device, dtype="float64")
        obs, _ = vec.reset(options={"shape": PAPER, "start_cell": 99})
        trace = [obs]
        for a in actions:
            obs, reward, term, trunc, info = vec.step(a)
            trace += [obs, reward, term, trunc, info["n_new"]]
        runs.append(trace)
    for x, y in zip(*runs, strict=True):
        np.testing.assert_allclose(x, y, atol=1e-6)
