"""Batched, device-agnostic geometry of the coverage world (world.md §2, §3, §5, §6).

Pure tensor functions with a leading batch dimension ``B``; no Python loop over
environments, rays, points or segments. Shapes are written ``[B, ...]``; lengths are
metres, angles radians unless a name says ``_deg``. Every function runs unchanged on CPU
and CUDA and in float32 or float64 (the dtype of its inputs).

Notation: ``P`` boundary points (11), ``S = P`` closed-polygon segments, ``R`` rays (5),
``H = 2 P`` hull half-planes (slots for edges; unused slots are always true).
"""

from __future__ import annotations

import functools
import math

import torch

TOL = 1e-9  # world.md §3, §5, §6: the one geometric tolerance


# --------------------------------------------------------------------------- world.md §2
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
    """Points uniform in arc length along the bell curve (world.md §2).

    shape: [B, 3] (a, b, c) with a, c > 0 and a non-empty x-range.
    Returns points [B, P, 2], p_0 leftmost, p_(P-1) rightmost.
    """
    a, b, c = shape[:, 0:1], shape[:, 1:2], shape[:, 2:3]
    lo, hi = x_interval(shape, workspace)
    lo, span = lo[:, None], (hi - lo)[:, None]
    u = torch.linspace(0.0, 1.0, n_samples, dtype=shape.dtype, device=shape.device)
    # x = lo + span u; the curve as exp(-z^2) with z = (x - b) / (sqrt(2) c), affine in u.
    k = 1.0 / (math.sqrt(2.0) * c)
    y = a * torch.exp(-torch.addcmul((lo - b) * k, span * k, u).square())  # [B, N]
    chord = torch.hypot(y.diff(dim=1), span / (n_samples - 1))  # [B, N-1], equal x steps
    length = torch.nn.functional.pad(chord.cumsum(dim=1), (1, 0))  # [B, N] cumulative, from 0
    frac = torch.arange(n_points, dtype=shape.dtype, device=shape.device) / (n_points - 1)
    target = length[:, -1:] * frac  # [B, P]
    # Sample interval j holds the target: length[j] <= target <= length[j+1].
    j = torch.searchsorted(length, target, right=True).sub_(1).clamp_(0, n_samples - 2)
    l0, l1 = length.gather(1, j), length.gather(1, j + 1)
    w = ((target - l0) / (l1 - l0).clamp_min(torch.finfo(shape.dtype).tiny)).clamp_(0, 1)
    px = lo + span * ((j.to(shape.dtype) + w) / (n_samples - 1))
    py = torch.lerp(y.gather(1, j), y.gather(1, j + 1), w)
    return torch.stack([px, py], dim=-1)


def segments(points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The closed polygon p_0 -> ... -> p_(P-1) -> p_0 (world.md §2).

    points: [B, P, 2]. Returns (start, end), each [B, S, 2]; segment k joins p_k and
    p_(k+1 mod P), so segment P-1 is the base chord.
    """
    return points, points.roll(-1, dims=1)


# --------------------------------------------------------------------------- world.md §3
def hull_halfplanes(points: torch.Tensor, tol: float = TOL, merge: bool = False) -> tuple[torch.Tensor, torch.Tensor]:
    """The convex hull of the points as half-planes ``normal . x <= offset`` (world.md §3).

    Every pair of points is a candidate edge; a pair is a hull edge when all points lie
    on one side of its line (within ``tol``, or the dtype's rounding of coordinates of size
    |p| when that is larger: collinear points, the sides of a box, must not be split by
    rounding). Unused slots hold the always-true half-plane ``0 . x <= 1`` so the result has
    a fixed size H for every batch entry.

    points: [B, P, 2]. A hull of P points has at most P edges, more only as repeats: every pair of
    collinear points on a hull line is an edge. ``merge`` drops the edges whose half-plane repeats an
    earlier one's (within the tolerance), so that objects with collinear points (boxes, polygons) fit
    in the 2P slots kept; the bell's points are in general position and skip it. Returns normals
    [B, 2P, 2] (unit, outward) and offsets [B, 2P].
    """
    # Under torch.compile the constants are traced into the graph instead (dynamo warns on a cache).
    pairs = _pairs.__wrapped__ if torch.compiler.is_compiling() else _pairs
    i, j, own = pairs(points.shape[1], points.device)
    pi, pj = points[:, i], points[:, j]  # [B, H, 2]
    d = pj - pi
    n = torch.stack([d[..., 1], -d[..., 0]], dim=-1)
    n = n / torch.linalg.vector_norm(n, dim=-1, keepdim=True).clamp_min(torch.finfo(points.dtype).tiny)
    side = torch.einsum("bhk,bpk->bhp", n, points) - (n * pi).sum(-1, keepdim=True)  # [B, H, P]
    # A pair's own endpoints lie on its line exactly; rounding must not reject the edge.
    side = side.masked_fill(own, 0.0)
    scale = points.abs().amax(dim=(1, 2))[:, None]  # [B, 1]
    tol = torch.clamp(64 * torch.finfo(points.dtype).eps * scale, min=tol)  # float64: stays 1e-9
    all_right = side.amax(-1) <= tol  # outward normal is n (a float reduction beats a bool one)
    all_left = side.amin(-1) >= -tol  # outward normal is -n
    sign = torch.where(all_right, 1.0, -1.0).to(points.dtype)
    is_edge = all_right | all_left
    if merge:  # an edge on the line of an earlier edge, same side, adds nothing
        outward = n * sign[..., None]
        offset = (outward * pi).sum(-1)
        close_n = (outward[:, :, None] - outward[:, None]).abs().amax(-1) <= (8 * tol / scale)[..., None]
        close_o = (offset[:, :, None] - offset[:, None]).abs() <= 8 * tol[..., None]
        earlier = torch.ones(n.shape[1], n.shape[1], dtype=torch.bool, device=n.device).tril(-1)  # [h, h' < h]
        is_edge = is_edge & ~(close_n & close_o & earlier & is_edge[:, None, :]).any(-1)
    normals = torch.where(is_edge[..., None], n * sign[..., None], torch.zeros_like(n))
    offsets = torch.where(is_edge, (normals * pi).sum(-1), torch.ones_like(sign))
    # Keep the edges first and 2P slots, so collision tests cost [B, 2P] instead of [B, H].
    keep = min(normals.shape[1], 2 * points.shape[1])
    order = torch.argsort(is_edge.to(torch.int8), dim=1, descending=True, stable=True)[:, :keep]
    return normals.gather(1, order[..., None].expand(-1, -1, 2)), offsets.gather(1, order)


@functools.lru_cache(maxsize=8)
def _pairs(p: int, device: torch.device) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Pairs i < j of p points [H], [H] and each pair's own endpoints [H, p]; built once per (p, device)."""
    i, j = torch.triu_indices(p, p, offset=1, device=device)
    own = torch.zeros(i.shape[0], p, dtype=torch.bool, device=device)
    rows = torch.arange(i.shape[0], device=device)
    own[rows, i] = True
    own[rows, j] = True
    return i, j, own


def collides(position: torch.Tensor, normals: torch.Tensor, offsets: torch.Tensor, tol: float = TOL) -> torch.Tensor:
    """True where a position lies in the hull, boundary included (paper eq. 17, world.md §3).

    position: [B, ..., 2]; normals [B, H, 2]; offsets [B, H]. Returns bool [B, ...]:
    the extra dims of ``position`` (e.g. all cells) are broadcast against the hull.
    """
    flat = position.reshape(position.shape[0], -1, 2)  # [B, M, 2]
    dots = torch.bmm(flat, normals.transpose(1, 2))  # [B, M, H]
    inside = (dots - offsets[:, None, :]).amax(-1) <= tol
    return inside.reshape(position.shape[:-1])


def segment_crosses(
    start: torch.Tensor, end: torch.Tensor, normals: torch.Tensor, offsets: torch.Tensor, tol: float = TOL
) -> torch.Tensor:
    """True where the segment ``start`` -> ``end`` [B, 2] meets the hull, boundary included (continuous.md §3).

    Clipping (Cyrus-Beck): the segment's points ``start + t (end - start)``, t in [0, 1], inside half-plane h
    satisfy ``a_h + t b_h <= tol`` with ``a_h = n_h . start - o_h`` and ``b_h = n_h . (end - start)``; the segment
    meets the hull when one t satisfies every h. normals [B, H, 2], offsets [B, H] (``hull_halfplanes``: unused
    slots ``0 . x <= 1`` hold for every t). Returns bool [B]; an end inside the hull is a crossing, like
    ``collides``.
    """
    a = (normals * start[:, None]).sum(-1) - offsets  # [B, H]
    b = (normals * (end - start)[:, None]).sum(-1)
    bound = (tol - a) / torch.where(b == 0, torch.ones_like(b), b)  # the t where the segment meets line h
    inf = torch.full_like(a, torch.inf)
    t_low = torch.where(b < 0, bound, -inf).amax(-1).clamp_min(0.0)
    t_high = torch.where(b > 0, bound, inf).amin(-1).clamp_max(1.0)
    parallel_outside = ((b == 0) & (a > tol)).any(-1)
    return (t_low <= t_high) & ~parallel_outside


def object_geometry(
    shape: torch.Tensor, cells: torch.Tensor, n_points: int, n_samples: int, workspace: float
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Everything a reset derives from bells ``shape`` [B, 3] (world.md §2, §3): points [B, P, 2],
    hull normals [B, H, 2] and offsets [B, H], and which cell centres ``cells`` [C, 2] are free [B, C]."""
    points = boundary_points(shape, n_points, n_samples, workspace)
    return (points, *_free_cells(points, cells, *hull_halfplanes(points)))


def points_geometry(points: torch.Tensor, cells: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The hull of objects ``points`` [B, P, 2] (normals [B, H, 2], offsets [B, H]) and which cell
    centres ``cells`` [C, 2] lie outside it [B, C] (world.md §3): all the world needs of any object."""
    return _free_cells(points, cells, *hull_halfplanes(points, merge=True))


def _free_cells(points, cells, normals, offsets):
    free = ~collides(cells.expand(points.shape[0], -1, -1), normals, offsets)
    return normals, offsets, free


# --------------------------------------------------------------------------- world.md §5
def fov_lengths(fov_deg: float, range_m: float) -> tuple[float, float]:
    """Side length s and base length b_l of the FOV triangle (paper eq. 2)."""
    half = math.radians(fov_deg) / 2
    side = range_m / math.cos(half)
    return side, 2 * side * math.sin(half)


def rotation(theta: torch.Tensor) -> torch.Tensor:
    """The paper's Q(theta) = [[cos, sin], [-sin, cos]] (eq. 4), the one camera rotation. theta [...] -> [..., 2, 2].

    A camera-frame point q is at q Q^T + x_t in the world (rows as points); ``camera_frame`` is
    the inverse, written out elementwise for speed.
    """
    c, s = torch.cos(theta), torch.sin(theta)
    return torch.stack([torch.stack([c, s], -1), torch.stack([-s, c], -1)], -2)


def camera_axis(theta: torch.Tensor) -> torch.Tensor:
    """The camera's centre line Q(theta) (0, -1) = (-sin theta, -cos theta) (world.md §5). theta [...] -> [..., 2]."""
    return -rotation(theta)[..., :, 1]


def to_world(local: torch.Tensor, position: torch.Tensor, theta: torch.Tensor) -> torch.Tensor:
    """Camera-frame points local [B, M, 2] of views at ``position`` [B, 2], ``theta`` [B] -> world points [B, M, 2]."""
    return local @ rotation(theta).transpose(-1, -2) + position[:, None]


def camera_frame(
    points: torch.Tensor, position: torch.Tensor, theta: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Points in the camera's frame: F_o coordinates, Q(theta)^T (p - x_t) (world.md §5).

    In this frame the apex is at the origin and the FOV faces -y. Rotations keep the
    dot and cross products that the ray test uses, so every test below runs here.
    points: [B, P, 2]; position: [B, 2]; theta: [B] radians. Returns (lx, ly), each [B, P].
    """
    rel = points - position[:, None, :]
    c, s = torch.cos(theta)[:, None], torch.sin(theta)[:, None]
    rx, ry = rel[..., 0], rel[..., 1]
    return c * rx - s * ry, s * rx + c * ry


def in_fov_local(lx: torch.Tensor, ly: torch.Tensor, fov_deg: float, range_m: float, tol: float = TOL) -> torch.Tensor:
    """Whether camera-frame points lie in the closed triangle F_o (world.md §5). [B, P] -> bool [B, P]."""
    slope = math.tan(math.radians(fov_deg) / 2)
    norm = math.hypot(1.0, slope)  # edge distances in metres, so tol is in metres
    return (ly >= -range_m - tol) & ((lx + slope * ly) / norm <= tol) & ((slope * ly - lx) / norm <= tol)


def in_fov(
    points: torch.Tensor, position: torch.Tensor, theta: torch.Tensor, fov_deg: float, range_m: float, tol: float = TOL
) -> torch.Tensor:
    """Whether each point lies in F_t = Q(theta) F_o + x_t. points [B, P, 2], position [B, 2], theta [B] -> [B, P]."""
    return in_fov_local(*camera_frame(points, position, theta), fov_deg, range_m, tol)


def ray_offsets(fov_deg: float, range_m: float, n_rays: int, dtype=torch.float64, device=None) -> torch.Tensor:
    """x-coordinate of each ray's origin on the FOV base in the camera frame (world.md §6).

    Ray i starts at rho_i = (x_i, -h) with x_i = -b_l/2 + i b_l/(R-1) and ends at the
    sensor (0, 0). Returns [R].
    """
    _, base = fov_lengths(fov_deg, range_m)
    return -base / 2 + torch.arange(n_rays, dtype=dtype, device=device) * (base / (n_rays - 1))


# --------------------------------------------------------------------------- world.md §6
def visible_local(
    lx: torch.Tensor, ly: torch.Tensor, range_m: float, offsets: torch.Tensor, tol: float = TOL
) -> torch.Tensor:
    """Points seen along at least one ray under the last-hit rule (paper eq. 15-16, world.md §6).

    In the camera frame ray i runs from rho_i = (x_i, -h) to the sensor at the origin,
    direction d_i = (-x_i, h). A point q has side c = d_i x q = -(h q_x + x_i q_y) of the
    ray and position u = -q . d_i / |d_i|^2 along it (u = 0 at the sensor, 1 at rho_i, so
    the paper's s is 1 - u). Segment k meets ray i where c changes sign between its
    endpoints, at r = c_k / (c_k - c_(k+1)); c_(k+1) - c_k is minus the determinant of
    eq. 16, so a (numerically) zero difference is a parallel pair and does not intersect.
    The visible segment of a ray is the one with the largest s (smallest u); ties within
    ``tol`` are all visible, and a visible segment makes both its endpoints visible.

    lx, ly: [B, P] camera-frame points; offsets: [R] from ``ray_offsets``. Returns bool [B, P].
    """
    u, nearest, tol_u, _ = _ray_segment_hits(lx, ly, range_m, offsets, tol)
    seen_segment = (u <= nearest + tol_u).any(dim=1)  # [B, S]
    return seen_segment | seen_segment.roll(1, dims=1)  # point k ends segments k-1 and k


def _ray_segment_hits(lx: torch.Tensor, ly: torch.Tensor, range_m: float, offsets: torch.Tensor, tol: float):
    """The ray algebra of ``visible_local``: u [B, R, S], where ray i meets segment k, scaled by |d_i|^2 (inf
    for a miss); nearest [B, R, 1], the smallest u of each ray (-inf for a ray that hits nothing); the
    scaled tolerance tol_u and the scale |d_i|^2, each [1, R, 1]."""
    x = offsets.to(lx.dtype)[None, :, None]  # [1, R, 1]
    # Points with the first one repeated at the end: segment k joins columns k and k+1.
    qx = torch.cat([lx, lx[:, :1]], dim=1)[:, None, :]  # [B, 1, P+1]
    qy = torch.cat([ly, ly[:, :1]], dim=1)[:, None, :]
    side = torch.addcmul((-range_m) * qx, x, qy, value=-1.0)  # [B, R, P+1]
    # u |d_i|^2 = x_i q_x - h q_y: the scale |d_i|^2 > 0 is moved onto the thresholds instead.
    along = torch.addcmul((-range_m) * qy, x, qx)
    scale = x * x + range_m * range_m  # [1, R, 1]
    tol_u, top_u = tol * scale, (1 + tol) * scale
    det = side[..., :-1] - side[..., 1:]  # [B, R, S]
    r = side[..., :-1] / det  # inf or nan where det == 0: the range tests below then fail
    u = torch.lerp(along[..., :-1], along[..., 1:], r)
    miss = (det.abs() <= tol) | (r.clamp(-tol, 1 + tol) != r) | (torch.clamp(u, -tol_u, top_u) != u)
    u = u.masked_fill_(miss, math.inf)
    nearest = u.amin(dim=2, keepdim=True)  # [B, R, 1]
    nearest = nearest.masked_fill_(nearest == math.inf, -math.inf)  # a ray that hits nothing sees nothing
    return u, nearest, tol_u, scale


def ray_origins(position: torch.Tensor, theta: torch.Tensor, range_m: float, offsets: torch.Tensor) -> torch.Tensor:
    """The rays' origins rho_i = Q(theta) (x_i, -h) + x_t on the FOV base (world.md §6). [B, 2], [B] -> [B, R, 2]."""
    x = offsets.to(position.dtype)
    local = torch.stack([x, torch.full_like(x, -range_m)], -1).expand(position.shape[0], -1, -1)
    return to_world(local, position, theta)


def ray_hits(
    points: torch.Tensor,
    position: torch.Tensor,
    theta: torch.Tensor,
    range_m: float,
    offsets: torch.Tensor,
    tol: float = TOL,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Where each ray of a view is last hit before the sensor, and the segments it sees (world.md §6): the
    tracer's own algebra (``visible_local``), for drawing.

    points [B, P, 2], position [B, 2], theta [B] radians, offsets [R]. Returns hits [B, R, 2] (NaN for a
    ray that meets no segment) and seen [B, R, S] bool (ties included).
    """
    lx, ly = camera_frame(points, position, theta)
    u, nearest, tol_u, scale = _ray_segment_hits(lx, ly, range_m, offsets, tol)
    along = (nearest / scale)[..., 0].clamp(0, 1)  # [B, R]: 0 at the sensor, 1 at rho_i
    origins = ray_origins(position, theta, range_m, offsets)
    hits = position[:, None] + along[..., None] * (origins - position[:, None])
    hits = torch.where(torch.isfinite(nearest), hits, torch.nan)
    return hits, u <= nearest + tol_u


def covered_points(
    points: torch.Tensor,
    position: torch.Tensor,
    theta: torch.Tensor,
    fov_deg: float,
    range_m: float,
    offsets: torch.Tensor,
    tol: float = TOL,
    visible=visible_local,
) -> torch.Tensor:
    """Points covered from a view: in the FOV and visible along a ray (world.md §6).

    points: [B, P, 2]; position: [B, 2]; theta: [B] radians; offsets: [R] ray origins
    (``ray_offsets``). Returns bool [B, P]. A view with no point in its FOV covers nothing,
    so only the others go through ``visible`` (``visible_local`` or a chunked / compiled
    equivalent): about a third of random-action views. Costs one host sync.
    """
    lx, ly = camera_frame(points, position, theta)
    in_fov = in_fov_local(lx, ly, fov_deg, range_m, tol)
    look = in_fov.any(1).nonzero().squeeze(1)
    seen = torch.zeros_like(in_fov)
    if look.numel() > 0:
        seen.index_copy_(0, look, visible(lx.index_select(0, look), ly.index_select(0, look), range_m, offsets, tol))
    return seen & in_fov
