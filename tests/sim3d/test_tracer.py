"""The batched tracer (deepcov/sim3d/tracer.py): hand-built walls and frames, a scalar Moller-Trumbore
reference on random rays, the box culling against the dense test, and Embree (the independent tracer,
through embreex, the library trimesh's ``RayMeshIntersector`` wraps) on meshes of every family.

The tolerance band. A ray that grazes an edge or a corner may be called either way by two correct tracers
in floating point. deepcov's answer at ``grow=+EPS`` and at ``grow=-EPS`` (every triangle widened or shrunk
by EPS in barycentric coordinates) brackets such rays: where the two differ, the ray is in the band. So is a
segment whose start or end lies within EPS of the surface (the tracers' ends are open and closed). Outside
the band, every answer must agree.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from deepcov.sim3d import tracer
from deepcov.sim3d.families import FAMILIES, family_mesh

EPS = 1e-5  # the band of the float32 checks against Embree, barycentric and metres
EPS64 = 1e-9  # the band of the float64 check against the scalar reference


def quad(a, b, c, d) -> list:
    """Two triangles a-b-c, a-c-d (corners counter-clockwise seen from the side they face)."""
    return [[a, b, c], [a, c, d]]


def wall(x: float, y0: float, y1: float, z0: float, z1: float) -> list:
    """The rectangle x = const, y in [y0, y1], z in [z0, z1], facing -x."""
    return quad((x, y0, z0), (x, y0, z1), (x, y1, z1), (x, y1, z0))


def frame(x: float, outer: float, inner: float, zc: float) -> list:
    """A square frame in the plane x = const around (y, z) = (0, zc): a hole of half-size ``inner`` in a square
    of half-size ``outer`` (four rectangles, eight triangles)."""
    return (
        wall(x, -outer, outer, zc + inner, zc + outer)
        + wall(x, -outer, outer, zc - outer, zc - inner)
        + wall(x, -outer, -inner, zc - inner, zc + inner)
        + wall(x, inner, outer, zc - inner, zc + inner)
    )


def t(values, dtype=torch.float64, device="cpu") -> torch.Tensor:
    return torch.tensor(values, dtype=dtype, device=device)


def blocked(starts, ends, triangles, device="cpu", dtype=torch.float64, grow=0.0) -> list[bool]:
    s, e, tri = t(starts, dtype, device), t(ends, dtype, device), t(triangles, dtype, device)
    return tracer.segments_blocked(s, e, tri, grow=grow).cpu().tolist()


# ---------------------------------------------------------------------------------------------- hand-built


def test_a_wall_blocks_the_segments_through_it_and_no_other(device):
    w = wall(0.0, -1.0, 1.0, 0.0, 2.0)
    starts = [(-1, 0, 1), (-1, 0, 1), (-1, 0, 1), (1, 0.5, 0.5), (-1, 1.5, 1), (-1, 0, 1), (-1, 0, 1), (-1, 0, 1)]
    ends = [
        (1, 0, 1),
        (-0.1, 0, 1),
        (1, 1.5, 1),
        (-1, -0.5, 1.5),
        (1, 1.5, 1),
        (1, 0, 2.5),
        (1, 1.9, 2.9),
        (1, 2.1, 3.1),
    ]
    # where each crosses x = 0: (y, z) = (0, 1); stops short at x = -0.1; (0.75, 1); from behind (the wall is
    # two-sided), (0, 1); beside it, (1.5, 1); (0, 1.75); (0.95, 1.95) inside the corner (1, 2); (1.05, 2.05) past it
    expected = [True, False, True, True, False, True, True, False]
    assert blocked(starts, ends, w, device) == expected
    assert blocked(starts, ends, [], device) == [False] * len(starts)  # no triangles: nothing is blocked


def test_a_segment_ending_on_the_wall_or_lying_in_its_plane_is_not_blocked(device):
    w = wall(0.0, -1.0, 1.0, 0.0, 2.0)
    # open segment: an end on the plane does not cross it; a segment inside the plane crosses nothing
    assert blocked([(-1, 0, 1), (0, -0.5, 1)], [(0, 0, 1), (0, 0.5, 1)], w, device) == [False, False]
    # unbounded rays: only the ones pointing at the wall
    o = t([(-1, 0, 1), (-1, 0, 1), (1, 0, 1)], device=device)
    d = t([(1, 0, 0), (-1, 0, 0), (-1, 0.2, 0)], device=device)
    assert tracer.any_hit(o, d, math.inf, t(w, device=device)).tolist() == [True, False, True]
    # t_max per ray
    assert tracer.any_hit(o, d, t([0.5, 5.0, 1.5], device=device), t(w, device=device)).tolist() == [False, False, True]


def test_a_ring_is_seen_through_its_hole(device):
    ring = frame(0.0, outer=1.0, inner=0.4, zc=1.0)  # hole: y, z - 1 in (-0.4, 0.4)
    starts = [(-2, 0, 1), (-2, 0.3, 1.3), (-2, 0, 1), (-2, 0.7, 1), (-2, 0, 1.8), (-2, 0, 1)]
    ends = [(2, 0, 1), (2, 0.3, 1.3), (2, 0, 0.5), (2, 0.7, 1), (2, 0, 1.8), (2, 1.6, 1)]
    # the axis; parallel through the hole's corner region; crosses x = 0 at z = 0.75 (hole); through the
    # frame's side; through the top bar; crosses x = 0 at y = 0.8 (the side bar)
    assert blocked(starts, ends, ring, device) == [False, False, False, True, True, True]


def test_a_torus_family_mesh_is_seen_through_its_hole():
    mesh = family_mesh("ring", 0)
    tri = torch.tensor(mesh.triangles)
    centre = torch.tensor(mesh.vertices.mean(0))  # the hole's centre (the ring is symmetric)
    # the ring's axis is the normal of the plane it stands in: the smallest principal direction
    _, _, vh = np.linalg.svd(mesh.vertices - mesh.vertices.mean(0))
    axis = torch.tensor(vh[2])
    through_hole = tracer.segments_blocked((centre - 2 * axis)[None], (centre + 2 * axis)[None], tri)
    radial = torch.tensor(vh[0])  # in the ring's plane: the segment parallel to the axis through the tube
    r = float(np.abs((mesh.vertices - mesh.vertices.mean(0)) @ vh[0]).max())  # outer radius
    tube = centre + radial * (r - 0.1)
    through_tube = tracer.segments_blocked((tube - 2 * axis)[None], (tube + 2 * axis)[None], tri)
    assert through_hole.tolist() == [False] and through_tube.tolist() == [True]


def test_winding_numbers_of_overlapping_shells_open_boxes_and_sheets():
    """By hand: 1 inside a box and 0 outside, 2 where two boxes overlap (parity says outside there), 5/6 at the
    centre of a cube without its lid (five faces each subtend a sixth of the sphere), and never above 1/2 beside
    a lone square sheet (at most a hemisphere)."""
    trimesh = pytest.importorskip("trimesh")
    a = trimesh.creation.box((2.0, 2.0, 2.0))
    b = trimesh.creation.box((2.0, 2.0, 2.0)).apply_translation((1.0, 0.0, 0.0))
    two = torch.tensor(np.concatenate([a.triangles, b.triangles]))
    probe = torch.tensor([(0.5, 0.0, 0.0), (-0.5, 0.0, 0.0), (1.5, 0.0, 0.0), (3.0, 0.0, 0.0)], dtype=torch.float64)
    np.testing.assert_allclose(tracer.winding_number(probe, two), [2, 1, 1, 0], atol=1e-9)
    assert tracer.inside(probe, two).tolist() == [True, True, True, False]
    lid = np.isclose(a.triangles[:, :, 2], 1.0).all(axis=1)
    open_box = torch.tensor(a.triangles[~lid])
    centre = torch.zeros(1, 3, dtype=torch.float64)
    np.testing.assert_allclose(tracer.winding_number(centre, open_box), [5 / 6], atol=1e-9)
    sheet = torch.tensor(a.triangles[lid])
    near = torch.tensor([(0.0, 0.0, 0.999), (0.0, 0.0, 1.001), (0.9, 0.9, 0.99)], dtype=torch.float64)
    assert (tracer.winding_number(near, sheet).abs() <= 0.5).all() and not tracer.inside(near, sheet).any()


# ------------------------------------------------------------------------------- scalar Moller-Trumbore


def moller_trumbore(o, d, t_max, tri) -> tuple[bool, float]:
    """Whether the ray o + s d meets the triangle for s in (0, t_max), in plain Python floats; and how far
    the crossing is from the triangle's edges (its smallest barycentric coordinate; -1 when parallel)."""

    def sub(a, b):
        return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]

    def dot(a, b):
        return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]

    def cross(a, b):
        return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]

    v0, v1, v2 = tri
    e1, e2 = sub(v1, v0), sub(v2, v0)
    p = cross(d, e2)
    det = dot(e1, p)
    if abs(det) < 1e-14:
        return False, -1.0
    s = sub(o, v0)
    u = dot(s, p) / det
    q = cross(s, e1)
    v = dot(d, q) / det
    along = dot(e2, q) / det
    inside = min(u, v, 1 - u - v)
    return inside >= 0 and 0 < along < t_max, inside if 0 < along < t_max else -1.0


def random_rays(rng, triangles: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """n segments: half aimed at a point near a random triangle (barycentric coordinates in [-0.2, 1.2]) and
    running 0.5x to 1.5x of the way there, half entirely random in [-2, 2]^3."""
    starts = rng.uniform(-2, 2, size=(n, 3))
    k = rng.integers(len(triangles), size=n)
    b = rng.uniform(-0.2, 1.2, size=(n, 2))
    tri = triangles[k]
    aim = tri[:, 0] + b[:, :1] * (tri[:, 1] - tri[:, 0]) + b[:, 1:] * (tri[:, 2] - tri[:, 0])
    ends = starts + rng.uniform(0.5, 1.5, size=(n, 1)) * (aim - starts)
    wild = rng.random(n) < 0.5
    ends[wild] = rng.uniform(-2, 2, size=(int(wild.sum()), 3))
    return starts, ends


@settings(max_examples=25)
@given(st.integers(0, 2**32 - 1), st.integers(1, 12))
def test_any_hit_matches_a_scalar_moller_trumbore_reference(seed, n_triangles):
    rng = np.random.default_rng(seed)
    triangles = rng.uniform(-1.5, 1.5, size=(n_triangles, 3, 3))
    starts, ends = random_rays(rng, triangles, 64)
    d = ends - starts
    ours = [tracer.segments_blocked(t(starts), t(ends), t(triangles), grow=g).tolist() for g in (0, EPS64, -EPS64)]
    for i in range(len(starts)):
        hits = [moller_trumbore(starts[i].tolist(), d[i].tolist(), 1.0, tri.tolist()) for tri in triangles]
        reference = any(h for h, _ in hits)
        graze = ours[1][i] != ours[2][i] or any(abs(m) < 1e-7 for _, m in hits)
        if not graze:
            assert ours[0][i] == reference, f"ray {i}: deepcov {ours[0][i]}, Moller-Trumbore {reference}"


def test_growing_the_triangles_only_adds_hits():
    rng = np.random.default_rng(3)
    triangles = rng.uniform(-1.5, 1.5, size=(40, 3, 3))
    starts, ends = random_rays(rng, triangles, 4000)
    args = t(starts, torch.float32), t(ends, torch.float32), t(triangles, torch.float32)
    small, exact, large = (tracer.segments_blocked(*args, grow=g) for g in (-EPS, 0.0, EPS))
    assert not (small & ~exact).any() and not (exact & ~large).any()
    assert (small != large).float().mean() < 0.01


# ------------------------------------------------------------------------------------------ box culling


@pytest.mark.parametrize("grow", [0.0, 1e-3, -1e-3])
def test_box_culling_gives_the_dense_answer(monkeypatch, grow):
    mesh = family_mesh("ring", 1)  # 1024 triangles: any_hit culls by boxes
    assert len(mesh.faces) > tracer.CULL_ABOVE
    rng = np.random.default_rng(0)
    starts, ends = random_rays(rng, mesh.triangles, 3000)
    args = t(starts, torch.float32), t(ends - starts, torch.float32), 1.0, t(mesh.triangles, torch.float32)
    culled = tracer.any_hit(*args, grow=grow)
    monkeypatch.setattr(tracer, "CULL_ABOVE", 1 << 30)
    dense = tracer.any_hit(*args, grow=grow)
    assert torch.equal(culled, dense)
    assert 0.2 < float(dense.float().mean()) < 0.8  # the rays test both answers


def test_the_same_answers_on_cuda_as_on_cpu(device):
    mesh = family_mesh("blob", 0)
    rng = np.random.default_rng(1)
    starts, ends = random_rays(rng, mesh.triangles, 2000)
    cpu = blocked(starts, ends, mesh.triangles, "cpu", torch.float32)
    here = blocked(starts, ends, mesh.triangles, device, torch.float32)
    wide = blocked(starts, ends, mesh.triangles, "cpu", torch.float32, EPS)
    narrow = blocked(starts, ends, mesh.triangles, "cpu", torch.float32, -EPS)
    assert all(a == b or w != n for a, b, w, n in zip(cpu, here, wide, narrow, strict=True))


# ----------------------------------------------------------------------------------------------- Embree


def embree_blocked(triangles: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """Embree's answer: does the segment start -> end meet a triangle (t in [0, 1] along end - start)."""
    from deepcov.sim3d.embree import embree_segments_blocked

    return embree_segments_blocked(triangles, starts, ends)


def table_segments(mesh, rng, n_points: int = 48) -> tuple[np.ndarray, np.ndarray]:
    """The segments a visibility table traces: from surface points (lifted along their normals as
    scene.py lifts them) to every lattice cell centre; and as many random segments around the mesh."""
    from deepcov.sim3d import camera, scene
    from deepcov.sim3d.config import World3DConfig

    points, normals = scene.sample_targets(mesh, n_points, int(rng.integers(1 << 30)))
    centres = camera.cell_centres(World3DConfig(), torch.float64).numpy()
    starts = np.repeat(points + scene.SURFACE_OFFSET * normals, len(centres), axis=0)
    ends = np.tile(centres, (n_points, 1))
    lo, hi = mesh.vertices.min(0) - 0.3, mesh.vertices.max(0) + 0.3
    extra = rng.uniform(lo, hi, size=(2, len(starts) // 4, 3))
    return np.concatenate([starts, extra[0]]), np.concatenate([ends, extra[1]])


@pytest.mark.parametrize("family", list(FAMILIES))
def test_the_tracer_agrees_with_embree_outside_the_band(family):
    pytest.importorskip("embreex")
    rng = np.random.default_rng(sorted(FAMILIES).index(family))
    for seed in (0, 1):
        mesh = family_mesh(family, seed)
        starts, ends = table_segments(mesh, rng)
        s, e, tri = (torch.tensor(x, dtype=torch.float32) for x in (starts, ends, mesh.triangles))
        ours = tracer.segments_blocked(s, e, tri).numpy()
        theirs = embree_blocked(mesh.triangles, starts, ends)
        differ = np.flatnonzero(ours != theirs)
        wide = tracer.segments_blocked(s[differ], e[differ], tri, grow=EPS).numpy()
        narrow = tracer.segments_blocked(s[differ], e[differ], tri, grow=-EPS).numpy()
        near = tracer.distance_to_surface(torch.cat([s[differ], e[differ]]).double(), tri.double()).numpy()
        ends_near = (near[: len(differ)] < EPS) | (near[len(differ) :] < EPS)
        outside = differ[(wide == narrow) & ~ends_near]
        assert len(outside) == 0, f"{mesh.name}: {len(outside)} of {len(starts)} segments disagree outside the band"
        assert len(differ) <= 1e-3 * len(starts), f"{mesh.name}: {len(differ)} in the band"
        assert 0.02 < ours.mean() < 0.98, "the segments test both answers"


# ---------------------------------------------------------------------------- inside, distance_to_surface


@pytest.mark.parametrize("shape", ["box", "sphere"])
def test_inside_and_distance_match_trimesh_and_the_exact_shape(shape):
    """inside against trimesh's ``contains``; distance against the box's exact distance, and against the
    sphere's within the icosphere's faceting (its 320 flat faces lie up to about 0.01 m inside the sphere)."""
    trimesh = pytest.importorskip("trimesh")
    centre, half, radius = np.array([0.1, -0.2, 0.7]), np.array([0.5, 0.4, 0.6]), 0.7
    if shape == "box":
        m = trimesh.creation.box(2 * half)
    else:
        m = trimesh.creation.icosphere(subdivisions=2, radius=radius)
    m.apply_translation(centre)
    rng = np.random.default_rng(0)
    points = rng.uniform(-1, 1, size=(600, 3)) + centre
    tri = torch.tensor(m.triangles)
    got = tracer.inside(torch.tensor(points), tri).numpy()
    gap = tracer.distance_to_surface(torch.tensor(points), tri).numpy()
    q = np.abs(points - centre) - half
    if shape == "box":
        exact = np.linalg.norm(np.maximum(q, 0), axis=1) - np.minimum(q.max(1), 0)  # outside + inside
        np.testing.assert_allclose(gap, exact, atol=1e-9)
    else:
        exact = np.abs(np.linalg.norm(points - centre, axis=1) - radius)
        np.testing.assert_allclose(gap, exact, atol=0.02)
    clear = gap > 1e-6
    assert np.array_equal(got[clear], m.contains(points)[clear])
    assert 0.04 < got.mean() < 0.9
    if shape == "box":  # by hand: the centre is 0.4 m from the nearest face, 0.3 m above the top is 0.3 m; the
        # last is (0.3, 0.3) beyond a vertical edge
        probe = torch.tensor([(0.1, -0.2, 0.7), (0.1, -0.2, 1.6), (0.9, 0.5, 0.7)], dtype=torch.float64)
        np.testing.assert_allclose(tracer.distance_to_surface(probe, tri), [0.4, 0.3, math.hypot(0.3, 0.3)])
        assert tracer.inside(probe, tri).tolist() == [True, False, False]
