"""Batched, device-agnostic geometry of the coverage world (SPEC §2, §3, §5, §6).

Pure tensor functions with a leading batch dimension ``B``; no Python loop over
environments, rays, points or segments. Shapes are written ``[B, ...]``; lengths are
metres, angles radians unless a name says ``_deg``. Every function runs unchanged on CPU
and CUDA and in float32 or float64 (the dtype of its inputs).

Notation: ``P`` boundary points (11), ``S = P`` closed-polygon segments, ``R`` rays (5),
``H = P (P - 1) / 2`` candidate hull edges (one per pair of points).
"""

from __future__ import annotations

import math

import torch

TOL = 1e-9  # SPEC §3, §5, §6: the one geometric tolerance


# --------------------------------------------------------------------------- SPEC §2
def x_interval(shape: torch.Tensor, workspace: float) -> tuple[torch.Tensor, torch.Tensor]:
    """The bell's sampled x-range ``[max(0, b - 3c), min(W, b + 3c)]``.

    shape: [B, 3] (a, b, c). Returns (lo, hi), each [B].
    """
    b, c = shape[:, 1], shape[:, 2]
    lo = torch.clamp(b - 3 * c, min=0.0)
    hi = torch.clamp(b + 3 * c, max=workspace)
    return lo, hi


def boundary_points(
    shape: torch.Tensor, n_points: int = 11, n_samples: int = 2001, workspace: float = 20.0
) -> torch.Tensor:
    """Points uniform in arc length along the bell curve (SPEC §2).

    shape: [B, 3] (a, b, c) with a, c > 0 and a non-empty x-range.
    Returns points [B, P, 2], p_0 leftmost, p_(P-1) rightmost.
    """
    a, b, c = shape[:, 0:1], shape[:, 1:2], shape[:, 2:3]
    lo, hi = x_interval(shape, workspace)
    u = torch.linspace(0.0, 1.0, n_samples, dtype=shape.dtype, device=shape.device)
    x = lo[:, None] + (hi - lo)[:, None] * u  # [B, N]
    y = a * torch.exp(-((x - b) ** 2) / (2 * c**2))
    chord = torch.hypot(x.diff(dim=1), y.diff(dim=1))  # [B, N-1]
    length = torch.cat([torch.zeros_like(chord[:, :1]), chord.cumsum(dim=1)], dim=1)  # [B, N]
    k = torch.arange(n_points, dtype=shape.dtype, device=shape.device) / (n_points - 1)
    target = length[:, -1:] * k  # [B, P]
    # Segment j of the sample polyline holds the target: length[j] <= target <= length[j+1].
    j = torch.searchsorted(length, target, right=True).sub_(1).clamp_(0, n_samples - 2)
    l0, l1 = length.gather(1, j), length.gather(1, j + 1)
    w = ((target - l0) / (l1 - l0).clamp_min(torch.finfo(shape.dtype).tiny)).clamp_(0, 1)
    px = x.gather(1, j) * (1 - w) + x.gather(1, j + 1) * w
    py = y.gather(1, j) * (1 - w) + y.gather(1, j + 1) * w
    return torch.stack([px, py], dim=-1)


def segments(points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The closed polygon p_0 -> ... -> p_(P-1) -> p_0 (SPEC §2).

    points: [B, P, 2]. Returns (start, end), each [B, S, 2]; segment k joins p_k and
    p_(k+1 mod P), so segment P-1 is the base chord.
    """
    return points, points.roll(-1, dims=1)


# --------------------------------------------------------------------------- SPEC §3
def _pairs(n_points: int, device) -> tuple[torch.Tensor, torch.Tensor]:
    i, j = torch.triu_indices(n_points, n_points, offset=1, device=device)
    return i, j


def hull_halfplanes(points: torch.Tensor, tol: float = TOL) -> tuple[torch.Tensor, torch.Tensor]:
    """The convex hull of the points as half-planes ``normal . x <= offset`` (SPEC §3).

    Every pair of points is a candidate edge; a pair is a hull edge when all points lie
    on one side of its line (within ``tol``). Non-edges become the always-true half-plane
    ``0 . x <= 1`` so the result has a fixed size H for every batch entry.

    points: [B, P, 2]. Returns normals [B, H, 2] (unit, outward) and offsets [B, H].
    """
    i, j = _pairs(points.shape[1], points.device)
    pi, pj = points[:, i], points[:, j]  # [B, H, 2]
    d = pj - pi
    n = torch.stack([d[..., 1], -d[..., 0]], dim=-1)
    n = n / torch.linalg.vector_norm(n, dim=-1, keepdim=True).clamp_min(torch.finfo(points.dtype).tiny)
    side = torch.einsum("bhk,bpk->bhp", n, points) - (n * pi).sum(-1, keepdim=True)  # [B, H, P]
    # A pair's own endpoints lie on its line exactly; rounding must not reject the edge.
    own = torch.zeros(i.shape[0], points.shape[1], dtype=torch.bool, device=points.device)
    own[torch.arange(i.shape[0], device=points.device), i] = True
    own[torch.arange(i.shape[0], device=points.device), j] = True
    side = side.masked_fill(own, 0.0)
    all_right = (side <= tol).all(-1)  # outward normal is n
    all_left = (side >= -tol).all(-1)  # outward normal is -n
    sign = torch.where(all_right, 1.0, -1.0).to(points.dtype)
    is_edge = all_right | all_left
    normals = torch.where(is_edge[..., None], n * sign[..., None], torch.zeros_like(n))
    offsets = torch.where(is_edge, (normals * pi).sum(-1), torch.ones_like(sign))
    return normals, offsets


def collides(position: torch.Tensor, normals: torch.Tensor, offsets: torch.Tensor, tol: float = TOL) -> torch.Tensor:
    """True where a position lies in the hull, boundary included (paper eq. 17, SPEC §3).

    position: [B, ..., 2]; normals [B, H, 2]; offsets [B, H]. Returns bool [B, ...]:
    the extra dims of ``position`` (e.g. all cells) are broadcast against the hull.
    """
    extra = position.dim() - 2
    shape = (normals.shape[0],) + (1,) * extra + normals.shape[1:]
    n = normals.reshape(shape)
    o = offsets.reshape(shape[:-1])
    return ((position.unsqueeze(-2) * n).sum(-1) <= o + tol).all(-1)


# --------------------------------------------------------------------------- SPEC §5
def fov_lengths(fov_deg: float, range_m: float) -> tuple[float, float]:
    """Side length s and base length b_l of the FOV triangle (paper eq. 2)."""
    half = math.radians(fov_deg) / 2
    side = range_m / math.cos(half)
    return side, 2 * side * math.sin(half)


def rotation(theta: torch.Tensor) -> torch.Tensor:
    """The paper's Q(theta) = [[cos, sin], [-sin, cos]] (eq. 4). theta [...] -> [..., 2, 2]."""
    c, s = torch.cos(theta), torch.sin(theta)
    return torch.stack([torch.stack([c, s], -1), torch.stack([-s, c], -1)], -2)


def ray_directions(camera_deg: torch.Tensor, fov_deg: float, range_m: float, n_rays: int) -> torch.Tensor:
    """Direction ``x_t - rho_i`` of every ray of every camera, independent of position (SPEC §6).

    camera_deg: [K] camera angles. Returns [K, R, 2]: ray i starts at
    rho_i = Q(theta) [-b_l/2 + i b_l/(R-1), -h] + x_t, so x_t - rho_i = -Q(theta) [...].
    """
    _, base = fov_lengths(fov_deg, range_m)
    i = torch.arange(n_rays, dtype=camera_deg.dtype, device=camera_deg.device)
    local = torch.stack([-base / 2 + i * base / (n_rays - 1), torch.full_like(i, -range_m)], -1)  # [R, 2]
    q = rotation(torch.deg2rad(camera_deg))  # [K, 2, 2]
    return -torch.einsum("kij,rj->kri", q, local)


def in_fov(
    points: torch.Tensor, position: torch.Tensor, theta: torch.Tensor, fov_deg: float, range_m: float, tol: float = TOL
) -> torch.Tensor:
    """Whether each point lies in the closed FOV triangle F_t = Q(theta) F_o + x_t (SPEC §5).

    points: [B, P, 2]; position: [B, 2]; theta: [B] radians. Returns bool [B, P].
    """
    rel = points - position[:, None, :]
    # F_o = Q^T (F_t - x_t): local coordinates with the apex at the origin, facing -y.
    local = torch.einsum("bji,bpj->bpi", rotation(theta), rel)
    lx, ly = local[..., 0], local[..., 1]
    slope = math.tan(math.radians(fov_deg) / 2)
    # Edge distances, normalised so that tol is in metres.
    norm = math.hypot(1.0, slope)
    return (ly >= -range_m - tol) & ((lx + slope * ly) / norm <= tol) & ((-lx + slope * ly) / norm <= tol)


# --------------------------------------------------------------------------- SPEC §6
def visible_points(points: torch.Tensor, position: torch.Tensor, directions: torch.Tensor, tol: float = TOL) -> torch.Tensor:
    """Points seen along at least one ray under the last-hit rule (paper eq. 15-16, SPEC §6).

    Ray i is ``rho_i + s (x_t - rho_i)``, s in [0, 1], with ``x_t - rho_i = d_i``. Writing
    q = p - x_t, a point's side of ray i is c = d_i x q (cross product) and its position
    along the ray is u = -q . d_i / |d_i|^2 (u = 0 at the sensor, 1 at rho_i, so s = 1 - u).
    Segment k meets ray i where c changes sign between its endpoints, at
    r = c_k / (c_k - c_(k+1)); c_(k+1) - c_k is minus the determinant of eq. 16, so a
    (numerically) zero difference is a parallel pair, which does not intersect. The
    visible segment is the one with the largest s (smallest u); ties within ``tol`` are
    all visible, and a visible segment makes both its endpoints visible.

    points: [B, P, 2]; position: [B, 2]; directions: [B, R, 2] (from ``ray_directions``).
    Returns bool [B, P].
    """
    q = points - position[:, None, :]  # [B, P, 2]
    dx, dy = directions[..., 0:1], directions[..., 1:2]  # [B, R, 1]
    qx, qy = q[:, None, :, 0], q[:, None, :, 1]  # [B, 1, P]
    side = dx * qy - dy * qx  # [B, R, P]
    along = -(dx * qx + dy * qy) / (dx * dx + dy * dy)  # [B, R, P]
    side_next, along_next = side.roll(-1, dims=2), along.roll(-1, dims=2)  # endpoint k+1 of segment k
    det = side - side_next  # [B, R, S]
    ok = det.abs() > tol
    r = side / torch.where(ok, det, torch.ones_like(det))
    u = along + r * (along_next - along)
    hit = ok & (r >= -tol) & (r <= 1 + tol) & (u >= -tol) & (u <= 1 + tol)
    u = torch.where(hit, u, torch.full_like(u, math.inf))
    nearest = u.amin(dim=2, keepdim=True)  # [B, R, 1]
    seen_segment = hit & (u <= nearest + tol)  # [B, R, S]
    # Point k is an endpoint of segments k-1 and k.
    seen_point = seen_segment | seen_segment.roll(1, dims=2)
    return seen_point.any(dim=1)


def covered_points(
    points: torch.Tensor,
    position: torch.Tensor,
    camera: torch.Tensor,
    camera_deg: torch.Tensor,
    directions: torch.Tensor,
    fov_deg: float,
    range_m: float,
    tol: float = TOL,
) -> torch.Tensor:
    """Points covered from a view: in the FOV and visible along a ray (SPEC §6).

    points: [B, P, 2]; position: [B, 2]; camera: [B] camera index; camera_deg: [K];
    directions: [K, R, 2]. Returns bool [B, P].
    """
    theta = torch.deg2rad(camera_deg[camera])
    seen = visible_points(points, position, directions[camera], tol)
    return seen & in_fov(points, position, theta, fov_deg, range_m, tol)
