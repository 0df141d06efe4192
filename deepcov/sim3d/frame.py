"""A user's mesh in the world's frame and back (docs/plan.md): units, the up axis, and ``fit``.

The world is metres, z up, the object standing on z = 0 inside the workspace (world3d.md §1). A mesh file has
its own units and up axis and stands anywhere. ``MeshFrame`` is the similarity that takes the file's
coordinates into the world's, ``world = scale * R @ file + offset`` (R a rotation: the identity for z up,
(x, y, z) -> (x, -z, y) for y up), and back, so a plan made in the world is handed out in the file's frame and
units. Without ``fit`` the scale is the unit's size in metres and nothing moves: the mesh must fit the
workspace as it is. With ``fit`` the mesh is scaled and placed like the procedural families: its footprint
centred on the origin, its lowest point on the ground, its largest horizontal half-extent at most
``FIT_HALF_WIDTH`` of the workspace's and its height at most ``FIT_HEIGHT`` of the workspace's (a margin all
round for the camera), so the default lattice of 10 x 10 x 5 cells spans it as it spans the families.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from deepcov.sim3d.config import World3DConfig
from deepcov.sim3d.mesh import MIN_AREA, MeshError, check_mesh, read_mesh_file

UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
UP_AXES = ("z", "y")
FIT_HALF_WIDTH = 0.5  # of the workspace's half width: the families reach 0.3-0.5 of it
FIT_HEIGHT = 0.7  # of the workspace's height: the families reach 0.3-0.76 of it

_ROTATIONS = {
    "z": np.eye(3),
    # y up: file (x, y, z) -> world (x, -z, y), a proper rotation (+90 degrees about x)
    "y": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]),
}


@dataclass(frozen=True)
class MeshFrame:
    """world = scale * rotation @ file + offset; ``units`` and ``up`` name the file's frame."""

    units: str
    up: str
    scale: float
    offset: tuple[float, float, float]

    @property
    def rotation(self) -> np.ndarray:
        return _ROTATIONS[self.up]

    def to_world(self, points) -> np.ndarray:
        """[..., 3] file coordinates -> world metres."""
        return self.scale * np.asarray(points, dtype=np.float64) @ self.rotation.T + np.asarray(self.offset)

    def from_world(self, points) -> np.ndarray:
        """[..., 3] world metres -> file coordinates."""
        return (np.asarray(points, dtype=np.float64) - np.asarray(self.offset)) @ self.rotation / self.scale

    def direction_from_world(self, vectors) -> np.ndarray:
        """[..., 3] world directions -> file directions (unit vectors stay unit: the map is a similarity)."""
        return np.asarray(vectors, dtype=np.float64) @ self.rotation

    def direction_to_world(self, vectors) -> np.ndarray:
        return np.asarray(vectors, dtype=np.float64) @ self.rotation.T

    def length_from_world(self, length: float) -> float:
        return float(length) / self.scale

    def length_to_world(self, length: float) -> float:
        return float(length) * self.scale


def make_frame(vertices: np.ndarray, units: str, up: str, fit: bool, config: World3DConfig) -> MeshFrame:
    """The frame of a mesh with ``vertices`` (file coordinates): see the module docstring."""
    if units not in UNITS:
        raise MeshError(f"units {units!r}: one of {', '.join(UNITS)}")
    if up not in UP_AXES:
        raise MeshError(f"up axis {up!r}: one of {', '.join(UP_AXES)}")
    metres = UNITS[units]
    if not fit:
        return MeshFrame(units, up, metres, (0.0, 0.0, 0.0))
    rotated = vertices @ _ROTATIONS[up].T
    lo, hi = rotated.min(axis=0), rotated.max(axis=0)
    half = max(hi[0] - lo[0], hi[1] - lo[1]) / 2
    height = hi[2] - lo[2]
    limits = [FIT_HALF_WIDTH * config.half_width / half if half > 0 else np.inf]
    limits.append(FIT_HEIGHT * config.height / height if height > 0 else np.inf)
    scale = float(min(limits))
    if not np.isfinite(scale):
        raise MeshError("the mesh has no extent to fit (all its vertices coincide)")
    centre = (lo + hi) / 2
    offset = (-scale * centre[0], -scale * centre[1], -scale * lo[2])
    return MeshFrame(units, up, scale, tuple(float(v) for v in offset))


@dataclass(frozen=True)
class MeshReport:
    """What reading a user's mesh changed: faces dropped as degenerate (area below MIN_AREA in the world) or as
    repeats of another face (the same three corners), and the shells (connected parts) left."""

    triangles: int
    degenerate_dropped: int
    duplicates_dropped: int
    shells: int
    closed: bool


def read_user_mesh(path: str | Path, config: World3DConfig, units: str = "m", up: str = "z", fit: bool = False):
    """A mesh file (OBJ, PLY, STL, GLB, ...) in the world's frame: ``(Mesh, MeshFrame, MeshReport)``.

    Corners at the same place are joined, degenerate and repeated faces dropped (counted in the report); the
    rest is ``check_mesh``'s (MeshError, one line), with the hint to ``--fit`` when the mesh does not fit.
    """
    vertices, faces = read_mesh_file(path)
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    if not np.isfinite(vertices).all():
        raise MeshError(f"{path}: {int((~np.isfinite(vertices).all(axis=1)).sum())} vertices are not finite")
    frame = make_frame(vertices, units, up, fit, config)
    world = frame.to_world(vertices)
    # corners at exactly the same place are one vertex (STL stores every triangle's corners apart)
    world, inverse = np.unique(world, axis=0, return_inverse=True)
    faces = inverse.reshape(-1)[faces]
    t = world[faces]
    area = 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)
    keep = area >= MIN_AREA
    degenerate = int((~keep).sum())
    faces = faces[keep]
    _, first = np.unique(np.sort(faces, axis=1), axis=0, return_index=True)
    duplicates = len(faces) - len(first)
    faces = faces[np.sort(first)]
    if len(faces) == 0:
        raise MeshError(f"{path}: every face is degenerate")
    try:
        mesh = check_mesh(world, faces, config, name=str(path))
    except MeshError as err:
        misplaced = "does not fit" in str(err) or "below the ground" in str(err)
        hint = " (--fit scales and places it in the workspace)" if misplaced and not fit else ""
        if "triangles; at most" in str(err):
            hint = " (simplify it first, e.g. trimesh's simplify_quadric_decimation)"
        raise MeshError(f"{err}{hint}") from None
    shells = len(mesh.to_trimesh().split(only_watertight=False))
    return mesh, frame, MeshReport(len(faces), degenerate, duplicates, shells, mesh.closed)
