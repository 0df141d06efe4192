"""Procedural mesh families (world3d.md §2): watertight meshes standing on the ground, made by manifold3d.

Each family draws its sizes from a seeded generator and turns the result by a random angle about z, so
one (family, seed) is one mesh, the same on every machine. Self-occlusion is the point of each: courtyards
hide their inner walls, arches their underside, rings the inside of the hole, L and U blocks their inner
corners. Sizes keep every mesh inside x, y in [-1.45, 1.45] m and z in [0, 2.05] m (a courtyard's
corners reach 1.42 m from the axis once turned; a ring stands up to 2 (0.8 + 0.22) m tall).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from deepcov.sim3d.config import World3DConfig
from deepcov.sim3d.mesh import Mesh, MeshError, check_mesh


def _manifold():
    try:
        import manifold3d
    except ImportError:
        raise MeshError("mesh families need manifold3d: pip install 'deepcov[3d]'") from None
    return manifold3d


def _box(m, size, corner=(0.0, 0.0, 0.0)):
    return m.Manifold.cube(list(size)).translate(list(corner))


def _block(m, rng):
    """An L or U: a long wing with one or two wings at right angles."""
    length, depth, height = rng.uniform(1.4, 2.0), rng.uniform(0.45, 0.7), rng.uniform(0.5, 1.2)
    wing = rng.uniform(0.6, 1.1)
    shape = _box(m, (length, depth, height), (-length / 2, -depth / 2, 0))
    ends = [-length / 2] if rng.random() < 0.5 else [-length / 2, length / 2 - depth]
    for x in ends:
        shape = shape + _box(m, (depth, wing, height), (x, depth / 2 - 0.01, 0))
    return shape


def _courtyard(m, rng):
    """A block around an open courtyard."""
    sx, sy, height = rng.uniform(1.4, 2.0), rng.uniform(1.4, 2.0), rng.uniform(0.5, 1.0)
    wall = rng.uniform(0.3, 0.45)
    outer = _box(m, (sx, sy, height), (-sx / 2, -sy / 2, 0))
    return outer - _box(m, (sx - 2 * wall, sy - 2 * wall, height), (-sx / 2 + wall, -sy / 2 + wall, 0.2))


def _tower(m, rng):
    """A tall prism on a low base, with a pointed roof."""
    sides = int(rng.integers(5, 13))
    radius, height = rng.uniform(0.3, 0.5), rng.uniform(1.0, 1.5)
    base = rng.uniform(0.9, 1.3)
    shape = _box(m, (base, base, 0.3), (-base / 2, -base / 2, 0))
    shape = shape + m.Manifold.cylinder(height, radius, radius, sides)
    roof = m.Manifold.cylinder(rng.uniform(0.2, 0.35), radius * 1.15, 0.0, sides).translate([0, 0, height])
    return shape + roof


def _arch(m, rng):
    """A bridge: a block with a passage through it at ground level."""
    length, depth, height = rng.uniform(1.6, 2.2), rng.uniform(0.5, 0.9), rng.uniform(0.8, 1.3)
    span, clear = rng.uniform(0.6, 1.0), rng.uniform(0.45, 0.65) * height
    body = _box(m, (length, depth, height), (-length / 2, -depth / 2, 0))
    return body - _box(m, (span, depth + 0.2, clear), (-span / 2, -depth / 2 - 0.1, -0.1))


def _ring(m, rng):
    """A torus standing on its rim."""
    major, minor = rng.uniform(0.6, 0.8), rng.uniform(0.12, 0.22)
    circle = m.CrossSection.circle(minor, 16).translate([major, 0])
    torus = m.Manifold.revolve(circle, 32).rotate([90, 0, 0])
    return torus.translate([0, 0, major + minor])


def _blob(m, rng):
    """A sphere bent by a few random low-frequency waves, resting on the ground."""
    radius = rng.uniform(0.6, 0.8)
    waves = rng.normal(0, 1, size=(3, 3))
    phases = rng.uniform(0, 2 * math.pi, size=3)
    amplitude = rng.uniform(0.12, 0.22)

    def warp(p):
        x, y, z = p
        d = np.array([x, y, z]) / radius
        bump = sum(math.sin(float(waves[k] @ d) * 2 + phases[k]) for k in range(3)) / 3
        s = 1 + amplitude * bump
        return [x * s, y * s, z * s * 0.9]

    return m.Manifold.sphere(radius, 40).warp(warp)


def _house(m, rng):
    """A block with a gable roof."""
    sx, sy, walls = rng.uniform(1.2, 1.9), rng.uniform(0.9, 1.4), rng.uniform(0.5, 0.9)
    ridge = rng.uniform(0.35, 0.6)
    body = _box(m, (sx, sy, walls), (-sx / 2, -sy / 2, 0))
    gable = m.CrossSection([[(-sy / 2, 0.0), (sy / 2, 0.0), (0.0, ridge)]])
    roof = m.Manifold.extrude(gable, sx).rotate([90, 0, 90]).translate([-sx / 2, 0, walls])
    return body + roof


FAMILIES: dict[str, Callable] = {
    "block": _block,
    "courtyard": _courtyard,
    "tower": _tower,
    "arch": _arch,
    "ring": _ring,
    "blob": _blob,
    "house": _house,
}


def family_mesh(family: str, seed: int, config: World3DConfig | None = None) -> Mesh:
    """The mesh of ``family`` drawn with ``seed``: turned about z by a random angle, standing on z = 0."""
    if family not in FAMILIES:
        raise MeshError(f"unknown mesh family {family!r} (known: {', '.join(FAMILIES)})")
    m = _manifold()
    rng = np.random.default_rng([seed, sorted(FAMILIES).index(family)])
    shape = FAMILIES[family](m, rng).rotate([0, 0, float(rng.uniform(0, 360))])
    box = shape.bounding_box()  # (x0, y0, z0, x1, y1, z1): centred in x and y, standing on z = 0
    mesh = shape.translate([-(box[0] + box[3]) / 2, -(box[1] + box[4]) / 2, -box[2]]).to_mesh()
    vertices = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3]
    faces = np.asarray(mesh.tri_verts, dtype=np.int64)
    return check_mesh(vertices, faces, config or World3DConfig(), name=f"{family}:{seed}")
