"""The 3D learner's per-action look-ahead features against the world's own step and a scalar reference."""

from __future__ import annotations

import warnings

import pytest
import torch

pytest.importorskip("manifold3d")

from deepcov.sim3d import distances  # noqa: E402
from deepcov.sim3d.cases import build_cases, draw_cases  # noqa: E402
from deepcov.sim3d.config import World3DConfig  # noqa: E402
from deepcov.sim3d.observations import (  # noqa: E402
    ACTION_FEATURES,
    GAIN_SCALE,
    STATE_FEATURES,
    Lookahead,
    _popcount,
    layout,
    observation_size,
)
from deepcov.sim3d.world import count, unpack  # noqa: E402

CONFIG = World3DConfig(cell=1.0, n_points=24, pan_steps=4, tilts_deg=(-45.0, 0.0), max_steps=40)


@pytest.fixture(scope="module")
def world_and_states():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        built = build_cases(draw_cases(4, 11), CONFIG, "score")
    world = built.world
    world.seed(3)
    state = world.reset(torch.arange(4).repeat(3))
    gen = torch.Generator().manual_seed(0)
    for _ in range(4):
        state = world.step(state, torch.randint(CONFIG.n_actions, (state.batch_size,), generator=gen)).state
    return world, state


def _features(obs: torch.Tensor, config) -> torch.Tensor:
    return obs[:, len(STATE_FEATURES) :].view(obs.shape[0], config.n_actions, len(ACTION_FEATURES))


def test_popcount_matches_the_byte_table():
    gen = torch.Generator().manual_seed(1)
    for width in (8, 16, 5, 64):
        x = torch.randint(0, 256, (7, 3, width), generator=gen, dtype=torch.uint8)
        assert torch.equal(_popcount(x), count(x))


def test_layout_covers_the_observation_once():
    lay = layout(CONFIG)
    index = torch.cat([lay["glob"], lay["act"].flatten()])
    assert torch.equal(index.sort().values, torch.arange(observation_size(CONFIG)))


def test_gain_and_collision_are_what_a_step_gives(world_and_states):
    world, state = world_and_states
    feats = _features(Lookahead(world)(state), world.config)
    for a in range(world.config.n_actions):
        out = world.step(state, torch.full((state.batch_size,), a))
        assert torch.allclose(feats[:, a, ACTION_FEATURES.index("gain_abs")] * GAIN_SCALE, out.new.float())
        assert torch.equal(feats[:, a, ACTION_FEATURES.index("collided")].bool(), out.collided)
        assert torch.equal(feats[:, a, ACTION_FEATURES.index("blocked")].bool(), out.blocked)
        assert torch.equal(feats[:, a, ACTION_FEATURES.index("stays")].bool(), out.state.cell == state.cell)


def test_look_ahead_counts_match_a_scalar_reference(world_and_states):
    """cell_best, near_d and to_useful recomputed one state and one action at a time from the bool tables."""
    world, state = world_and_states
    feats = _features(Lookahead(world)(state), world.config)
    c, o = world.config.n_cells, world.config.n_orientations
    for b in range(0, state.batch_size, 5):
        scene = int(state.scene[b])
        seen = world.covered_mask(state.index(torch.tensor([b])))[0]
        unseen = world.targets[scene] & ~seen
        remaining = max(int(unseen.sum()), 1)
        table = unpack(world.visible[scene], world.n_points).view(c, o, -1) & unseen  # [C, O, N]
        per_cell = table.sum(-1)  # [C, O] new targets of every pose
        cell_gain = table.any(1).sum(-1)  # [C] new targets of any orientation
        steps = distances.cell_steps(world.next_cell, world.passable[scene])
        for a in range(0, world.config.n_actions, 7):
            moved = world.step(state.index(torch.tensor([b])), torch.tensor([a])).state
            cell = int(moved.cell[0])
            f = feats[b, a]
            assert f[ACTION_FEATURES.index("cell_best")] == pytest.approx(per_cell[cell].max().item() / remaining)
            for d in (1, 2, 4):
                near = cell_gain[steps[cell] <= d].max().item()
                assert f[ACTION_FEATURES.index(f"near_{d}")] == pytest.approx(near / remaining)
            useful = steps[cell][cell_gain > 0]
            expect = min(useful.min().item(), 255) / 8.0 if useful.numel() else 255 / 8.0
            assert f[ACTION_FEATURES.index("to_useful")] == pytest.approx(min(expect, 1.0))


def test_features_do_not_depend_on_the_order_of_the_targets(world_and_states):
    """The same world with its targets' bits permuted gives the same observation (a set, not a sequence)."""
    world, state = world_and_states
    obs = Lookahead(world)(state)
    n = world.n_points
    perm = torch.randperm(n, generator=torch.Generator().manual_seed(5))
    from deepcov.sim3d.world import pack

    shuffled = unpack(world.visible, n)[..., perm]
    world.visible, saved = pack(shuffled), world.visible
    targets, packed = world.targets, world.targets_packed
    world.targets = targets[:, perm]
    world.targets_packed = pack(world.targets)
    covered = pack(unpack(state.covered, n)[:, perm])
    try:
        again = Lookahead(world)(state.replace(covered=covered))
    finally:
        world.visible, world.targets, world.targets_packed = saved, targets, packed
    assert torch.allclose(obs, again)
