"""Sensing and scenes (world3d.md §3-§6): hand-computed frustum, range and incidence edges, a point behind a
wall and through a ring's hole, free cells of a cube counted by hand, area-uniform targets that never lie on
the ground, and the table against its definition."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from deepcov.sim3d import camera, scene, tracer
from deepcov.sim3d.config import World3DConfig
from deepcov.sim3d.families import family_mesh
from deepcov.sim3d.mesh import check_mesh

CONFIG = World3DConfig()  # fov 80 / 40 degrees reaching 2.5 / 5 m, incidence at most 75 degrees
TAN40, TAN20 = math.tan(math.radians(40)), math.tan(math.radians(20))
LEVEL = {-60.0: 0, -30.0: 1, 0.0: 2, 30.0: 3}  # tilt levels


def orientation(pan: int, tilt: int, zoom: int) -> int:
    """camera.py's order: o = (pan * n_tilts + tilt) * n_zooms + zoom."""
    return (pan * len(CONFIG.tilts_deg) + tilt) * CONFIG.n_zooms + zoom


def f64(x) -> torch.Tensor:
    return torch.tensor(x, dtype=torch.float64)


def seen_from_origin(points, normals, pan_deg=0.0, tilt_deg=0.0) -> list[list[bool]]:
    """in_view from a camera at the origin looking along (pan, tilt): [zoom][point]."""
    frames = camera.orientation_frames(CONFIG, [pan_deg], [tilt_deg], torch.float64)
    out = camera.in_view(f64([(0.0, 0.0, 0.0)]), frames, f64(points), f64(normals), CONFIG.max_incidence_deg)
    return out[0].tolist()


TOWARDS = (-1.0, 0.0, 0.0)  # a normal facing a camera on the -x side


# ------------------------------------------------------------------------------------------- the frustum


def test_the_square_frustum_edges_of_both_zooms():
    a, b = 0.999, 1.001
    points = [
        (1, a * TAN40, 0),  # just inside the 80 degree frustum's side
        (1, b * TAN40, 0),  # just outside
        (1, 0, a * TAN40),  # just inside its top
        (1, 0, -b * TAN40),  # just outside its bottom
        (1, -a * TAN40, a * TAN40),  # a corner: the frustum is square, not a cone
        (1, a * TAN20, 0),  # inside the 40 degree frustum
        (1, b * TAN20, 0),  # outside it
    ]
    zoom0, zoom1 = seen_from_origin(points, [TOWARDS] * len(points))
    assert zoom0 == [True, False, True, False, True, True, True]
    assert zoom1 == [False, False, False, False, False, True, False]


def test_the_range_of_each_zoom():
    points = [(2.49, 0, 0), (2.51, 0, 0), (4.99, 0, 0), (5.01, 0, 0)]
    zoom0, zoom1 = seen_from_origin(points, [TOWARDS] * 4)
    assert zoom0 == [True, False, False, False]
    assert zoom1 == [True, True, True, False]  # the narrow view reaches further


def test_facing_within_the_maximum_incidence():
    def turned(deg):  # the normal -x turned by deg about z
        return (-math.cos(math.radians(deg)), math.sin(math.radians(deg)), 0.0)

    normals = [turned(0), turned(74.9), turned(75.1), turned(-74.9), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)]
    zoom0, _ = seen_from_origin([(1.0, 0.0, 0.0)] * 6, normals)
    assert zoom0 == [True, True, False, True, False, False]  # back-facing and edge-on are not seen


def test_behind_the_camera_and_at_the_camera_nothing_is_seen():
    zoom0, zoom1 = seen_from_origin([(-1, 0, 0), (0, 0, 0), (1e-3, 0, 0)], [(1, 0, 0), TOWARDS, TOWARDS])
    assert zoom0 == [False, False, True] and zoom1 == [False, False, True]


def test_pan_counter_clockwise_from_x_and_tilt_up_from_the_horizontal():
    frames = camera.Orientations.of(CONFIG, torch.float64)
    forward = frames.forward
    np.testing.assert_allclose(forward[orientation(0, LEVEL[0.0], 0)], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(forward[orientation(2, LEVEL[0.0], 1)], [0, 1, 0], atol=1e-12)  # pan 2: 90 degrees
    np.testing.assert_allclose(forward[orientation(4, LEVEL[0.0], 0)], [-1, 0, 0], atol=1e-12)
    c = math.cos(math.radians(30)) * math.sqrt(0.5)  # pan 1 (45 degrees), tilt 30 degrees up
    np.testing.assert_allclose(forward[orientation(1, LEVEL[30.0], 0)], [c, c, 0.5], atol=1e-12)
    np.testing.assert_allclose(forward[orientation(0, LEVEL[-60.0], 0)], [0.5, 0, -math.sqrt(0.75)], atol=1e-12)
    assert frames.reach.tolist() == [2.5, 5.0] * (CONFIG.n_orientations // 2)
    # a point straight below-ahead at -60 degrees is in view tilted down, not level
    p = [(0.5, 0.0, -math.sqrt(0.75))]
    n = [(-0.5, 0.0, math.sqrt(0.75))]
    assert seen_from_origin(p, n, tilt_deg=-60.0)[0] == [True]
    assert seen_from_origin(p, n, tilt_deg=0.0)[0] == [False]


# -------------------------------------------------------------------------------------------- occlusion


def wall(x, y0, y1, z0, z1) -> list:
    a, b, c, d = (x, y0, z0), (x, y0, z1), (x, y1, z1), (x, y1, z0)
    return [[a, b, c], [a, c, d]]


def table_of(triangles, point, normal, camera_at) -> torch.Tensor:
    """visible [O] of one target from one camera position."""
    tri = f64(triangles).reshape(-1, 3, 3)
    table = scene.visibility_table(CONFIG, tri, f64([point]), f64([normal]), cameras=f64([camera_at]))
    return table[0, :, 0]


def test_a_point_behind_a_wall_is_occluded_and_seen_without_it():
    point, normal, cam = (0.0, 0.0, 1.0), TOWARDS, (-2.0, 0.0, 1.0)  # 2 m ahead of a level camera at pan 0
    level = orientation(0, LEVEL[0.0], 0)
    open_view = table_of([], point, normal, cam)
    assert bool(open_view[level])
    assert int(open_view.sum()) == 4  # pan 0 level at both zooms, and tilted -30 or +30 at zoom 0 (30 < 40)
    walled = table_of(wall(-1.0, -0.5, 0.5, 0.5, 1.5), point, normal, cam)
    assert not walled.any()
    beside = table_of(wall(-1.0, 0.2, 0.7, 0.5, 1.5), point, normal, cam)  # a wall that misses the sight line
    assert torch.equal(beside, open_view)


def test_a_point_is_seen_through_a_ring_hole_and_not_through_the_ring():
    hole = 0.3  # a square frame at x = -1 around (y, z) = (0, 1): its hole spans y, z - 1 in (-0.3, 0.3)
    ring = (
        wall(-1.0, -1, 1, 1 + hole, 2)
        + wall(-1.0, -1, 1, 0, 1 - hole)
        + wall(-1.0, -1, -hole, 1 - hole, 1 + hole)
        + wall(-1.0, hole, 1, 1 - hole, 1 + hole)
    )
    cam = (-2.0, 0.0, 1.0)
    level = orientation(0, LEVEL[0.0], 0)
    assert bool(table_of(ring, (0.0, 0.0, 1.0), TOWARDS, cam)[level])  # through the hole's centre
    # (0, 0.8, 1): the sight line crosses x = -1 at y = 0.4, on the frame
    assert not table_of(ring, (0.0, 0.8, 1.0), TOWARDS, cam).any()
    assert table_of([], (0.0, 0.8, 1.0), TOWARDS, cam)[level]


def test_the_table_is_in_view_and_not_occluded_for_every_pose():
    mesh = family_mesh("courtyard", 3)  # not convex: its walls hide parts of one another
    points, normals = (torch.tensor(x, dtype=torch.float64) for x in scene.sample_targets(mesh, 24, 0))
    tri = torch.tensor(mesh.triangles)
    centres = camera.cell_centres(CONFIG, torch.float64)
    table = scene.visibility_table(CONFIG, tri, points, normals, centres)
    frames = camera.Orientations.of(CONFIG, torch.float64)
    view = camera.in_view(centres, frames, points, normals, CONFIG.max_incidence_deg)
    c, n = torch.meshgrid(torch.arange(len(centres)), torch.arange(len(points)), indexing="ij")
    starts = points[n.flatten()] + scene.SURFACE_OFFSET * normals[n.flatten()]
    clear = ~tracer.segments_blocked(starts, centres[c.flatten()], tri).view(len(centres), len(points))
    assert torch.equal(table, view & clear[:, None])
    assert table.shape == (CONFIG.n_cells, CONFIG.n_orientations, 24)
    assert 0 < table.float().mean() < view.float().mean()  # the courtyard hides some of what is in view


# ------------------------------------------------------------------------------------------ free cells


CUBE_V = [(x, y, z) for z in (0.0, 1.0) for y in (-0.5, 0.5) for x in (-0.5, 0.5)]
CUBE_F = [(0, 2, 1), (1, 2, 3), (4, 5, 6), (5, 7, 6), (0, 1, 5), (0, 5, 4)]
CUBE_F += [(2, 6, 7), (2, 7, 3), (0, 4, 6), (0, 6, 2), (1, 3, 7), (1, 7, 5)]


def test_free_cells_of_a_cube_counted_by_hand():
    cube = check_mesh(CUBE_V, CUBE_F, CONFIG, "cube")
    assert cube.closed
    tri = torch.tensor(cube.triangles)
    centres = camera.cell_centres(CONFIG, torch.float64)
    assert len(centres) == 500  # 10 x 10 x 5 cells of 0.5 m
    # centres at +-0.25, +-0.75, ...: 8 lie inside the cube; every other is at least 0.25 m from it
    assert int(scene.free_cells(tri, centres, 0.2).sum()) == 492
    # at 0.3 m, also the 4 centres above its top and the 16 beside its sides (0.25 m away); edges are 0.354 m
    assert int(scene.free_cells(tri, centres, 0.3).sum()) == 472
    # without its lid (faces 2 and 3) the winding number still holds the 8 centres inside; the lid alone, a
    # lone sheet, has no inside: all 500 are free at 0.2 m
    assert int(scene.free_cells(tri[[i for i in range(12) if i not in (2, 3)]], centres, 0.2).sum()) == 492
    assert int(scene.free_cells(tri[[2, 3]], centres, 0.2).sum()) == 500


# -------------------------------------------------------------------------------------------- targets


def test_targets_are_area_uniform_and_never_on_the_ground():
    vertices = [(0, 0, 0.1), (0, 1, 0.1), (0, 0, 2.1), (1, 0, 0), (2.5, 0, 0), (1, 0, 2), (-2, -2, 0), (2, -2, 0)]
    vertices.append((0, 2, 0))
    faces = [(0, 1, 2), (3, 4, 5), (6, 7, 8)]  # areas 1, 1.5 and a ground face of 8
    mesh = check_mesh(vertices, faces, CONFIG)
    n = 6000
    points, normals = scene.sample_targets(mesh, n, seed=7)
    on_a = np.isclose(points[:, 0], 0.0)
    on_b = np.isclose(points[:, 1], 0.0) & (points[:, 0] >= 1 - 1e-12)
    assert (on_a ^ on_b).all(), "every point on one of the two upright faces, none on the ground face"
    observed = np.array([on_a.sum(), on_b.sum()])
    expected = n * np.array([1.0, 1.5]) / 2.5
    chi2 = ((observed - expected) ** 2 / expected).sum()
    assert chi2 < 10.83, f"counts {observed} against {expected}: chi-square {chi2:.1f} (1 dof, p = 0.001)"
    np.testing.assert_allclose(normals[on_a], np.tile([1, 0, 0], (on_a.sum(), 1)))  # (0, 1, 2) winds about +x
    # uniform within a triangle: a quarter of face b's points in each of the four triangles its midpoints make
    u = (points[on_b, 0] - 1) / 1.5
    v = points[on_b, 2] / 2
    central = (u <= 0.5) & (v <= 0.5) & (u + v >= 0.5)
    assert abs(central.mean() - 0.25) < 4 * math.sqrt(0.25 * 0.75 / on_b.sum())
    assert (u >= -1e-12).all() and (v >= -1e-12).all() and (u + v <= 1 + 1e-12).all()
    again = scene.sample_targets(mesh, n, seed=7)
    assert np.array_equal(again[0], points)


@pytest.mark.parametrize("family", ["courtyard", "arch"])
def test_family_targets_lie_on_the_surface_with_its_normals(family):
    mesh = family_mesh(family, 0)
    points, normals = scene.sample_targets(mesh, 200, 0)
    gap = tracer.distance_to_surface(torch.tensor(points), torch.tensor(mesh.triangles))
    assert float(gap.max()) < 1e-9
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0)
    assert (points[:, 2] > 0).all() or (normals[points[:, 2] <= 1e-9, 2] > -1).all()


# --------------------------------------------------------------------------------------------- scenes


def test_a_cube_scene_sees_every_target_and_reports_the_uncoverable_one():
    cube = check_mesh(CUBE_V, CUBE_F, CONFIG, "cube")
    s = scene.make_scene(cube, CONFIG, seed=0)
    assert s.points.shape == (128, 3) and s.visible.shape == (500, CONFIG.n_orientations, 128)
    assert int(s.free.sum()) == 492 and bool(s.coverable.all())
    # a target on a face looking into the ground, below every cell centre (z >= 0.25): no pose sees it
    points = (np.array([[0.0, 0.0, 1.0], [0.7, 0.0, 0.05]]), np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]))
    s2 = scene.make_scene(cube, CONFIG, points=points)
    assert s2.coverable.tolist() == [True, False]


def test_embree_builds_the_scene_the_torch_tracer_builds():
    pytest.importorskip("embreex")
    cube = check_mesh(CUBE_V, CUBE_F, CONFIG, "cube")
    config = CONFIG.model_copy(update={"n_points": 64})
    ours, theirs = (scene.make_scene(cube, config, seed=3, tracer_name=name) for name in ("torch", "embree"))
    assert torch.equal(ours.free, theirs.free) and torch.equal(ours.passable, theirs.passable)
    differ = int((ours.visible != theirs.visible).sum())
    assert differ <= 1e-4 * ours.visible.numel() and int(ours.visible.sum()) > 1000
    with pytest.raises(ValueError, match="tracer 'optix': torch or embree"):
        scene.make_scene(cube, config, tracer_name="optix")
