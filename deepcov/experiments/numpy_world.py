"""A straightforward per-environment numpy implementation of docs/world.md, for ``deepcov bench``.

Written from docs/world.md alone, as someone new to the project would write it: one Python
object per environment, float64, numpy vectorised over the rays and segments of one
view (and over the cells at reset), and a Python loop over environments in the caller.
Grid kinematics and random objects only (what the benchmark steps). Its step agrees
with ``deepcov.sim.world.World`` on the same objects, starts and actions (tests check it).
"""

from __future__ import annotations

import math
import time

import numpy as np

# world.md §1-§7, the paper's setup.
WORKSPACE, GRID, CELL = 20.0, 10, 2.0
N_POINTS, N_SAMPLES = 11, 2001
SHAPE_LOW, SHAPE_HIGH = np.array([1.0, 5.0, 1.0]), np.array([18.0, 15.0, 4.0])
FOV_DEG, RANGE_M, N_RAYS = 40.0, 10.0, 5
CAMERAS_DEG = (-85.0, -42.5, 0.0, 42.5, 85.0)
W1, W2, W3, MAX_STEPS = 1.0, 100.0, 2.0, 100
TOL = 1e-9
# world.md §4: move 0 stays, move m heads (m - 1) * 45 degrees, snapped to the neighbouring cell.
MOVES = np.array([(0, 0), (1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1)])
SIDE = RANGE_M / math.cos(math.radians(FOV_DEG) / 2)  # s_l, paper eq. 2
BASE = 2 * SIDE * math.sin(math.radians(FOV_DEG) / 2)  # b_l
_I, _J = np.meshgrid(np.arange(GRID), np.arange(GRID), indexing="xy")
CENTRES = np.stack([(_I.ravel() + 0.5) * CELL, (_J.ravel() + 0.5) * CELL], -1)  # [100, 2], cell = i + 10 j


def boundary_points(a: float, b: float, c: float) -> np.ndarray:
    """world.md §2: 11 points uniform in arc length along the bell over [b - 3c, b + 3c] ∩ [0, W]. -> [11, 2]."""
    x = np.linspace(max(0.0, b - 3 * c), min(WORKSPACE, b + 3 * c), N_SAMPLES)
    y = a * np.exp(-((x - b) ** 2) / (2 * c * c))
    length = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    at = length[-1] * np.arange(N_POINTS) / (N_POINTS - 1)
    return np.stack([np.interp(at, length, x), np.interp(at, length, y)], -1)


def convex_hull(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """world.md §3: hull edges as unit outward normals [E, 2] and offsets [E] (Andrew's monotone chain)."""
    pts = sorted(map(tuple, points))

    def half(seq):
        chain = []
        for p in seq:
            while len(chain) >= 2 and _cross(chain[-2], chain[-1], p) <= 0:
                chain.pop()
            chain.append(p)
        return chain[:-1]

    ring = np.array(half(pts) + half(pts[::-1]))  # counter-clockwise
    edge = np.roll(ring, -1, axis=0) - ring
    normal = np.stack([edge[:, 1], -edge[:, 0]], -1)  # right of a counter-clockwise edge = outward
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    return normal, (normal * ring).sum(1)


def _cross(o, a, b) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def rotation(theta: float) -> np.ndarray:
    """The paper's Q(theta) = [[cos, sin], [-sin, cos]] (eq. 4)."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, s], [-s, c]])


class CoverageEnv:
    """One environment of docs/world.md; ``rng`` draws its objects and start cells."""

    def __init__(self, rng: np.random.Generator):
        self.rng = rng
        self.reset()

    def reset(self, shape=None, start_cell: int | None = None) -> None:
        """world.md §2-§4, §7: a new object (random unless given) and a start cell among the free ones."""
        if shape is None:
            shape = SHAPE_LOW + (SHAPE_HIGH - SHAPE_LOW) * self.rng.random(3)
        self.points = boundary_points(*shape)
        self.seg_start, self.seg_end = self.points, np.roll(self.points, -1, axis=0)  # segment k: p_k -> p_k+1
        self.normals, self.offsets = convex_hull(self.points)
        self.free = ~self.collides(CENTRES)
        self.cell = int(self.rng.choice(np.flatnonzero(self.free))) if start_cell is None else int(start_cell)
        self.covered = np.zeros(N_POINTS, dtype=bool)
        self.t = 0

    def collides(self, x: np.ndarray) -> np.ndarray:
        """world.md §3 (eq. 17): positions [n, 2] inside the hull, boundary included. -> bool [n]."""
        return (x @ self.normals.T <= self.offsets + TOL).all(-1)

    def step(self, action: int) -> tuple[float, bool, bool]:
        """world.md §4, §7: apply action = move * 5 + camera; return (reward, terminated, truncated)."""
        move, camera = divmod(int(action), len(CAMERAS_DEG))
        i, j = self.cell % GRID + MOVES[move, 0], self.cell // GRID + MOVES[move, 1]
        collided = False
        if 0 <= i < GRID and 0 <= j < GRID:  # otherwise blocked: stay, no penalty
            dest = i + GRID * j
            collided = not self.free[dest]
            if not collided:
                self.cell = dest
        seen = self.view(CENTRES[self.cell], math.radians(CAMERAS_DEG[camera]))
        n_new = int((seen & ~self.covered).sum())
        self.covered |= seen
        self.t += 1
        terminated = bool(self.covered.all())
        return -W1 - W2 * collided + W3 * n_new, terminated, self.t >= MAX_STEPS and not terminated

    def view(self, x: np.ndarray, theta: float) -> np.ndarray:
        """world.md §5-§6: points covered from position x [2] with camera angle theta (radians). -> bool [11]."""
        q = rotation(theta)
        # FOV triangle: apex x, base corners Q [-+b_l/2, -h] + x; closed, with a distance tolerance.
        corners = np.array([[0.0, 0.0], [-BASE / 2, -RANGE_M], [BASE / 2, -RANGE_M]]) @ q.T + x
        edge = np.roll(corners, -1, axis=0) - corners  # [3, 2]
        rel = self.points[:, None, :] - corners[None]  # [11, 3, 2]
        dist = (edge[None, :, 0] * rel[..., 1] - edge[None, :, 1] * rel[..., 0]) / np.linalg.norm(edge, axis=1)
        orient = np.sign(edge[0, 0] * edge[1, 1] - edge[0, 1] * edge[1, 0])
        in_fov = (orient * dist >= -TOL).all(1)
        # Rays rho_i + s (x - rho_i) against segments p + r (p' - p): eq. 16 by Cramer's rule, [R, S].
        local = np.stack([-BASE / 2 + np.arange(N_RAYS) * BASE / (N_RAYS - 1), np.full(N_RAYS, -RANGE_M)], -1)
        rho = local @ q.T + x  # [R, 2]
        d = (x - rho)[:, None, :]  # [R, 1, 2]
        e = (self.seg_end - self.seg_start)[None]  # [1, S, 2]
        w = self.seg_start[None] - rho[:, None, :]  # [R, S, 2]
        det = e[..., 0] * d[..., 1] - d[..., 0] * e[..., 1]  # det [d, -e]
        safe = np.where(np.abs(det) > TOL, det, 1.0)
        s = (e[..., 0] * w[..., 1] - w[..., 0] * e[..., 1]) / safe
        r = (d[..., 0] * w[..., 1] - w[..., 0] * d[..., 1]) / safe
        hit = (np.abs(det) > TOL) & (s >= -TOL) & (s <= 1 + TOL) & (r >= -TOL) & (r <= 1 + TOL)
        s = np.where(hit, s, -np.inf)
        last = hit & (s >= s.max(1, keepdims=True) - TOL)  # [R, S]: the segment nearest the sensor, ties kept
        seen_segment = last.any(0)  # [S]
        visible = seen_segment | np.roll(seen_segment, 1)  # p_k ends segments k - 1 and k
        return in_fov & visible


def steps_per_second(n_envs: int, n_steps: int, seed: int = 0, progress=None) -> float:
    """Environment steps per second over ``n_steps`` steps in total, round-robin over ``n_envs``
    environments, with random actions and a reset whenever an episode ends."""
    rng = np.random.default_rng(seed)
    envs = [CoverageEnv(rng) for _ in range(n_envs)]
    actions = rng.integers(0, len(MOVES) * len(CAMERAS_DEG), n_steps)
    start = time.perf_counter()
    for k, action in enumerate(actions):
        env = envs[k % n_envs]
        _, terminated, truncated = env.step(action)
        if terminated or truncated:
            env.reset()
        if progress is not None and k % 256 == 255:
            progress(256)
    return n_steps / (time.perf_counter() - start)
