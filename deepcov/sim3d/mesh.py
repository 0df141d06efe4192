"""Triangle meshes: checked once where they come in, from a family or a file (world3d.md §2).

A mesh is used as given (never moved or scaled); one that is not finite, has degenerate triangles, is too
large or does not fit the workspace is refused with a ``MeshError`` naming what is wrong, in one line.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from deepcov.sim3d.config import World3DConfig

MAX_TRIANGLES = 200_000
MIN_AREA = 1e-10  # square metres: smaller triangles are degenerate
GROUND_TOLERANCE = 1e-6  # metres below z = 0 still counted as standing on the ground
MESH_SUFFIXES = (".obj", ".stl", ".ply", ".off", ".glb", ".gltf")


class MeshError(ValueError):
    """A mesh deepcov refuses (the message is one line naming the mesh and the defect)."""


@dataclass(frozen=True, eq=False)
class Mesh:
    """vertices [V, 3] float64 metres, faces [F, 3] int64 (counter-clockwise seen from outside), and a name."""

    vertices: np.ndarray
    faces: np.ndarray
    name: str = "mesh"

    @property
    def triangles(self) -> np.ndarray:
        """[F, 3, 3] the corners of every face."""
        return self.vertices[self.faces]

    @property
    def areas(self) -> np.ndarray:
        t = self.triangles
        return 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)

    @property
    def face_normals(self) -> np.ndarray:
        t = self.triangles
        n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        return n / np.linalg.norm(n, axis=1, keepdims=True)

    @property
    def closed(self) -> bool:
        """Watertight: every edge is shared by exactly two faces, once in each direction."""
        edges = np.concatenate([self.faces[:, [0, 1]], self.faces[:, [1, 2]], self.faces[:, [2, 0]]])
        directed = {tuple(e) for e in edges.tolist()}
        return len(directed) == len(edges) and all((b, a) in directed for a, b in directed)

    def to_trimesh(self):
        trimesh = require_trimesh()
        return trimesh.Trimesh(self.vertices, self.faces, process=False)


def require_trimesh():
    try:
        import trimesh
    except ImportError:
        raise MeshError("meshes need trimesh: pip install 'deepcov[3d]'") from None
    return trimesh


def check_mesh(vertices, faces, config: World3DConfig, name: str = "mesh") -> Mesh:
    """The mesh as a ``Mesh``, or ``MeshError`` with the first thing wrong with it."""
    try:
        v = np.asarray(vertices, dtype=np.float64)
        f = np.asarray(faces)
    except (TypeError, ValueError) as err:
        raise MeshError(f"{name}: vertices and faces must be numeric arrays ({err})") from None
    if v.ndim != 2 or v.shape[1] != 3 or len(v) < 3:
        raise MeshError(f"{name}: vertices must be [V, 3] with V >= 3, got shape {list(v.shape)}")
    if f.ndim != 2 or f.shape[1] != 3 or len(f) < 1:
        raise MeshError(f"{name}: faces must be triangles [F, 3] with F >= 1, got shape {list(f.shape)}")
    if not np.issubdtype(f.dtype, np.integer):
        raise MeshError(f"{name}: face indices must be integers, got {f.dtype}")
    if len(f) > MAX_TRIANGLES:
        raise MeshError(f"{name}: {len(f)} triangles; at most {MAX_TRIANGLES}")
    bad = ~np.isfinite(v).all(axis=1)
    if bad.any():
        raise MeshError(f"{name}: {int(bad.sum())} vertices are not finite (first: vertex {int(np.argmax(bad))})")
    if f.min() < 0 or f.max() >= len(v):
        raise MeshError(f"{name}: face indices must be in [0, {len(v) - 1}], found {int(f.min())}..{int(f.max())}")
    mesh = Mesh(v, f.astype(np.int64), name)
    small = mesh.areas < MIN_AREA
    if small.any():
        raise MeshError(f"{name}: {int(small.sum())} degenerate triangles (first: face {int(np.argmax(small))})")
    lo, hi = v.min(axis=0), v.max(axis=0)
    w, h = config.half_width, config.height
    if lo[2] < -GROUND_TOLERANCE:
        raise MeshError(f"{name}: goes below the ground plane (lowest z = {lo[2]:.4g} m)")
    if min(lo[0], lo[1]) < -w or max(hi[0], hi[1]) > w or hi[2] > h:
        box = f"x, y in [{-w}, {w}], z in [0, {h}]"
        raise MeshError(f"{name}: does not fit the workspace ({box}); its bounds are {_bounds(lo, hi)}")
    return mesh


def _bounds(lo, hi) -> str:
    return "[" + ", ".join(f"{a:.3g}..{b:.3g}" for a, b in zip(lo, hi, strict=True)) + "]"


def read_mesh_file(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """The vertices [V, 3] and triangles [F, 3] of a mesh file (OBJ, STL, PLY, OFF, GLB, glTF through trimesh;
    a scene joined into one mesh), as stored; MeshError (one line) for a missing, foreign or empty file."""
    path = Path(path)
    if not path.is_file():
        raise MeshError(f"{path}: no such mesh file")
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise MeshError(f"{path}: not a mesh file (expected one of {', '.join(MESH_SUFFIXES)})")
    trimesh = require_trimesh()
    try:
        loaded = trimesh.load(path, force="mesh", process=False)
    except Exception as err:  # trimesh raises many types on a corrupt file
        raise MeshError(f"{path}: cannot be read as a mesh ({type(err).__name__}: {str(err)[:120]})") from None
    vertices = getattr(loaded, "vertices", None)
    faces = getattr(loaded, "faces", None)
    if vertices is None or faces is None or len(faces) == 0:
        raise MeshError(f"{path}: holds no triangles")
    return np.asarray(vertices), np.asarray(faces)


def load_mesh(path: str | Path, config: World3DConfig) -> Mesh:
    """A mesh file, used as given, checked by ``check_mesh``."""
    vertices, faces = read_mesh_file(path)
    return _join_corners(check_mesh(vertices, faces, config, name=str(path)))


def _join_corners(mesh: Mesh) -> Mesh:
    """The mesh with corners at exactly the same place made one vertex (in order of first use): STL stores
    every triangle's corners apart, and a closed surface must be known as closed (``Mesh.closed``, and with it
    the inside test of the free cells). Nothing moves."""
    _, first, inverse = np.unique(mesh.vertices, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return Mesh(mesh.vertices[first[order]], rank[inverse.reshape(-1)][mesh.faces], mesh.name)
