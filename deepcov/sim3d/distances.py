"""Fewest steps between poses (world3d.md §8): a move and a camera change happen in the same step, so the
steps from pose (c, o) to pose (c', o') are max(cell steps c -> c' through free cells, orientation steps
o -> o'), where the orientation steps are max(pan steps around the circle, tilt levels, 1 if the zoom
differs).
"""

from __future__ import annotations

import numpy as np
import torch

from deepcov.sim3d.config import World3DConfig

FAR = 1 << 20  # steps to a cell that cannot be reached


def orientation_steps(config: World3DConfig, device=None) -> torch.Tensor:
    """[O, O] long: steps from one orientation to another."""
    pans = torch.arange(config.pan_steps)
    tilts = torch.arange(len(config.tilts_deg))
    zooms = torch.arange(config.n_zooms)
    p, t, z = (x.reshape(-1) for x in torch.meshgrid(pans, tilts, zooms, indexing="ij"))
    dp = (p[:, None] - p[None]).abs()
    dp = torch.minimum(dp, config.pan_steps - dp)
    dt = (t[:, None] - t[None]).abs()
    dz = (z[:, None] != z[None]).long()
    return torch.maximum(torch.maximum(dp, dt), dz).to(device)


def _free_graph(next_cell: torch.Tensor, passable: torch.Tensor):
    """The moves that can be made as a SciPy sparse graph, and which cells are free (numpy)."""
    from scipy.sparse import csr_matrix

    nxt, valid = next_cell.cpu().numpy(), passable.cpu().numpy()
    ok = valid[:, 0]  # "stay" can be made exactly from the free cells
    rows = np.broadcast_to(np.arange(len(ok))[:, None], nxt.shape)[valid]
    return csr_matrix((np.ones(len(rows)), (rows, nxt[valid])), shape=(len(ok), len(ok))), ok


def components(next_cell: torch.Tensor, passable: torch.Tensor) -> torch.Tensor:
    """[C] long: a label per cell, equal for free cells that reach each other (-1 for cells not free)."""
    from scipy.sparse.csgraph import connected_components

    graph, ok = _free_graph(next_cell, passable)
    _, labels = connected_components(graph, directed=False)
    return torch.as_tensor(np.where(ok, labels, -1), device=passable.device)


def cell_steps(next_cell: torch.Tensor, passable: torch.Tensor) -> torch.Tensor:
    """[C, C] long: fewest moves between free cells (``FAR`` where unreachable or a cell is not free).

    next_cell [C, 7] (``camera.neighbours``), passable [C, 7] bool (``World3D.passable`` of one scene; moves
    are symmetric). Breadth-first search by SciPy's csgraph.
    """
    from scipy.sparse.csgraph import shortest_path

    graph, ok = _free_graph(next_cell, passable)
    steps = shortest_path(graph, unweighted=True, directed=False)
    steps[~ok] = np.inf
    steps[:, ~ok] = np.inf
    return torch.as_tensor(np.where(np.isinf(steps), FAR, steps).astype(np.int64), device=passable.device)


def pose_steps(cells: torch.Tensor, orients: torch.Tensor, from_cell, from_orient) -> torch.Tensor:
    """[C, O] long: steps from the pose (from_cell, from_orient) to every pose."""
    return torch.maximum(cells[from_cell][:, None], orients[from_orient][None])
