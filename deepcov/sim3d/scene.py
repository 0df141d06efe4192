"""One mesh made ready for the world (world3d.md §3-§6): its target points, its free cells, and its
visibility table, so that stepping is a lookup.

The table ``visible[c, o, n]`` says whether the camera at cell c with orientation o sees target n: in
view (frustum, range, facing; ``camera.in_view``) and not occluded. Occlusion depends on the cell and the
point only, so one segment per (cell, point) is traced, and only for pairs some orientation has in view.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from deepcov.sim3d import camera, tracer
from deepcov.sim3d.config import World3DConfig
from deepcov.sim3d.mesh import Mesh

GROUND_FACE = 1e-6  # metres: faces lying on z = 0 face the ground and carry no targets
SURFACE_OFFSET = 1e-4  # metres: a target's ray starts this far off the surface, along its normal


def sample_targets(mesh: Mesh, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """n points area-uniform on the surface (faces on the ground left out) and their normals: two [n, 3]."""
    tri = mesh.triangles
    normals = mesh.face_normals
    on_ground = (tri[:, :, 2] < GROUND_FACE).all(axis=1)
    weights = np.where(on_ground, 0.0, mesh.areas)
    rng = np.random.default_rng(seed)
    faces = rng.choice(len(tri), size=n, p=weights / weights.sum())
    r1, r2 = rng.random(n), rng.random(n)
    s = np.sqrt(r1)  # uniform on a triangle: (1 - s, s (1 - r2), s r2)
    t = tri[faces]
    points = (1 - s)[:, None] * t[:, 0] + (s * (1 - r2))[:, None] * t[:, 1] + (s * r2)[:, None] * t[:, 2]
    return points, normals[faces]


def free_cells(triangles: torch.Tensor, centres: torch.Tensor, clearance: float) -> torch.Tensor:
    """bool [C]: cell centres [C, 3] outside the mesh (``tracer.inside``: by the winding number, so overlapping
    shells and open surfaces are handled) and at least ``clearance`` from it (world3d.md §4)."""
    free = tracer.distance_to_surface(centres, triangles) >= clearance
    return free & ~tracer.inside(centres, triangles)


@dataclass(frozen=True, eq=False)
class Scene:
    """A mesh in the world: targets, free cells and visibility, as torch tensors on one device."""

    mesh: Mesh
    points: torch.Tensor  # [N, 3] targets, metres
    normals: torch.Tensor  # [N, 3] unit outward normals
    free: torch.Tensor  # [C] bool
    visible: torch.Tensor  # [C, O, N] bool
    seed: int
    passable: torch.Tensor  # [C, 7] bool: the move can be made (world3d.md §4)

    @property
    def coverable(self) -> torch.Tensor:
        """[N] bool: targets some free cell's camera sees (the 2D world's coverable rule)."""
        return (self.visible & self.free[:, None, None]).any(dim=(0, 1))


def visibility_table(
    config: World3DConfig,
    triangles: torch.Tensor,
    points: torch.Tensor,
    normals: torch.Tensor,
    cameras: torch.Tensor | None = None,
    grow: float = 0.0,
    blocked=None,
) -> torch.Tensor:
    """visible [C, O, N] for cameras [C, 3] (the lattice's centres by default), targets [N, 3] with normals.

    triangles [T, 3, 3]. Every tensor on one device; the result is on it too. ``blocked(starts, ends)``: the
    segment tracer (default deepcov's, ``tracer.segments_blocked`` with ``grow``; ``embree.segment_tracer``).
    """
    device, dtype = points.device, points.dtype
    if cameras is None:
        cameras = camera.cell_centres(config, dtype, device)
    frames = camera.Orientations.of(config, dtype, device)
    seen = camera.in_view(cameras, frames, points, normals, config.max_incidence_deg)
    cell, target = seen.any(dim=1).nonzero(as_tuple=True)  # only pairs some orientation sees need a ray
    starts = points[target] + SURFACE_OFFSET * normals[target]
    if blocked is None:
        hit = tracer.segments_blocked(starts, cameras[cell], triangles, grow=grow)
    else:
        hit = blocked(starts, cameras[cell])
    clear = torch.zeros(seen.shape[0], seen.shape[2], dtype=torch.bool, device=device)
    clear[cell[~hit], target[~hit]] = True
    return seen & clear[:, None]


def make_scene(
    mesh: Mesh, config: World3DConfig, seed: int = 0, device=None, points=None, tracer_name: str = "torch"
) -> Scene:
    """The scene of ``mesh``: ``points`` ([N, 3] and [N, 3] normals) or config.n_points drawn with ``seed``.

    ``tracer_name``: ``torch`` (deepcov's tracer, on ``device``) or ``embree`` (Embree on the CPU, much faster
    on large meshes; the two agree outside a band of rays grazing an edge, world3d.md §10)."""
    if points is None:
        points = sample_targets(mesh, config.n_points, seed)
    pts = torch.as_tensor(points[0], dtype=torch.float32, device=device)
    nrm = torch.as_tensor(points[1], dtype=torch.float32, device=device)
    centres = camera.cell_centres(config, torch.float32, device)
    triangles = torch.as_tensor(mesh.triangles, dtype=torch.float32, device=device)
    free = free_cells(triangles, centres, config.clearance)
    blocked = None
    if tracer_name == "embree":
        from deepcov.sim3d.embree import segment_tracer

        blocked = segment_tracer(triangles)
    elif tracer_name != "torch":
        raise ValueError(f"tracer {tracer_name!r}: torch or embree")
    table = visibility_table(config, triangles, pts, nrm, centres, blocked=blocked)
    return Scene(mesh, pts, nrm, free, table, seed, passable_moves(config, triangles, centres, free, blocked))


def passable_moves(
    config: World3DConfig, triangles: torch.Tensor, centres: torch.Tensor, free: torch.Tensor, blocked=None
):
    """[C, 7] bool: a move can be made when it stays on the lattice, from a free cell to a free cell, and the
    segment between the two centres crosses no triangle (no walking through a wall thinner than a cell)."""
    nxt = camera.neighbours(config, centres.device)
    to = nxt.clamp(min=0)
    ok = (nxt >= 0) & free[:, None] & free[to]
    src, move = ok.nonzero(as_tuple=True)
    dst = to[src, move]
    crossing = src != dst  # "stay" crosses nothing
    trace = blocked or (lambda a, b: tracer.segments_blocked(a, b, triangles))
    hit = torch.zeros_like(crossing)
    hit[crossing] = trace(centres[src[crossing]], centres[dst[crossing]])
    ok[src[hit], move[hit]] = False
    return ok
