"""The TorchRL adapter and the observation builders."""

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from deepcov.envs.torchrl_env import CoverageTorchRLEnv
from deepcov.sim.config import WorldConfig
from deepcov.sim.observations import BUILDERS, Rich, get_builder, lookahead, observation_size
from deepcov.sim.world import World


@pytest.mark.parametrize("kind", sorted(BUILDERS))
@pytest.mark.parametrize("kinematics", ["grid", "continuous"])
def test_check_env_specs(kind, kinematics):
    if kind == "rich2" and kinematics == "continuous":
        with pytest.raises(ValueError, match="needs grid kinematics"):
            CoverageTorchRLEnv(World(WorldConfig(kinematics=kinematics), seed=0), 4, kind)
        return
    env = CoverageTorchRLEnv(World(WorldConfig(kinematics=kinematics), seed=0), 4, kind)
    check_env_specs(env, seed=1)
    assert env.observation_spec["observation"].shape == (4, observation_size(env.world, kind))


def test_partial_reset_redraws_only_masked_entries():
    env = CoverageTorchRLEnv(World(seed=0), 6)
    td = env.reset()
    td["action"] = torch.full((6,), 5 * 1 + 2)  # move right, camera 0
    td = env.step(td)["next"]
    before = env.state
    assert (before.t == 1).all()
    mask = torch.tensor([True, False, True, False, False, False])
    out = env.reset(td.set("_reset", mask[:, None]))
    after = env.state
    assert after.t.tolist() == [0, 1, 0, 1, 1, 1]
    keep = ~mask
    assert torch.equal(after.shape[keep], before.shape[keep])
    assert torch.equal(after.position[keep], before.position[keep])
    assert not torch.equal(after.shape[mask], before.shape[mask])  # new random objects
    assert not after.covered[mask].any()
    assert torch.equal(out["observation"][keep], td["observation"][keep])
    assert not out["done"].any()


def test_rollout_with_random_policy_auto_resets():
    world = World(WorldConfig(max_steps=5), seed=0)
    env = CoverageTorchRLEnv(world, 3)
    env.set_seed(3)
    r = env.rollout(12, break_when_any_done=False)
    assert r.shape == (3, 12)
    # truncation every 5 steps (or earlier on full coverage), then a fresh episode at step 0
    steps = r["next", "steps"].squeeze(-1)
    assert (steps <= 5).all()
    assert r["next", "done"].squeeze(-1)[:, 4].all()
    assert (r["steps"].squeeze(-1)[:, 5] == 0).all()
    rewards = r["next", "reward"]
    assert rewards.shape == (3, 12, 1) and (rewards >= -101).all()


def test_seed_repeats_episodes():
    def run():
        env = CoverageTorchRLEnv(World(seed=0), 4)
        env.set_seed(7)
        torch.manual_seed(0)
        return env.rollout(10, break_when_any_done=False)["next", "observation"]

    assert torch.equal(run(), run())


def test_rich_gain_matches_world_step():
    world = World(seed=0)
    state = world.reset(batch_size=3)
    obs = Rich()(world, state)
    step = lookahead(world, state)
    for b in range(3):
        for a in (0, 7, 23, 44):
            single = world.step(state.index(torch.tensor([b])), torch.tensor([a]))
            assert int(step.state.n_new[b * 45 + a]) == int(single.state.n_new[0])
            assert bool(step.collided[b * 45 + a]) == bool(single.collided[0])
    gain = obs[:, Rich().blocks(world.config).index("gain").flatten()]
    assert torch.allclose(gain * world.config.n_points, step.state.n_new.reshape(3, 45).float())


def test_rich_cache_equals_lookahead_through_steps_and_resets():
    world = World(seed=1)
    cached, reference = Rich(), Rich(cache=False)
    two_step = Rich(depth=2)
    state = world.reset(batch_size=5)
    gen = torch.Generator().manual_seed(0)
    for i in range(12):
        obs = reference(world, state)
        assert torch.equal(cached(world, state), obs)
        assert torch.equal(two_step(world, state)[:, : obs.shape[1]], obs)
        out = world.step(state, torch.randint(45, (5,), generator=gen))
        state = world.reset(out.state, out.done | (torch.arange(5) == i % 5))  # new objects in some rows
    sub = state.index(torch.tensor([4, 0]))  # another batch size: the cache starts afresh
    assert torch.equal(cached(world, sub), reference(world, sub))


def test_unknown_observation_kind():
    with pytest.raises(ValueError, match="unknown observation kind"):
        get_builder("pixels")


def test_two_step_feature_against_brute_force():
    world = World(seed=2)
    state = world.reset(batch_size=2)
    state = world.step(state, torch.tensor([5 * 3 + 1, 5 * 1 + 4])).state  # something covered already
    obs = Rich(depth=2)(world, state)
    p = world.config.n_points
    for b in range(2):
        one = state.index(torch.tensor([b]))
        for a in (0, 13, 31):
            first = world.step(one, torch.tensor([a])).state
            best = max(int(world.step(first, torch.tensor([a2])).state.covered.sum()) for a2 in range(45))
            expected = (best - int(one.covered.sum())) / p
            assert obs[b, Rich(depth=2).blocks(world.config).index("gain2")[a, 0]].item() == pytest.approx(expected)


@pytest.mark.parametrize("kinematics", ["grid", "continuous"])
def test_afterstate_features_against_world_step(kinematics):
    world = World(WorldConfig(kinematics=kinematics), seed=3)
    state = world.reset(batch_size=2)
    state = world.step(state, torch.tensor([5 * 6 + 2, 5 * 2 + 0])).state  # something covered already
    builder = Rich(after=True)
    obs = builder(world, state)
    layout = builder.layout(world)
    assert torch.equal(obs[:, : obs.shape[1] - 45 * 11 - 18], Rich()(world, state))
    for b in range(2):
        one = state.index(torch.tensor([b]))
        uncovered = (one.targets & ~one.covered)[0]
        assert torch.allclose(
            obs[b, layout["rel"]] * world.config.workspace,
            (one.points[0] - one.position[0]) * uncovered[:, None],
            atol=1e-5,
        )
        for a in (0, 4, 22, 44):
            after = world.step(one, torch.tensor([a])).state
            left = after.targets[0] & ~after.covered[0]
            assert torch.equal(obs[b, layout["left"][a]].bool(), left)
            offset = (after.position[0] - one.position[0]) / world.config.workspace
            assert torch.allclose(obs[b, layout["offset"][a]], offset, atol=1e-6)


def test_afterstate_network_features_from_each_destination():
    from deepcov.learners.dqn.builders import make_network

    world = World(seed=4)
    state = world.reset(batch_size=3)
    state = world.step(state, torch.tensor([5 * 7 + 1, 5 * 3 + 3, 5 * 4 + 0])).state
    obs = Rich(after=True)(world, state)
    net = make_network(world, "after", "action_in", [32, 32], 16)
    assert net(obs).shape == (3, 45)
    x = net.action_features(obs)
    p, w = world.config.n_points, world.config.workspace
    for b in range(3):
        one = state.index(torch.tensor([b]))
        for a in (0, 9, 40):
            after = world.step(one, torch.tensor([a])).state
            left = (after.targets[0] & ~after.covered[0]).float()
            rel = (one.points[0] - after.position[0]) / w * left[:, None]  # from where the move ends
            assert torch.allclose(x[b, a, -3 * p : -p], rel.flatten(), atol=1e-5)
            assert torch.allclose(x[b, a, -p:], rel.norm(dim=-1), atol=1e-5)
