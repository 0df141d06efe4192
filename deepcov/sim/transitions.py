"""Tabulated dynamics: every transition of fixed objects on the grid, computed once by ``World.step``.

The tabular learner's sequential mode runs on these lookups (world.md §8), free of per-step torch overhead.
"""

from __future__ import annotations

import torch

from deepcov.sim.config import WorldConfig
from deepcov.sim.observations import exact_index, n_exact_states, paper_index
from deepcov.sim.world import State, World

MAX_TABLE_TRANSITIONS = 2**25  # (state, action) pairs TransitionTable may tabulate


class TransitionTable:
    """Every transition of fixed objects on the grid, computed once by ``World.step``.

    Exact state x = (object * C + cell) * 2**P + mask (as ``exact_index``). For every x
    and action a (flat index k = x * A + a): ``next_x[k]`` the exact successor, ``paper[k]``
    the paper's state index of the successor, ``reward[k]``, ``terminated[k]``,
    ``collided[k]``. The step counter (truncation) is left to the caller. Memory: about
    14 bytes per transition (9.2 M transitions, 130 MB, for one object with P = 11).
    """

    def __init__(self, world: World, chunk: int = 2**18):
        c = world.config
        f_count, cells, p, a = world.fixed_shapes.shape[0], c.n_cells, c.n_points, c.n_actions
        masks = 2**p
        cells_per_chunk = max(1, chunk // (masks * a))
        n = f_count * cells * masks * a
        self.next_x = torch.empty(n, dtype=torch.int32)
        self.paper = torch.empty(n, dtype=torch.int32)
        self.reward = torch.empty(n, dtype=torch.float32)
        self.terminated = torch.empty(n, dtype=torch.bool)
        self.collided = torch.empty(n, dtype=torch.bool)
        dev = world.device
        mask_bits = (torch.arange(masks, device=dev)[:, None] >> torch.arange(p, device=dev)) & 1  # [M, P]
        obj = world.fixed_objects
        for f in range(f_count):  # chunks bound the memory; each chunk is one batched World.step
            for c0 in range(0, cells, cells_per_chunk):
                cell = torch.arange(c0, min(c0 + cells_per_chunk, cells), device=dev)
                b = cell.numel() * masks * a
                cell_b = cell.repeat_interleave(masks * a)
                mask_b = torch.arange(masks, device=dev).repeat_interleave(a).repeat(cell.numel())
                action = torch.arange(a, device=dev).repeat(cell.numel() * masks)

                def rows(t, b=b):
                    return t[None].expand(b, *t.shape)

                state = State(
                    shape=rows(obj["shape"][f]),
                    points=rows(obj["points"][f]),
                    normals=rows(obj["normals"][f]),
                    offsets=rows(obj["offsets"][f]),
                    free=rows(obj["free"][f]),
                    targets=rows(world.fixed_coverable[f]),
                    object_id=torch.full((b,), f, dtype=torch.long, device=dev),
                    position=world.cell_centres[cell_b],
                    cell=cell_b,
                    camera=torch.full((b,), -1, dtype=torch.long, device=dev),
                    covered=mask_bits[mask_b].bool(),
                    n_new=torch.zeros(b, dtype=torch.long, device=dev),
                    t=torch.zeros(b, dtype=torch.long, device=dev),
                )
                out = world.step(state, action)
                k0 = (f * cells + c0) * masks * a
                sl = slice(k0, k0 + b)
                self.next_x[sl] = exact_index(world, out.state).to("cpu", torch.int32)
                self.paper[sl] = paper_index(world, out.state).to("cpu", torch.int32)
                self.reward[sl] = out.reward.to("cpu", torch.float32)
                self.terminated[sl] = out.terminated.cpu()
                self.collided[sl] = out.collided.cpu()

    @staticmethod
    def fits(config: WorldConfig) -> bool:
        return (
            config.fixed
            and config.kinematics == "grid"
            and n_exact_states(config) * config.n_actions <= MAX_TABLE_TRANSITIONS
        )
