"""Exact optima of the continuous-action world restricted to a lattice (continuous.md §6): references from above.

A continuous plan may move anywhere in the square of displacements and look at any angle, so its optimum is
not computable exactly; every lattice of poses inside its rules gives an upper bound. ``Lattice(refine,
cameras)`` is the lattice of positions ``s/2 + j s / refine`` (s the cell size; ``refine`` 1 is the cell
centres) inside the workspace, the moves to every lattice position within the square of displacements
[-s, s]^2 (a move whose segment meets the hull, or that leaves the workspace, stays: continuous.md §3) and
``cameras`` angles evenly spread over the cameras' range. Its optimum is the backward dynamic program of
``deepcov.sim.oracle.backward_dp`` over (position, coverage mask), exact for that lattice, and a plan of it
is a plan of the continuous world: so the continuous optimum is at most it.

- ``Lattice(1, K)`` (the cell centres, the 8 grid moves and stay, the world's K cameras): the lattice plans the
  continuous world allows. The grid oracle of world.md §9 can be shorter: it checks a move's destination only,
  so its plans may pass through a thin part of the object, which the continuous world refuses.
- ``Lattice(2, 9)`` (1 m apart, 25 moves, 9 angles): a nearer estimate of the continuous optimum from above.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from deepcov.sim import geometry
from deepcov.sim.continuous import ContinuousWorld
from deepcov.sim.oracle import backward_dp
from deepcov.sim.world import coverable_points


@dataclass(frozen=True)
class Lattice:
    """Poses of a lattice inside the continuous world: positions ``refine`` per cell side, ``cameras`` angles."""

    refine: int = 1
    cameras: int = 5

    def __post_init__(self):
        if self.refine < 1 or self.cameras < 1:
            raise ValueError(f"a lattice needs refine >= 1 and cameras >= 1 (got {self.refine}, {self.cameras})")

    def positions(self, world: ContinuousWorld) -> torch.Tensor:
        """The lattice's positions [L, 2] (row-major in y), the cell centres among them."""
        c = world.config
        step = c.cell_size / self.refine
        lo = -int((c.cell_size / 2) // step)  # reach x = 0 where the lattice does
        hi = int((c.workspace - c.cell_size / 2) // step + 1e-9)
        axis = c.cell_size / 2 + step * torch.arange(lo, hi + 1, dtype=torch.float64)
        xy = torch.stack(torch.meshgrid(axis, axis, indexing="xy"), -1).reshape(-1, 2)
        return xy.to(world.dtype).to(world.device)

    def angles(self, world: ContinuousWorld) -> torch.Tensor:
        """The camera angles [K], degrees (the world's own K cameras when the counts agree)."""
        if self.cameras == world.config.n_cameras:
            return world.camera_deg
        lo, hi = world.action_low[2].item(), world.action_high[2].item()
        return torch.linspace(lo, hi, self.cameras, dtype=world.dtype, device=world.device)

    def offsets(self, world: ContinuousWorld) -> torch.Tensor:
        """Every displacement between lattice positions inside the square of moves [M, 2], stay first."""
        r = self.refine
        steps = torch.arange(-r, r + 1, device=world.device)
        ij = torch.stack(torch.meshgrid(steps, steps, indexing="xy"), -1).reshape(-1, 2)
        ij = torch.cat([ij[(ij == 0).all(-1)], ij[(ij != 0).any(-1)]])
        return ij.to(world.dtype) * (world.config.cell_size / r)


def lattice_optimal_steps(
    world: ContinuousWorld, shapes: torch.Tensor, start_cells: torch.Tensor, lattice: Lattice = Lattice()
) -> torch.Tensor:
    """Fewest steps of each case (objects ``shapes`` [n, 3] or [n, P, 2], starts at the cell centres
    ``start_cells`` [n]) on ``lattice``, covering the targets the continuous world sets (world.md §7).
    Long [n]: -1 where the lattice cannot cover them within ``max_steps``. One object at a time (memory:
    L * K * 2**P mask indices)."""
    shapes = world.as_objects(shapes)
    pos = lattice.positions(world)  # [L, 2]
    angles = torch.deg2rad(lattice.angles(world))  # [K]
    moves = lattice.offsets(world)  # [M, 2]
    n_pos, k = pos.shape[0], angles.shape[0]
    starts = world.cell_centres[torch.as_tensor(start_cells, device=world.device).long()]  # [n, 2]
    start_index = (torch.cdist(starts.double(), pos.double()).argmin(-1)).tolist()
    out = []
    for i in range(shapes.shape[0]):  # one object's tables at a time
        obj = world.objects(shapes[i : i + 1])
        targets = coverable_points(world.visibility_table(obj["points"]), obj["free"])  # [1, P]
        free = ~geometry.collides(pos[None], obj["normals"], obj["offsets"])  # [1, L]
        views = pos.repeat_interleave(k, 0)  # [L * K, 2]
        seen = world.trace_at(obj["points"].expand(n_pos * k, -1, -1), views, angles.repeat(n_pos))
        table = seen.reshape(1, n_pos, k, -1)
        _, nxt = world.lattice_transitions(obj, pos, moves)  # [1, L, M]
        dist = backward_dp(table, free, targets, nxt, world.config.max_steps)
        out.append(int(dist[0, start_index[i], 0]))
    return torch.tensor(out, dtype=torch.long)
