"""Geometry of the world (world.md §2, §3, §5, §6): hand-computed cases, then property tests
of the batched torch code against the scalar float64 reference in ``scalar_reference.py``.

Hand-computed numbers are worked out in the comments. A few use point coordinates of
the bell objects; those come from the world.md §2 rule and are quoted rounded to 4 decimals.
Knife-edge cases (a point exactly on a FOV edge, a ray exactly through a vertex) are
tested in float64, where the 1e-9 tolerances of the world's rules are meaningful.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scalar_reference as ref
import torch
from conftest import requires_cuda
from hypothesis import given, settings
from hypothesis import strategies as st

from deepcov.sim import geometry
from deepcov.sim.config import WorldConfig
from deepcov.sim.world import World

TAN20 = math.tan(math.radians(20))  # half the 40 degree angle of view
SIN20, COS20 = math.sin(math.radians(20)), math.cos(math.radians(20))

# A crafted 11-point "tent" (bell-like: x increasing, y >= 0, closed by the base chord):
# p_k = (10 + 0.1 (k - 5), 5 - |k - 5|), apex p_5 = (10, 5), base from (9.5, 0) to (10.5, 0).
# Each flank is a straight line of slope +-10; at height y the tent spans |x - 10| <= 0.1 (5 - y).
TENT = [(10 + 0.1 * (k - 5), 5.0 - abs(k - 5)) for k in range(11)]


def make_world(dtype: str = "float64", device: str = "cpu", **config) -> World:
    return World(WorldConfig(dtype=dtype, **config), device=device, seed=0)


def covered(world: World, points, position, camera: int) -> list[int]:
    """Indices of the points covered from one view, by the world's batched tracer."""
    kw = dict(dtype=world.dtype, device=world.device)
    pts = torch.as_tensor(points, **kw)[None]
    pos = torch.as_tensor(position, **kw)[None]
    seen = world.trace(pts, pos, torch.tensor([camera], device=world.device))[0]
    return seen.nonzero().flatten().tolist()


def ref_covered(points, position, camera: int) -> list[int]:
    return [k for k, c in enumerate(ref.view(np.asarray(points), position, ref.CAMERAS_DEG[camera]).covered) if c]


# =========================================================================== world.md §2
def test_points_of_the_paper_object():
    # (8, 8, 2): x-range [max(0, 8 - 6), min(20, 8 + 6)] = [2, 14]; f(2) = f(14) = 8 e^-4.5.
    # The curve is symmetric about x = 8, so p_5 is the peak (8, 8) and p_k mirrors p_(10-k).
    p = geometry.boundary_points(torch.tensor([[8.0, 8.0, 2.0]], dtype=torch.float64))[0].numpy()
    assert p.shape == (11, 2)
    tail = 8 * math.exp(-4.5)  # 0.0888720
    np.testing.assert_allclose(p[0], [2.0, tail], atol=1e-12)
    np.testing.assert_allclose(p[10], [14.0, tail], atol=1e-12)
    np.testing.assert_allclose(p[5], [8.0, 8.0], atol=1e-12)
    np.testing.assert_allclose(p[:, 0] + p[::-1, 0], 16.0, atol=1e-12)
    np.testing.assert_allclose(p[:, 1], p[::-1, 1], atol=1e-12)
    assert (np.diff(p[:, 0]) > 0).all()  # p_0 leftmost ... p_10 rightmost


@pytest.mark.parametrize(
    "shape, end, expected",
    [
        # b - 3c = -1 < 0: the interval starts at 0, p_0 = (0, 5 e^-(2^2 / 2)) = (0, 5 e^-2).
        ((5.0, 2.0, 1.0), 0, (0.0, 5 * math.exp(-2))),
        ((5.0, 2.0, 1.0), 10, (5.0, 5 * math.exp(-4.5))),
        # b + 3c = 21 > 20: the interval ends at 20, p_10 = (20, 5 e^-2).
        ((5.0, 18.0, 1.0), 10, (20.0, 5 * math.exp(-2))),
        ((5.0, 18.0, 1.0), 0, (15.0, 5 * math.exp(-4.5))),
    ],
)
def test_points_clamped_to_the_workspace(shape, end, expected):
    p = geometry.boundary_points(torch.tensor([shape], dtype=torch.float64))[0].numpy()
    np.testing.assert_allclose(p[end], expected, atol=1e-12)


@pytest.mark.parametrize("shape", [(8, 8, 2), (10, 10, 2.5), (5, 6, 1.4), (14, 15, 1), (5, 2, 1), (18, 5, 4)])
def test_points_equal_arc_length_along_the_true_curve(shape):
    # Independent of the 2001-sample rule: the arc length of the curve itself (a 400 001-point
    # polyline, error ~1e-9 m) from its left end to each point is k L / 10.
    a, b, c = shape
    p = geometry.boundary_points(torch.tensor([shape], dtype=torch.float64))[0].numpy()
    x = np.linspace(p[0, 0], p[10, 0], 400_001)
    y = ref.bell(a, b, c, x)
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    at_points = np.interp(p[:, 0], x, arc)
    np.testing.assert_allclose(at_points, arc[-1] * np.arange(11) / 10, atol=2e-5 * arc[-1])
    np.testing.assert_allclose(p[:, 1], ref.bell(a, b, c, p[:, 0]), atol=1e-5)  # on the curve


def test_segments_close_the_polygon():
    points = torch.tensor(TENT, dtype=torch.float64)[None]
    start, end = geometry.segments(points)
    for k in range(11):  # segment k joins p_k and p_(k+1 mod 11); segment 10 is the base chord
        assert start[0, k].tolist() == list(TENT[k])
        assert end[0, k].tolist() == list(TENT[(k + 1) % 11])


# =========================================================================== world.md §3
# The hull of (8, 8, 2), by hand from its points (rounded):
#   p_0 (2, 0.0889), p_1 (3.8607, 0.9396), p_2 (5.0298, 2.6556), p_3 (5.8793, 4.5597),
#   p_4 (6.7001, 6.4767), p_5 (8, 8), p_6..p_10 mirrored about x = 8.
# The tails are concave: the chord p_0 -> p_4 has slope 6.3878 / 4.7001 = 1.3591 and passes above
# p_2 (0.0889 + 3.0298 * 1.3591 = 4.207 > 2.656) and p_3 (5.362 > 4.560); p_4 is a hull vertex since
# the slope p_0 -> p_5 (7.9111 / 6 = 1.3185) is smaller. So the hull is p_0, p_4, p_5, p_6, p_10, and
# its upper boundary is y = 0.0889 + 1.3591 (x - 2) on [2, 6.7001], y = 6.4767 + 1.1717 (x - 6.7001)
# on [6.7001, 8], mirrored on [8, 14]; its lower boundary is the base y = 0.0889.
# Cell centres (odd x, y = 1, 3, 5, 7): upper hull at x = 3: 1.448, x = 5: 4.166, x = 7: 6.828,
# x = 9, 11, 13 mirror x = 7, 5, 3. So the colliding centres are y = 1 at x = 3; y = 1, 3 at x = 5;
# y = 1, 3, 5 at x = 7 and 9; y = 1, 3 at x = 11; y = 1 at x = 13: 12 cells, 88 free (world.md §9).
COLLIDING_8_8_2 = {1, 2, 12, 3, 13, 23, 4, 14, 24, 5, 15, 6}


def test_colliding_cells_of_the_paper_object():
    world = make_world()
    obj = world.objects(torch.tensor([[8.0, 8.0, 2.0]], dtype=torch.float64))
    free = obj["free"][0]
    assert free.shape == (100,)
    assert set((~free).nonzero().flatten().tolist()) == COLLIDING_8_8_2
    assert int(free.sum()) == 88


@pytest.mark.parametrize(
    "position, expected",
    [
        ((8.0, 8.0), True),  # p_5, a hull vertex: the boundary collides
        ((8.0, 8.0 + 5e-10), True),  # 5e-10 * cos(49.5 deg) = 3.2e-10 m outside: within the 1e-9 tolerance
        ((8.0, 8.0 + 2e-9), False),  # 1.3e-9 m outside
        ((8.0, 8.0 + 1e-6), False),
        ((8.0, 8 * math.exp(-4.5)), True),  # on the base chord
        ((8.0, 8 * math.exp(-4.5) - 1e-6), False),  # just below it
        ((8.0, 3.4), True),  # near the centroid
        ((5.0, 5.0), False),  # above the edge p_0 -> p_4 (4.166 at x = 5)
        ((5.0, 4.0), True),  # below it
        ((1.0, 0.0889), False),  # left of p_0
    ],
)
def test_collision_hand_cases(position, expected):
    points = geometry.boundary_points(torch.tensor([[8.0, 8.0, 2.0]], dtype=torch.float64))
    normals, offsets = geometry.hull_halfplanes(points)
    got = geometry.collides(torch.tensor([position], dtype=torch.float64), normals, offsets)
    assert got.tolist() == [expected]
    assert ref.collides(points[0].numpy(), position) == expected


# =========================================================================== world.md §5
def test_fov_triangle_lengths():
    # s = h / cos(phi / 2) = 10 / cos 20 = 10.6418 m; b_l = 2 s sin(phi / 2) = 20 tan 20 = 7.2794 m.
    side, base = geometry.fov_lengths(40.0, 10.0)
    assert side == pytest.approx(10.641777724759121, abs=1e-12)
    assert base == pytest.approx(7.279404685324047, abs=1e-12)


def test_rotation_is_the_papers_q():
    q = geometry.rotation(torch.tensor([math.radians(85.0)], dtype=torch.float64))[0]
    c, s = math.cos(math.radians(85)), math.sin(math.radians(85))
    np.testing.assert_allclose(q.numpy(), [[c, s], [-s, c]], atol=1e-15)


APEX = (10.0, 12.0)


def _in_fov(offsets, theta_deg: float) -> list[bool]:
    """geometry.in_fov for points at APEX + offset (float64)."""
    pts = torch.tensor([[[APEX[0] + dx, APEX[1] + dy] for dx, dy in offsets]], dtype=torch.float64)
    pos = torch.tensor([APEX], dtype=torch.float64)
    theta = torch.tensor([math.radians(theta_deg)], dtype=torch.float64)
    return geometry.in_fov(pts, pos, theta, 40.0, 10.0)[0].tolist()


@pytest.mark.parametrize(
    "offset, inside",
    [
        ((0.0, 0.0), True),  # the apex (the sensor) is a vertex of the closed triangle
        ((0.0, -5.0), True),  # straight below, within range
        ((0.0, -10.0), True),  # on the base: exactly at range h = 10
        ((0.0, -10.0 - 5e-10), True),  # within the 1e-9 tolerance
        ((0.0, -10.0 - 2e-9), False),
        ((0.0, -10.0 - 1e-6), False),  # beyond the range
        ((0.0, 1e-6), False),  # behind the apex
        # On the right edge: the apex plus d (sin 20, -cos 20); its outward normal is (cos 20, sin 20).
        ((5 * SIN20, -5 * COS20), True),
        ((5 * SIN20 + 5e-10 * COS20, -5 * COS20 + 5e-10 * SIN20), True),
        ((5 * SIN20 + 2e-9 * COS20, -5 * COS20 + 2e-9 * SIN20), False),
        ((5 * SIN20 + 1e-6 * COS20, -5 * COS20 + 1e-6 * SIN20), False),
        # The left edge mirrors it, and the base corners (-+b_l / 2, -h) = (-+10 tan 20, -10) are inside.
        ((-5 * SIN20, -5 * COS20), True),
        ((-5 * SIN20 - 1e-6 * COS20, -5 * COS20 + 1e-6 * SIN20), False),
        ((10 * TAN20, -10.0), True),
        ((-10 * TAN20, -10.0), True),
        ((10 * TAN20 + 1e-6, -10.0), False),
    ],
)
def test_fov_edges_straight_down(offset, inside):
    assert _in_fov([offset], 0.0) == [inside]
    triangle = ref.fov_triangle(APEX, 0.0)
    assert (ref.fov_excess((APEX[0] + offset[0], APEX[1] + offset[1]), triangle) <= ref.TOL) == inside


@pytest.mark.parametrize("theta", [-85.0, -42.5, 0.0, 42.5, 85.0])
def test_fov_rotation_faces_minus_sin_minus_cos(theta):
    # F_t = Q(theta) F_o: the axis (0, -h) of F_o maps to Q(theta) (0, -h) = -h (sin theta, cos theta).
    # So theta = +85 faces -x (slightly down), theta = -85 faces +x, theta = 0 faces down.
    t = math.radians(theta)
    axis = (-math.sin(t), -math.cos(t))
    mirror = (math.sin(t), -math.cos(t))  # the axis of -theta
    assert _in_fov([(5 * axis[0], 5 * axis[1])], theta) == [True]
    assert _in_fov([(5 * mirror[0], 5 * mirror[1])], theta) == [theta == 0.0]
    # A point 25 degrees off the axis is outside the 20 degree half-angle, 15 degrees off is inside.
    for off, inside in ((math.radians(25), False), (math.radians(15), True)):
        for sign in (1, -1):
            d = (-math.sin(t + sign * off), -math.cos(t + sign * off))
            assert _in_fov([(5 * d[0], 5 * d[1])], theta) == [inside]


# =========================================================================== world.md §6
def test_ray_through_a_vertex_sees_both_segments(device):
    # Camera straight down (index 2, theta = 0) at (10, 9.5): ray 2 runs from rho_2 = (10, -0.5) up
    # the line x = 10 and leaves the tent through its apex p_5 = (10, 5), where segment 4 (r = 1) and
    # segment 5 (r = 0) meet at the same s = 5.5 / 10: a tie, so both are visible: p_4, p_5, p_6.
    # Rays 1 and 3 miss: at height y their offset from x = 10 is 0.18199 (9.5 - y) = 1.729 - 0.182 y,
    # more than the tent's half-width 0.5 - 0.1 y for every y < 15. All three points lie in the FOV
    # (depth 5.5 and 4.5 m, offsets 0 and 0.1 m).
    world = make_world(device=device)
    assert covered(world, TENT, (10.0, 9.5), 2) == [4, 5, 6]
    assert ref_covered(TENT, (10.0, 9.5), 2) == [4, 5, 6]
    # 1 cm to the right, ray 2 (x = 10.01) leaves through segment 5 alone (at y = 4.9): p_5, p_6.
    assert covered(world, TENT, (10.01, 9.5), 2) == [5, 6]


def test_fov_edge_point_is_covered_and_just_outside_is_not(device):
    # theta = 0 at x_t = (10 - 4 tan 20, 9) = (8.5441, 9): the right FOV edge x_t + t (tan 20, -1)
    # passes through the tent's apex (10, 5) at depth 4. Ray 4 runs along that edge and touches the
    # tent only at the apex (at y = 4 the ray is at x = 10.364, the tent ends at 10.1): a vertex tie,
    # so p_4, p_5, p_6 are visible. Ray 3 (from (10.364, -1)) enters through the base and leaves the
    # left flank between y = 2 and 3 (at y = 2 it is at 9.818 inside [9.7, 10.3], at y = 3 at 9.636
    # outside [9.8, 10.2]): segment 2, so p_2, p_3. Rays 0-2 pass left of x = 9.5. In the FOV
    # (x - 8.5441 <= 0.36397 (9 - y)): p_2 1.156 <= 2.548, p_3 1.256 <= 2.184, p_4 1.356 <= 1.820,
    # p_5 1.456 <= 1.456 (on the edge: inside), p_6 1.556 <= 1.820. Covered: p_2 .. p_6.
    world = make_world(device=device)
    on_edge = (10.0 - 4 * TAN20, 9.0)
    assert covered(world, TENT, on_edge, 2) == [2, 3, 4, 5, 6]
    assert ref_covered(TENT, on_edge, 2) == [2, 3, 4, 5, 6]
    # 1e-6 m to the left the edge misses the apex by 1e-6 cos 20: p_5 leaves the FOV. Ray 4 now
    # crosses the tent just below the apex, entering by segment 5 and leaving by segment 4 (hit last):
    # p_4, p_5 visible, p_6 no longer; p_5 is outside the FOV. Covered: p_2, p_3, p_4.
    outside = (on_edge[0] - 1e-6, 9.0)
    assert covered(world, TENT, outside, 2) == [2, 3, 4]
    assert ref_covered(TENT, outside, 2) == [2, 3, 4]


def test_range_limit(device):
    # Straight down from (10, 15): the apex (10, 5) is at depth 10 = h, on the FOV base (inside). Ray 2
    # starts at rho_2 = (10, 5), the apex itself (s = 0, segments 4 and 5 tie): p_4, p_5, p_6 visible,
    # but p_4 and p_6 (depth 11) are out of range. Covered: p_5.
    world = make_world(device=device)
    assert covered(world, TENT, (10.0, 15.0), 2) == [5]
    # 1e-6 m higher the apex is beyond the range (and below the ray's origin): nothing.
    assert covered(world, TENT, (10.0, 15.0 + 1e-6), 2) == []


def test_rays_that_hit_nothing_see_nothing():
    # Straight down from (10.9, 12): p_5 = (10, 5) is in the FOV (offset 0.9 < 7 tan 20 = 2.55) but
    # no ray meets the tent: between y = 2 (the FOV base) and y = 5 ray 1 runs at
    # x = 10.9 - 0.18199 (12 - y) in [9.08, 9.63], left of the left flank 10 - 0.1 (5 - y) in [9.7, 10];
    # ray 2 runs at x = 10.9, right of the right flank (<= 10.3); rays 0, 3, 4 are further out.
    world = make_world()
    assert covered(world, TENT, (10.9, 12.0), 2) == []
    assert ref.view(np.asarray(TENT), (10.9, 12.0), 0.0).in_fov[5]


def test_point_straight_below_is_covered_by_the_downward_camera():
    # (8, 9, 2): the peak p_5 = (9, 8) (symmetric interval [3, 15]). From the cell centre (9, 17),
    # camera index 2 (theta = 0, facing down) has p_5 straight below at depth 9 < 10: ray 2 (x = 9)
    # meets the tent-like top exactly at p_5 (a vertex: segments 4 and 5), so p_4, p_5, p_6 are
    # visible, but p_4 = (7.7001, 6.4767) and p_6 are at depth 10.52 > 10. Covered: p_5.
    # Camera index 0 (theta = -85) faces +x and index 4 (+85) faces -x: p_5 is 85 degrees off their
    # axes, outside the 20 degree half-angle, as is every other point. "Camera 0 degrees" is index 2.
    world = make_world()
    points = geometry.boundary_points(torch.tensor([[8.0, 9.0, 2.0]], dtype=torch.float64))[0]
    np.testing.assert_allclose(points[5].numpy(), [9.0, 8.0], atol=1e-12)
    assert [covered(world, points, (9.0, 17.0), k) for k in range(5)] == [[], [], [5], [], []]


def test_far_side_is_occluded():
    # (5, 10, 1): points (rounded) p_0 (7, 0.056), p_1 (7.999, 0.676), p_2 (8.551, 1.750),
    # p_3 (8.954, 2.892), p_4 (9.346, 4.037), p_5 (10, 5), p_6..p_10 mirrored about x = 10.
    # Camera index 4 (theta = +85, axis (-0.9962, -0.0872): facing -x) at (15, 2), right of the object.
    # p_3 is in the FOV: from (15, 2) it is at (-6.046, 0.892), 171.6 degrees, within 185 +- 20, and
    # 6.046 * 0.9962 - 0.892 * 0.0872 = 5.95 m along the axis (< 10). But the sight line to it
    # crosses x = 10 at y = 2 + 0.892 * 5 / 6.046 = 2.74, inside the object (it spans y in [0.056, 5]
    # there): every ray that reaches the left flank leaves through the right flank, which it hits last.
    # So no left-flank point (x < 10) is covered, although several are in the FOV.
    world = make_world()
    points = geometry.boundary_points(torch.tensor([[5.0, 10.0, 1.0]], dtype=torch.float64))
    position = torch.tensor([[15.0, 2.0]], dtype=torch.float64)
    in_fov = geometry.in_fov(points, position, torch.tensor([math.radians(85.0)], dtype=torch.float64), 40.0, 10.0)
    assert in_fov[0, 3]
    got = covered(world, points[0], (15.0, 2.0), 4)
    assert got and all(points[0, k, 0] > 10 for k in got)
    assert got == ref_covered(points[0].numpy(), (15.0, 2.0), 4) == [7, 8, 9]
    # The mirror image: from (4, 3) camera index 0 (theta = -85, facing +x) sees the left flank only.
    got = covered(world, points[0], (4.0, 3.0), 0)
    assert got and all(points[0, k, 0] < 10 for k in got)


def test_cameras_facing_away_see_nothing():
    # From (16, 3), right of (5, 10, 1) (which spans x in [7, 13], y <= 5): index 0 (-85) faces +x,
    # index 1 (-42.5) faces down-right, index 2 looks down on x in [16 -+ 3 tan 20] = [14.9, 17.1].
    # The mirror position (4, 3) sees nothing with indices 2, 3, 4.
    world = make_world()
    points = geometry.boundary_points(torch.tensor([[5.0, 10.0, 1.0]], dtype=torch.float64))[0]
    assert [covered(world, points, (16.0, 3.0), k) for k in (0, 1, 2)] == [[], [], []]
    assert [covered(world, points, (4.0, 3.0), k) for k in (2, 3, 4)] == [[], [], []]
    assert covered(world, points, (16.0, 3.0), 4) and covered(world, points, (4.0, 3.0), 0)


# =========================================================================== properties
# Shapes from the paper's ranges, sometimes with round values (which put vertices exactly
# under cell centres and make ties); positions anywhere in W or on cell centres.
_round = st.integers(0, 40).map(lambda k: k / 2)
paper_shapes = st.tuples(
    st.one_of(st.floats(1, 18), _round.filter(lambda v: 1 <= v <= 18)),
    st.one_of(st.floats(5, 15), _round.filter(lambda v: 5 <= v <= 15)),
    st.one_of(st.floats(1, 4), _round.filter(lambda v: 1 <= v <= 4)),
)
smooth_shapes = st.tuples(st.floats(1, 18), st.floats(5, 15), st.floats(1, 4))
wide_shapes = st.tuples(st.floats(0.5, 25), st.floats(0, 20), st.floats(0.3, 6))  # clamped intervals too
coordinate = st.floats(0, 20)
cell_position = st.integers(0, 99).map(ref.cell_centre)
any_position = st.one_of(st.tuples(coordinate, coordinate), cell_position)
views = st.lists(st.tuples(any_position, st.integers(0, 4)), min_size=1, max_size=24)
smooth_views = st.lists(st.tuples(st.tuples(coordinate, coordinate), st.integers(0, 4)), min_size=1, max_size=24)

BAND64 = 1e-10  # metres: float64 rounding here is ~1e-14, so closer calls than this are skipped
BAND32 = 1e-4  # metres: float32 rounding here is ~1e-6 (points, rays, rotations)


@pytest.mark.slow
@settings(max_examples=60)
@given(shape=wide_shapes)
def test_points_match_reference(shape):
    a, b, c = shape
    if max(0.0, b - 3 * c) >= min(20.0, b + 3 * c):
        return  # an empty interval is refused by the config (check_shape)
    expected = ref.boundary_points(a, b, c)
    p64 = geometry.boundary_points(torch.tensor([shape], dtype=torch.float64))[0].numpy()
    np.testing.assert_allclose(p64, expected, atol=1e-9)
    p32 = geometry.boundary_points(torch.tensor([shape], dtype=torch.float32))[0].double().numpy()
    np.testing.assert_allclose(p32, expected, atol=5e-5)  # measured: at most 9e-6 over 20 000 shapes


def _check_collisions(points: torch.Tensor, positions: list, band: float) -> int:
    """Compare geometry.collides with the reference at the positions; return how many were compared."""
    normals, offsets = geometry.hull_halfplanes(points[None])
    pos = torch.tensor([positions], dtype=points.dtype)  # [1, N, 2]
    got = geometry.collides(pos, normals, offsets)[0].tolist()
    pts = points.double().numpy()
    compared = 0
    for p, g in zip(pos[0].double().tolist(), got, strict=True):
        excess = ref.hull_excess(pts, p)
        if abs(excess - ref.TOL) < band:
            continue
        assert g == (excess <= ref.TOL), f"position {p}: reference hull excess {excess}, got collides={g}"
        compared += 1
    return compared


@settings(max_examples=40)
@given(shape=paper_shapes, positions=st.lists(st.tuples(coordinate, coordinate), min_size=1, max_size=32))
@pytest.mark.parametrize("dtype, band", [("float64", 1e-8), ("float32", BAND32)])
def test_collision_matches_reference(dtype, band, shape, positions):
    # float64: the pairwise hull edges of the world agree with a monotone-chain hull to ~1e-9 m (its
    # edge test has the 1e-9 tolerance), so closer calls than 1e-8 m are skipped.
    world = make_world(dtype)
    obj = world.objects(torch.tensor([shape], dtype=world.dtype))
    points = obj["points"][0]
    centres = [ref.cell_centre(c) for c in range(100)]
    assert _check_collisions(points, centres + positions, band) >= 100 + len(positions) - 4
    pts = points.double().numpy()
    if dtype == "float64":  # boundary included: every point of P, and the polygon's edges, lie in the hull
        normals, offsets = geometry.hull_halfplanes(points[None])
        on_boundary = torch.cat([points, (points + points.roll(-1, 0)) / 2])[None]
        assert geometry.collides(on_boundary, normals, offsets).all()
    for cell in range(100):  # the free cells of the object agree as well
        excess = ref.hull_excess(pts, ref.cell_centre(cell))
        if abs(excess - ref.TOL) >= band:
            assert bool(obj["free"][0, cell]) == (excess > ref.TOL), f"cell {cell}"


def _check_trace(world: World, points: torch.Tensor, view_list, margin: str, band: float) -> int:
    """Compare world.trace with the reference on one object and a list of (position, camera) views."""
    n = len(view_list)
    kw = dict(dtype=world.dtype, device=world.device)
    pos = torch.tensor([p for p, _ in view_list], **kw)
    cam = torch.tensor([k for _, k in view_list], device=world.device)
    got = world.trace(points[None].expand(n, -1, -1), pos, cam).cpu().tolist()
    pts = points.double().cpu().numpy()
    compared = 0
    for (p, k), g in zip(zip(pos.double().cpu().tolist(), cam.tolist(), strict=True), got, strict=True):
        v = ref.view(pts, p, world.config.cameras_deg[k])
        if getattr(v, margin) < band:
            continue
        assert g == v.covered, f"position {p}, camera {k}: expected {v.covered}, got {g}"
        compared += 1
    return compared


def vertex_on_ray(points: torch.Tensor, k: int, camera: int, ray: int, frac: float) -> tuple[float, float]:
    """A sensor position whose ray ``ray`` of camera ``camera`` passes through vertex p_k (world.md §6).

    rho_i - x_t = Q(theta) [-b_l/2 + i b_l/4, -h], so x_t = p_k - frac (rho_i - x_t) puts p_k on ray i
    at s = 1 - frac; frac = 1 puts it on the ray's origin, on the FOV base.
    """
    origin = ref.ray_origins((0.0, 0.0), ref.CAMERAS_DEG[camera])[ray]
    p = points[k].tolist()
    return (p[0] - frac * origin[0], p[1] - frac * origin[1])


vertex_views = st.lists(
    st.tuples(st.integers(0, 10), st.integers(0, 4), st.integers(0, 4), st.one_of(st.floats(0.05, 1), st.just(1.0))),
    max_size=8,
)


@settings(max_examples=50)
@given(shape=paper_shapes, view_list=views, on_vertex=vertex_views)
def test_trace_float64_matches_reference(shape, view_list, on_vertex):
    # Exact agreement, ties included: besides random views, views with a ray exactly through a
    # vertex (a tie between the vertex's two segments, unless another segment is hit later).
    # Only views with a decision within 1e-10 m of its threshold (the tolerance-adjusted margin)
    # are skipped, and there must be almost none.
    world = make_world("float64")
    points = world.objects(torch.tensor([shape], dtype=torch.float64))["points"][0]
    view_list = view_list + [(vertex_on_ray(points, k, cam, ray, frac), cam) for k, cam, ray, frac in on_vertex]
    compared = _check_trace(world, points, view_list, "margin", BAND64)
    assert compared >= len(view_list) - 1


@settings(max_examples=50)
@given(shape=smooth_shapes, view_list=smooth_views)
def test_trace_float32_matches_reference(shape, view_list):
    # The float32 world on its own float32 points against the float64 reference on the same points:
    # agreement except for views within 1e-4 m of a geometric degeneracy (a point on a FOV edge, a
    # vertex on a ray, a ray end on a segment, coincident hits, near-parallel pairs), where float32
    # cannot decide. With continuous draws such views are rare.
    world = make_world("float32")
    points = world.objects(torch.tensor([shape], dtype=torch.float32))["points"][0]
    compared = _check_trace(world, points, view_list, "robust_margin", BAND32)
    assert compared >= len(view_list) - 1


@settings(max_examples=25)
@given(
    shape=smooth_shapes,
    cameras=st.lists(st.floats(-180, 180), min_size=1, max_size=4),
    positions=st.lists(st.tuples(coordinate, coordinate), min_size=1, max_size=8),
)
def test_trace_any_camera_angle_matches_reference(shape, cameras, positions):
    # cameras_deg is a config field: any angles, not only the paper's five.
    world = make_world("float64", cameras_deg=tuple(cameras))
    points = world.objects(torch.tensor([shape], dtype=torch.float64))["points"][0]
    view_list = [(p, k) for p in positions for k in range(len(cameras))]
    assert _check_trace(world, points, view_list, "margin", BAND64) >= len(view_list) - 1


@settings(max_examples=25)
@given(shapes=st.lists(smooth_shapes, min_size=2, max_size=16), data=st.data())
@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_batch_of_one_equals_batch_of_many(dtype, shapes, data):
    world = make_world(dtype)
    n = len(shapes)
    points = world.objects(torch.tensor(shapes, dtype=world.dtype))["points"]
    positions = data.draw(st.lists(st.tuples(coordinate, coordinate), min_size=n, max_size=n))
    pos = torch.tensor(positions, dtype=world.dtype)
    cam = torch.tensor(data.draw(st.lists(st.integers(0, 4), min_size=n, max_size=n)))
    batched = world.trace(points, pos, cam)
    for i in range(n):
        assert torch.equal(world.trace(points[i : i + 1], pos[i : i + 1], cam[i : i + 1])[0], batched[i])
        one = geometry.boundary_points(torch.tensor([shapes[i]], dtype=world.dtype))
        assert torch.equal(one[0], points[i])


PAPER_SHAPES = [(8.0, 8.0, 2.0), (10.0, 10.0, 2.5), (5.0, 6.0, 1.4), (14.0, 15.0, 1.0)]


def test_float32_and_float64_visibility_tables_agree(device):
    # world.md §9: float32 by default, float64 available, the two agree on the spec's cases.
    tables = {}
    for dtype in ("float32", "float64"):
        world = make_world(dtype, device)
        points = world.objects(torch.tensor(PAPER_SHAPES, dtype=world.dtype, device=device))["points"]
        tables[dtype] = world.visibility_table(points).cpu()
    assert tables["float64"].shape == (4, 100, 5, 11)
    assert torch.equal(tables["float32"], tables["float64"])


@pytest.mark.slow
def test_visibility_table_matches_reference_on_the_paper_shapes():
    world = make_world("float64")
    points = world.objects(torch.tensor(PAPER_SHAPES, dtype=torch.float64))["points"]
    table = world.visibility_table(points)
    for f, shape in enumerate(PAPER_SHAPES):
        pts = ref.boundary_points(*shape)
        for cell in range(0, 100, 3):  # a third of the cells keeps this fast; the property tests do the rest
            for k in range(5):
                expected = ref.view(pts, ref.cell_centre(cell), ref.CAMERAS_DEG[k]).covered
                assert table[f, cell, k].tolist() == expected, f"{shape} cell {cell} camera {k}"


# =========================================================================== CPU == CUDA
@requires_cuda
@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_cuda_equals_cpu_on_the_paper_shapes(dtype):
    tables, free = {}, {}
    for device in ("cpu", "cuda"):
        world = make_world(dtype, device)
        obj = world.objects(torch.tensor(PAPER_SHAPES, dtype=world.dtype, device=device))
        tables[device] = world.visibility_table(obj["points"]).cpu()
        free[device] = obj["free"].cpu()
    assert torch.equal(tables["cpu"], tables["cuda"])
    assert torch.equal(free["cpu"], free["cuda"])


@requires_cuda
@settings(max_examples=20)
@given(shape=paper_shapes, view_list=views)
def test_cuda_trace_float64_matches_reference(shape, view_list):
    world = make_world("float64", "cuda")
    points = world.objects(torch.tensor([shape], dtype=torch.float64, device="cuda"))["points"][0]
    assert _check_trace(world, points, view_list, "margin", BAND64) >= len(view_list) - 1


def test_covered_points_traces_only_views_with_a_point_in_the_fov():
    world = World(seed=6)
    c = world.config
    state = world.reset(batch_size=512)
    gen = torch.Generator().manual_seed(6)
    position = torch.rand(512, 2, generator=gen) * c.workspace
    theta = world.camera_theta[torch.randint(c.n_cameras, (512,), generator=gen)]
    lx, ly = geometry.camera_frame(state.points, position, theta)
    every_view = geometry.visible_local(lx, ly, c.range_m, world.ray_offsets) & geometry.in_fov_local(
        lx, ly, c.fov_deg, c.range_m
    )
    traced = []

    def visible(x, *args):
        traced.append(x.shape[0])
        return geometry.visible_local(x, *args)

    args = (c.fov_deg, c.range_m, world.ray_offsets)
    got = geometry.covered_points(state.points, position, theta, *args, visible=visible)
    assert torch.equal(got, every_view) and every_view.any()
    in_fov = geometry.in_fov_local(lx, ly, c.fov_deg, c.range_m).any(1)
    assert traced == [int(in_fov.sum())] and traced[0] < 512
