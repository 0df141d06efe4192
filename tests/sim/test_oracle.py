"""The exact oracle against plain-Python search over (cell, coverage mask) (world.md §4, §7, §9)."""

from __future__ import annotations

import random
from collections import deque

import pytest
import torch

from deepcov.sim import oracle
from deepcov.sim.config import WorldConfig
from deepcov.sim.world import World

# world.md §4, written out independently of the world: move 0 stays, move m heads (m - 1) * 45 degrees.
MOVES = [(0, 0), (1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1)]
SMALL = WorldConfig(grid=5, workspace=10.0, n_points=5)


class Reference:
    """One object's (cell, mask) graph as Python ints and lists, from the world's visibility table."""

    def __init__(self, world: World, shape):
        self.world = world
        shapes = torch.tensor([shape], dtype=world.dtype)
        obj = world.objects(shapes)
        table = world.visibility_table(obj["points"])[0]  # [C, K, P]
        self.free = obj["free"][0].tolist()
        c, k, p = table.shape
        self.bits = [[sum(1 << q for q in range(p) if table[i, j, q]) for j in range(k)] for i in range(c)]
        self.targets = 0
        for i in range(c):
            if self.free[i]:
                for j in range(k):
                    self.targets |= self.bits[i][j]
        self.n_cells, self.n_cameras, self.n_points = c, k, p

    def successors(self, cell: int, mask: int):
        g = self.world.config.grid
        for di, dj in MOVES:
            i, j = cell % g + di, cell // g + dj
            dest = i + g * j if 0 <= i < g and 0 <= j < g else cell
            if not self.free[dest]:
                dest = cell
            for k in range(self.n_cameras):
                yield dest, mask | self.bits[dest][k]

    def done(self, mask: int) -> bool:
        return mask & self.targets == self.targets

    def forward(self, cell: int, mask: int) -> int:
        """Breadth-first search from one state to the nearest goal state."""
        if self.done(mask):
            return 0
        seen, frontier = {(cell, mask)}, deque([(cell, mask, 0)])
        while frontier:
            c, m, d = frontier.popleft()
            for nxt in self.successors(c, m):
                if self.done(nxt[1]):
                    return d + 1
                if nxt not in seen:
                    seen.add(nxt)
                    frontier.append((*nxt, d + 1))
        return -1

    def backward(self) -> dict[tuple[int, int], int]:
        """Distance of every (free cell, mask) state, by breadth-first search from the goals on reversed edges."""
        pred: dict[tuple[int, int], list[tuple[int, int]]] = {}
        states = [(c, m) for c in range(self.n_cells) if self.free[c] for m in range(1 << self.n_points)]
        for s in states:
            for nxt in self.successors(*s):
                pred.setdefault(nxt, []).append(s)
        dist = {s: 0 for s in states if self.done(s[1])}
        frontier = deque(dist)
        while frontier:
            s = frontier.popleft()
            for prev in pred.get(s, []):
                if prev not in dist:
                    dist[prev] = dist[s] + 1
                    frontier.append(prev)
        return {s: dist.get(s, -1) for s in states}


def _table(world, shape):
    obj = world.objects(torch.tensor([shape], dtype=world.dtype))
    table = world.visibility_table(obj["points"])
    cover = (table & obj["free"][:, :, None, None]).any(dim=(1, 2))
    return obj, table, cover


@pytest.mark.parametrize("shape", [(4.0, 5.0, 1.0), (2.5, 3.0, 1.5), (7.0, 6.5, 0.8)])
def test_solve_matches_exhaustive_search_on_small_world(shape):
    world = World(SMALL)
    ref = Reference(world, shape)
    obj, table, cover = _table(world, shape)
    dist = oracle.solve(world, table, obj["free"], cover)[0]
    assert dist.shape == (25, 32)
    expected = ref.backward()
    got = {(c, m): int(dist[c, m]) for c, m in expected}
    assert got == expected
    assert (dist[~obj["free"][0]] == -1).all()


@pytest.mark.slow
@pytest.mark.parametrize("shape", [(8.0, 8.0, 2.0), (14.0, 15.0, 1.0), (3.0, 6.0, 3.5)])
def test_solve_matches_forward_search_on_paper_world(shape):
    world = World()
    ref = Reference(world, shape)
    obj, table, cover = _table(world, shape)
    dist = oracle.solve(world, table, obj["free"], cover)[0]
    rng = random.Random(0)
    free = [c for c in range(100) if ref.free[c]]
    states = [(c, 0) for c in rng.sample(free, 3)] + [(rng.choice(free), rng.randrange(2048)) for _ in range(5)]
    for c, m in states:
        assert int(dist[c, m]) == ref.forward(c, m), (c, m)


def test_solve_batches_objects_and_chunks():
    world = World(SMALL)
    shapes = torch.tensor([(4.0, 5.0, 1.0), (2.5, 3.0, 1.5), (7.0, 6.5, 0.8)], dtype=world.dtype)
    obj = world.objects(shapes)
    table = world.visibility_table(obj["points"])
    cover = (table & obj["free"][:, :, None, None]).any(dim=(1, 2))
    together = oracle.solve(world, table, obj["free"], cover, chunk=2)
    for i in range(3):
        alone = oracle.solve(world, table[i : i + 1], obj["free"][i : i + 1], cover[i : i + 1])
        assert torch.equal(together[i], alone[0])


def test_paper_object_numbers():
    """world.md §9: (8, 8, 2) has 88 free starts, optimum 5.42 steps on average, 4 at least, 8 at most."""
    steps = oracle.optimal_steps(World(), torch.tensor([[8.0, 8.0, 2.0]]))[0]
    assert steps.dtype == torch.long and steps.shape == (100,)
    free = steps[steps >= 0]
    assert free.numel() == 88
    assert free.sum().item() == 477  # mean 5.4205
    assert (free.min().item(), free.max().item()) == (4, 8)


def test_optimal_steps_marks_colliding_cells():
    world = World()
    shapes = torch.tensor([[8.0, 8.0, 2.0], [14.0, 15.0, 1.0]])
    steps = oracle.optimal_steps(world, shapes)
    free = world.objects(shapes)["free"]
    assert torch.equal(steps < 0, ~free)


def test_horizon_cuts_long_distances():
    shape = torch.tensor([[8.0, 8.0, 2.0]])
    full = oracle.optimal_steps(World(), shape)
    short = oracle.optimal_steps(World(WorldConfig(max_steps=5)), shape)
    assert torch.equal(short, torch.where(full <= 5, full, -1))


@pytest.mark.parametrize("shape", [(8.0, 8.0, 2.0), (10.0, 10.0, 2.5), (17.0, 12.0, 3.0)])
def test_optimal_plan_replays_to_the_optimum(shape):
    world = World()
    steps = oracle.optimal_steps(world, torch.tensor([shape]))[0]
    for start in [int(c) for c in (steps >= 0).nonzero()[::17].squeeze(1)]:
        plan = oracle.optimal_plan(world, shape, start)
        assert len(plan) == int(steps[start])
        state = world.reset(shapes=torch.tensor([shape]), start_cell=torch.tensor([start]))
        for t, action in enumerate(plan):
            out = world.step(state, torch.tensor([action]))
            assert not out.collided.any()
            assert bool(out.terminated) == (t == len(plan) - 1)
            state = out.state
        assert state.covered.all()
    assert oracle.optimal_plan(world, shape, start) == plan  # deterministic


def test_optimal_plan_refuses_colliding_start():
    world = World()
    free = world.objects(torch.tensor([[8.0, 8.0, 2.0]]))["free"][0]
    blocked = int((~free).nonzero()[0])
    with pytest.raises(ValueError, match="collides"):
        oracle.optimal_plan(world, (8.0, 8.0, 2.0), blocked)


def test_uncoverable_points_are_reported():
    """With a 2 m range, two points on the flanks of (10, 10, 2.5) cannot be seen from any free cell."""
    world = World(WorldConfig(range_m=2.0))
    shapes = torch.tensor([[10.0, 10.0, 2.5], [14.0, 15.0, 1.0]])
    assert oracle.uncoverable(world, shapes) == {0: [2, 8], 1: [1, 9]}
    obj = world.objects(shapes)
    cover = world.coverable(obj["points"], obj["free"])
    assert cover.shape == (2, 11) and cover.sum().item() == 22 - 4
    with pytest.warns(UserWarning, match=r"object 0 \(10\.0, 10\.0, 2\.5\): points \[2, 8\]"):
        steps = oracle.optimal_steps(world, shapes)
    free = world.objects(shapes)["free"]
    assert (steps[free] > 0).all()  # the coverable points are still reachable
    assert oracle.uncoverable(World(), shapes) == {}


def test_next_cells_follow_world_step():
    world = World()
    shapes = torch.tensor([[8.0, 8.0, 2.0]])
    free = world.objects(shapes)["free"]
    nxt = world.next_cells(free)[0]  # [C, 9]
    starts = free[0].nonzero().squeeze(1)
    state = world.reset(shapes=shapes.expand(starts.numel(), 3), start_cell=starts)
    for move in range(9):
        out = world.step(state, torch.full_like(starts, move * world.config.n_cameras))
        assert torch.equal(out.state.cell, nxt[starts, move])


def _set_state(world, shape, cell, mask):
    state = world.reset(shapes=torch.tensor([shape]), start_cell=torch.tensor([cell]))
    covered = torch.tensor([[(mask >> k) & 1 == 1 for k in range(world.config.n_points)]])
    return state.replace(covered=covered)


@pytest.mark.parametrize("gamma", [1.0, 0.8])
def test_q_values_satisfy_bellman_equation(gamma):
    world = World(SMALL)
    shape = (4.0, 5.0, 1.0)
    q = oracle.optimal_q_values(world, shape, gamma=gamma)
    assert q.shape == (25, 32, 45) and q.dtype == torch.float64
    free = world.objects(torch.tensor([shape]))["free"][0]
    targets = Reference(world, shape).targets
    rng = random.Random(1)
    for _ in range(40):
        cell = rng.choice([c for c in range(25) if free[c]])
        mask, action = rng.randrange(32), rng.randrange(45)
        if mask & targets == targets:
            assert (q[cell, mask] == 0).all()
            continue
        out = world.step(_set_state(world, shape, cell, mask), torch.tensor([action]))
        nxt_mask = sum(1 << k for k in range(5) if out.state.covered[0, k])
        tail = 0.0 if out.terminated else gamma * q[int(out.state.cell), nxt_mask].max().item()
        assert q[cell, mask, action].item() == pytest.approx(out.reward.item() + tail, abs=1e-9)
    assert torch.isnan(q[~free]).all()


def test_undiscounted_q_values_are_steps_in_reward_units():
    """gamma = 1: Q* = -w1 (1 + D[next]) - w2 collided + w3 |targets not yet covered| (-inf: unreachable)."""
    world = World(SMALL)
    shape = (2.5, 3.0, 1.5)
    q = oracle.optimal_q_values(world, shape)
    ref = Reference(world, shape)
    dist = ref.backward()
    c = world.config
    g = c.grid
    for cell in (i for i in range(25) if ref.free[i]):
        for mask in range(32):
            if ref.done(mask):
                continue
            left = bin(ref.targets & ~mask).count("1")
            for action, nxt in enumerate(ref.successors(cell, mask)):
                di, dj = MOVES[action // c.n_cameras]
                i, j = cell % g + di, cell // g + dj
                collided = 0 <= i < g and 0 <= j < g and not ref.free[i + g * j]
                d = dist[nxt]
                want = -c.w1 * (1 + d) - c.w2 * collided + c.w3 * left if d >= 0 else -float("inf")
                assert q[cell, mask, action].item() == want, (cell, mask, action)


def test_oracle_same_on_every_device(device):
    shapes = torch.tensor([[8.0, 8.0, 2.0], [14.0, 15.0, 1.0]])
    here = oracle.optimal_steps(World(device=device), shapes.to(device))
    assert here.device.type == device
    assert torch.equal(here.cpu(), oracle.optimal_steps(World(), shapes))
    shape = (8.0, 8.0, 2.0)
    assert oracle.optimal_plan(World(device=device), shape, 0) == oracle.optimal_plan(World(), shape, 0)


@pytest.mark.slow
def test_validation_set_leaves_out_walled_in_starts():
    from deepcov.sim.cases import validation_set

    world = World(seed=0)
    # Seed 5's first 8 draws hold a start walled in by its object (the oracle's -1) and no uncoverable point.
    draw = World(seed=5).reset(batch_size=8)
    trapped = oracle.optimal_steps(world, draw.shape).gather(1, draw.cell[:, None]).squeeze(1) < 0
    assert trapped.tolist() == [True] + [False] * 7
    cases = validation_set(world, 8, 5)
    shapes, cells = cases.objects.to(draw.shape.dtype), cases.start_cells
    assert torch.equal(shapes[:7], draw.shape[1:]) and torch.equal(cells[:7], draw.cell[1:])
    assert (oracle.optimal_steps(world, shapes).gather(1, cells[:, None]) >= 0).all()
