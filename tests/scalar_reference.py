"""A plain scalar float64 implementation of world.md §2-§7, written from docs/world.md for the tests.

One object, one position, one camera at a time, in numpy and Python floats; no batching
and nothing shared with ``deepcov``: the batched torch world is checked against this.
Besides each decision, ``view`` reports its ``margin``: how close (in metres, or m^2
for the eq. 16 determinant) the closest decision came to its threshold, so a property
test can tell a real disagreement from a draw that sits on a decision boundary.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

TOL = 1e-9  # world.md §3, §5, §6
CAMERAS_DEG = (-85.0, -42.5, 0.0, 42.5, 85.0)  # world.md §4, index 0 .. 4
FOV_DEG, RANGE_M, N_RAYS = 40.0, 10.0, 5  # world.md §5, §6
WORKSPACE, GRID = 20.0, 10  # world.md §1
MOVES = [(0.0, 0.0)] + [(math.cos(math.radians(45 * m)), math.sin(math.radians(45 * m))) for m in range(8)]  # §4


# --------------------------------------------------------------------------- §2 object
def bell(a: float, b: float, c: float, x: np.ndarray) -> np.ndarray:
    return a * np.exp(-((x - b) ** 2) / (2 * c * c))


def boundary_points(a: float, b: float, c: float, n_points: int = 11, n_samples: int = 2001) -> np.ndarray:
    """world.md §2 word for word: 2001 x samples, cumulative chord length, linear interpolation. -> [P, 2]."""
    lo, hi = max(0.0, b - 3 * c), min(WORKSPACE, b + 3 * c)
    x = np.linspace(lo, hi, n_samples)
    y = bell(a, b, c, x)
    length = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    at = length[-1] * np.arange(n_points) / (n_points - 1)
    return np.stack([np.interp(at, length, x), np.interp(at, length, y)], axis=1)


def segments(points) -> list:
    """Segment k joins p_k and p_(k+1 mod P) (world.md §2)."""
    n = len(points)
    return [(points[k], points[(k + 1) % n]) for k in range(n)]


# --------------------------------------------------------------------------- §3 hull, collision
def cross(o, a, b) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def convex_hull(points: np.ndarray) -> list[tuple[float, float]]:
    """Andrew's monotone chain; counter-clockwise vertices, collinear points dropped."""
    pts = sorted({(float(x), float(y)) for x, y in points})
    lower: list[tuple[float, float]] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[tuple[float, float]] = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


def hull_excess(points: np.ndarray, x) -> float:
    """max over hull edges of a_p . x - beta_p (unit outward normals): <= 0 inside, metres outside."""
    hull = convex_hull(points)
    worst = -math.inf
    for k in range(len(hull)):
        (ux, uy), (vx, vy) = hull[k], hull[(k + 1) % len(hull)]
        length = math.hypot(vx - ux, vy - uy)
        nx, ny = (vy - uy) / length, -(vx - ux) / length  # outward for a counter-clockwise hull
        worst = max(worst, nx * (x[0] - ux) + ny * (x[1] - uy))
    return worst


def collides(points: np.ndarray, x) -> bool:
    """Paper eq. 17: x in the closed convex hull of the points, tolerance 1e-9 (world.md §3)."""
    return hull_excess(points, x) <= TOL


def cell_centre(cell: int) -> tuple[float, float]:
    i, j = cell % GRID, cell // GRID
    size = WORKSPACE / GRID
    return ((i + 0.5) * size, (j + 0.5) * size)


# --------------------------------------------------------------------------- §5 field of view
def q_matrix(theta_deg: float) -> np.ndarray:
    """The paper's Q(theta) = [[cos, sin], [-sin, cos]] (eq. 4)."""
    t = math.radians(theta_deg)
    return np.array([[math.cos(t), math.sin(t)], [-math.sin(t), math.cos(t)]])


def fov_triangle(position, theta_deg: float, fov_deg: float = FOV_DEG, range_m: float = RANGE_M) -> np.ndarray:
    """F_t = Q(theta) F_o + x_t as its three vertices [3, 2]: apex, left base corner, right base corner."""
    side = range_m / math.cos(math.radians(fov_deg) / 2)
    base = 2 * side * math.sin(math.radians(fov_deg) / 2)
    f_o = np.array([[0.0, -base / 2, base / 2], [0.0, -range_m, -range_m]])
    return (q_matrix(theta_deg) @ f_o).T + np.asarray(position, dtype=float)


def fov_excess(point, triangle: np.ndarray) -> float:
    """Largest signed distance (metres) of a point outside the triangle's three edge lines; <= 0 inside."""
    area2 = cross(triangle[0], triangle[1], triangle[2])
    sign = 1.0 if area2 > 0 else -1.0  # orientation of the vertices
    worst = -math.inf
    for k in range(3):
        u, v = triangle[k], triangle[(k + 1) % 3]
        worst = max(worst, -sign * cross(u, v, point) / math.dist(u, v))
    return worst


# --------------------------------------------------------------------------- §6 rays
def ray_origins(position, theta_deg: float, fov_deg: float = FOV_DEG, range_m: float = RANGE_M) -> np.ndarray:
    """rho_i = Q(theta) [-b_l/2 + i b_l/4, -h] + x_t, i = 0 .. 4 (world.md §6). -> [5, 2]."""
    side = range_m / math.cos(math.radians(fov_deg) / 2)
    base = 2 * side * math.sin(math.radians(fov_deg) / 2)
    local = np.array([[-base / 2 + i * base / (N_RAYS - 1), -range_m] for i in range(N_RAYS)])
    return local @ q_matrix(theta_deg).T + np.asarray(position, dtype=float)


def solve_eq16(rho, x_t, p, p_hat) -> tuple[float, float, float]:
    """Paper eq. 16 by Cramer's rule: (det, s, r); s and r are nan when det is exactly zero."""
    m00, m01 = x_t[0] - rho[0], p[0] - p_hat[0]
    m10, m11 = x_t[1] - rho[1], p[1] - p_hat[1]
    r0, r1 = p[0] - rho[0], p[1] - rho[1]
    det = m00 * m11 - m01 * m10
    if det == 0.0:
        return det, math.nan, math.nan
    return det, (r0 * m11 - m01 * r1) / det, (m00 * r1 - r0 * m10) / det


def point_segment_distance(p, u, v) -> float:
    """Distance (metres) from point p to the segment u-v."""
    px, py, ux, uy, vx, vy = float(p[0]), float(p[1]), float(u[0]), float(u[1]), float(v[0]), float(v[1])
    dx, dy = vx - ux, vy - uy
    dd = dx * dx + dy * dy
    t = min(1.0, max(0.0, ((px - ux) * dx + (py - uy) * dy) / dd)) if dd > 0 else 0.0
    return math.hypot(px - ux - t * dx, py - uy - t * dy)


@dataclass
class View:
    """What one view sees (world.md §5, §6) and how close it came to a decision boundary.

    ``margin``: distance (metres; m^2 for the eq. 16 determinant) of the closest decision
    from its threshold *with* the 1e-9 tolerances, for comparing float64 implementations.
    ``robust_margin``: distance (metres) of the view from the nearest geometric degeneracy
    (a point on a FOV edge, a vertex on a ray, a ray end on a segment, two hits at the same
    place, a near-parallel pair), for comparing float32 implementations, whose rounding
    (about 1e-6 m here) is far coarser than the tolerance.
    """

    in_fov: list[bool]  # [P]
    visible: list[bool]  # [P]
    covered: list[bool]  # [P]
    visible_segments: list[set[int]]  # per ray
    margin: float
    robust_margin: float


def view(points: np.ndarray, position, theta_deg: float, fov_deg: float = FOV_DEG, range_m: float = RANGE_M) -> View:
    """Coverage of the points from one position and camera angle, by world.md §5-§6."""
    points = [(float(x), float(y)) for x, y in np.asarray(points, dtype=float)]
    x_t = (float(position[0]), float(position[1]))
    n = len(points)
    margins, robust = [], []
    triangle = fov_triangle(x_t, theta_deg, fov_deg, range_m)
    in_fov = []
    for p in points:
        excess = fov_excess(p, triangle)
        margins.append(abs(excess - TOL))
        robust.append(abs(excess))
        in_fov.append(excess <= TOL)
    visible = [False] * n
    seen_segments = []
    for rho in ray_origins(x_t, theta_deg, fov_deg, range_m).tolist():
        ray_length = math.dist(rho, x_t)
        robust.extend(point_segment_distance(p, rho, x_t) for p in points)  # a vertex on the ray
        hits = {}  # segment -> s
        for k, (p, p_hat) in enumerate(segments(points)):
            det, s, r = solve_eq16(rho, x_t, p, p_hat)
            margins.append(abs(abs(det) - TOL))
            robust.append(abs(det) / ray_length)  # near-parallel pair (metres of segment swing)
            robust.extend(point_segment_distance(e, p, p_hat) for e in (rho, x_t))  # a ray end on the segment
            if not abs(det) > TOL:
                continue  # parallel or degenerate: no intersection
            seg_length = math.dist(p, p_hat)
            for value, scale in ((s, ray_length), (r, seg_length)):
                margins.append(scale * min(abs(value + TOL), abs(value - 1 - TOL)))
            if -TOL <= s <= 1 + TOL and -TOL <= r <= 1 + TOL:
                hits[k] = s
        segs = set()
        if hits:
            last = max(hits.values())  # largest s: closest to the sensor, hit last
            for k, s in hits.items():
                if s != last:
                    margins.append(ray_length * abs(last - s - TOL))
                    robust.append(ray_length * (last - s))
                if s >= last - TOL:
                    segs.add(k)
        for k in segs:
            visible[k] = visible[(k + 1) % n] = True
        seen_segments.append(segs)
    covered = [bool(f and v) for f, v in zip(in_fov, visible, strict=True)]
    return View([bool(f) for f in in_fov], visible, covered, seen_segments, min(margins), min(robust))


def covered_mask(points: np.ndarray, position, camera: int, cameras_deg=CAMERAS_DEG) -> int:
    """Bitmask of the points covered from a view (bit k = point k)."""
    return sum(1 << k for k, c in enumerate(view(points, position, cameras_deg[camera]).covered) if c)


# --------------------------------------------------------------------------- §4, §7 one step
@dataclass
class StepResult:
    position: tuple[float, float]
    covered: int  # bitmask
    reward: float
    collided: bool
    blocked: bool
    margin: float  # smallest decision margin of the step (view and collision test), metres


def step(points, position, covered: int, move: int, camera: int, kinematics: str = "grid", step_m: float = 2.0):
    """One step of world.md §4/§7 with (w1, w2, w3) = (1, 100, 2) -> StepResult.

    Grid kinematics: the agent sits on cell centres and goes to the neighbouring cell in
    the move's direction; continuous kinematics: eq. 14, x += step_m [cos, sin].
    """
    dx, dy = MOVES[move]
    if kinematics == "grid":
        size = WORKSPACE / GRID
        i, j = int(position[0] // size) + round(dx), int(position[1] // size) + round(dy)
        dest = cell_centre(i + GRID * j) if 0 <= i < GRID and 0 <= j < GRID else None
    else:
        x, y = position[0] + step_m * dx, position[1] + step_m * dy
        dest = (x, y) if 0 <= x <= WORKSPACE and 0 <= y <= WORKSPACE else None
    blocked = dest is None
    margin = math.inf
    collided = False
    if not blocked:
        excess = hull_excess(points, dest)
        margin = abs(excess - TOL)
        collided = excess <= TOL
        if not collided:
            position = dest
    seen = view(points, position, CAMERAS_DEG[camera])
    mask = sum(1 << k for k, c in enumerate(seen.covered) if c)
    n_new = bin(mask & ~covered).count("1")
    reward = -1.0 - 100.0 * collided + 2.0 * n_new
    return StepResult(tuple(position), covered | mask, reward, collided, blocked, min(margin, seen.margin))
