"""Every named block of the look-ahead observations against its definition, computed by stepping the world."""

from __future__ import annotations

import functools

import pytest
import torch

from deepcov.sim import observations
from deepcov.sim.config import WorldConfig
from deepcov.sim.observations import Layout, Rich
from deepcov.sim.world import N_MOVES, World

BUILDER = Rich(depth=2, after=True)  # every block at once
NAMES = [name for name, _, _ in BUILDER.blocks(WorldConfig()).blocks]


@functools.cache
def case():
    """Two entries with something covered already, their observation, and every single action stepped."""
    world = World(WorldConfig(), seed=5)
    state = world.step(world.reset(batch_size=2), torch.tensor([5 * 3 + 1, 5 * 1 + 4])).state
    steps = [[world.step(state.index(torch.tensor([b])), torch.tensor([a])) for a in range(45)] for b in range(2)]
    return world, state, BUILDER(world, state), steps


def expected(name: str, world: World, state, steps) -> torch.Tensor:
    """Block ``name`` [B, count, width] from its definition (the Rich docstring)."""
    c = world.config
    w, p, k = c.workspace, c.n_points, c.n_cameras
    open_ = (state.targets & ~state.covered).float()  # [B, P]

    def per_move(f):  # f(b, m, the Step of move m with camera 0): a move ends where it ends, whatever the camera
        return torch.stack(
            [
                torch.stack([torch.as_tensor(f(b, m, steps[b][m * k])).float().reshape(-1) for m in range(N_MOVES)])
                for b in range(len(steps))
            ]
        )

    def per_action(f):
        return torch.stack(
            [torch.stack([torch.as_tensor(f(b, s)).float().reshape(-1) for s in ss]) for b, ss in enumerate(steps)]
        )

    def dist(b, s):
        return (state.points[b] - s.state.position[0]).norm(dim=-1)

    if name == "plain":
        camera = torch.nn.functional.one_hot(state.camera, k).float()
        shape = (state.shape - world.shape_low) / (world.shape_high - world.shape_low)
        return torch.cat([state.position / w, camera, state.covered.float(), shape], -1)[:, None]
    if name == "rel":
        return (state.points - state.position[:, None]) / w * open_[..., None]
    if name in ("centroid", "centroid_dist"):
        centroid = (state.points.mean(1) - state.position) / w
        return (centroid if name == "centroid" else centroid.norm(dim=-1, keepdim=True))[:, None]
    if name == "gain":
        return per_action(lambda b, s: s.state.n_new[0] / p)
    if name == "move_gain":  # newly covered by some camera from the move's destination
        return per_move(
            lambda b, m, s: (
                torch.stack([steps[b][m * k + i].state.covered[0] for i in range(k)]).any(0) & ~state.covered[b]
            )
        )
    if name in ("collided", "blocked"):
        return per_move(lambda b, m, s: getattr(s, name)[0])
    if name == "nearest":
        return per_move(lambda b, m, s: torch.where(open_[b] > 0, dist(b, s), 2 * w).min() / w)
    if name == "in_range":
        return per_move(lambda b, m, s: ((dist(b, s) <= c.range_m).float() * open_[b]).sum() / p)
    if name == "time":
        return (state.t.float() / c.max_steps)[:, None, None]
    if name == "open":
        return (open_.sum(-1) / p)[:, None, None]
    if name == "gain2":  # the best second action after each first one
        return per_action(
            lambda b, s: (
                max(int(world.step(s.state, torch.tensor([a2])).state.covered.sum()) for a2 in range(45)) / p
                - state.covered[b].sum() / p
            )
        )
    if name == "open_after":
        return per_action(lambda b, s: s.state.targets[0] & ~s.state.covered[0])
    if name == "offset":
        return per_move(lambda b, m, s: (s.state.position[0] - state.position[b]) / w)
    raise AssertionError(f"no test for block {name}")


@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_each_block_holds_its_definition(name):
    world, state, obs, steps = case()
    layout = BUILDER.blocks(world.config)
    got = obs[:, layout.index(name)]  # [B, count, width]
    want = expected(name, world, state, steps).to(got.dtype)
    assert got.shape == want.shape, name
    assert torch.allclose(got, want, atol=1e-5), name


def test_block_sizes_give_the_offsets():
    layout = Layout([("a", 1, 3), ("b", 4, 2), ("c", 9, 1)])
    assert layout.size == 3 + 8 + 9 and layout.offsets == {"a": 0, "b": 3, "c": 11}
    assert layout.index("b").tolist() == [[3, 4], [5, 6], [7, 8], [9, 10]]
    with pytest.raises(ValueError, match="block b"):
        layout.concat({"a": torch.zeros(1, 3), "b": torch.zeros(1, 7), "c": torch.zeros(1, 9)})
    world = World(WorldConfig(), seed=0)
    for kind in ("rich", "rich2", "after"):
        builder = observations.get_builder(kind)
        assert builder.blocks(world.config).size == observations.observation_size(world, kind)
