"""One batched ray tracer against triangles, in torch, the same code on CPU and CUDA.

Rays are ``origin + t * direction`` for t in (0, t_max); a ray is blocked when it meets a triangle
strictly inside that range. The test is Plucker's, written as matrix products so the hardware's GEMM does
the work: a ray's line crosses a triangle when its three edges are all on one side of the line (the
permuted inner products of the line's and each edge's Plucker coordinates share a sign), and the
segment's ends lie on opposite sides of the triangle's plane. Work is chunked over rays and triangles so
temporaries stay near ``CHUNK`` ray-triangle pairs, on any batch size.

``any_hit`` on more than ``CULL_ABOVE`` triangles first sorts them along a Morton curve into clusters of
``CLUSTER`` and tests each ray against each cluster's bounding box (padded by ``BOX_PAD``, so the culling
only ever drops pairs the exact test would reject); only the rays that reach a box and have no hit yet are
tested against its triangles. The boxes' test and the gathering of the rays that pass take one host sync
per cluster: the tables are built once per mesh, so this is off the stepping path.
"""

from __future__ import annotations

import math

import torch

CHUNK = 1 << 22  # ray-triangle pairs per block (a few [S, T] float32 temporaries of 16 MB each)
CLUSTER = 32  # triangles per bounding box of any_hit's culling
CULL_ABOVE = 2 * CLUSTER  # any_hit culls by boxes on more triangles than this
BOX_PAD = 1e-4  # metres added to every side of a cluster's box (plus the growth of its triangles)


def triangle_frames(triangles: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """triangles [T, 3, 3] -> (v0, e1, e2), each [T, 3]: a corner and the two edges leaving it."""
    v0 = triangles[:, 0]
    return v0, triangles[:, 1] - v0, triangles[:, 2] - v0


def _edge_lines(triangles: torch.Tensor) -> torch.Tensor:
    """[6, 3T]: each edge a -> b of every triangle as the Plucker vector (a x (b - a), b - a), as columns."""
    a = triangles
    b = triangles.roll(-1, dims=1)
    e = b - a
    return torch.cat([torch.linalg.cross(a, e, dim=-1), e], dim=-1).permute(2, 1, 0).reshape(6, -1)


def _hit_blocks(origins, directions, t_max, triangles, grow):
    """Yield (first ray, hits [S_block, T_block] bool) over blocks of rays and triangles."""
    s = origins.shape[0]
    dtype = origins.dtype
    t_max = torch.as_tensor(t_max, dtype=dtype, device=origins.device).expand(s)
    triangles = triangles.to(dtype)
    n_tri = triangles.shape[0]
    tri_chunk = min(n_tri, CHUNK)
    ray_chunk = max(1, CHUNK // tri_chunk)
    for t0 in range(0, n_tri, tri_chunk):
        tri = triangles[t0 : t0 + tri_chunk]
        t = tri.shape[0]
        edges = _edge_lines(tri)  # [6, 3t], column k * t + j: edge k of triangle j
        v0, e1, e2 = triangle_frames(tri)
        normal = torch.linalg.cross(e1, e2, dim=-1)
        normal = normal / normal.norm(dim=-1, keepdim=True)
        offset = (normal * v0).sum(-1)
        for r0 in range(0, s, ray_chunk):
            o, d = origins[r0 : r0 + ray_chunk], directions[r0 : r0 + ray_chunk]
            line = torch.cat([d, torch.linalg.cross(o, d, dim=-1)], dim=-1)  # (direction, moment) [S, 6]
            sides = (line @ edges).view(-1, 3, t)  # permuted inner products [S, 3, t]
            total = sides.sum(1)
            crossed = (sides * total.sign()[:, None] >= -grow * total.abs()[:, None]).all(1) & (total != 0)
            start = o @ normal.T - offset  # signed distance of each ray's origin to each plane [S, t]
            along = d @ normal.T
            end = start + t_max[r0 : r0 + ray_chunk, None] * along
            across = torch.where(torch.isinf(end), start * along < 0, start * end < 0)
            yield r0, crossed & across


def any_hit(
    origins: torch.Tensor,
    directions: torch.Tensor,
    t_max: torch.Tensor | float,
    triangles: torch.Tensor,
    grow: float = 0.0,
    clustered: bool = False,
) -> torch.Tensor:
    """Whether each ray meets a triangle with t in (0, t_max).

    origins, directions [S, 3]; t_max [S] or a float (``inf`` for unbounded rays); triangles [T, 3, 3];
    ``grow`` widens every triangle by that much in barycentric coordinates (negative shrinks it), which is
    how the tests bound the rays that graze an edge. ``clustered``: the triangles are already in ``clusters``'
    order (a caller tracing one mesh many times sorts it once). Returns bool [S].
    """
    if triangles.shape[0] > CULL_ABOVE:
        return _culled_any_hit(origins, directions, t_max, triangles, grow, clustered)
    return _dense_any_hit(origins, directions, t_max, triangles, grow)


def _dense_any_hit(origins, directions, t_max, triangles, grow):
    """``any_hit`` testing every ray against every triangle."""
    hit = torch.zeros(origins.shape[0], dtype=torch.bool, device=origins.device)
    if triangles.shape[0]:
        for r0, hits in _hit_blocks(origins, directions, t_max, triangles, grow):
            hit[r0 : r0 + hits.shape[0]] |= hits.any(dim=1)
    return hit


def clusters(triangles: torch.Tensor) -> torch.Tensor:
    """The triangles [T, 3, 3] in Morton order of their centroids (1024 levels per axis): long [T], read in
    consecutive runs of ``CLUSTER`` as spatially compact clusters."""
    centre = triangles.mean(dim=1)
    lo, hi = centre.amin(0), centre.amax(0)
    q = ((centre - lo) / (hi - lo).clamp(min=1e-12) * 1023).long().clamp(0, 1023)
    code = torch.zeros_like(q[:, 0])
    for bit in range(10):
        for axis in range(3):
            code |= ((q[:, axis] >> bit) & 1) << (3 * bit + axis)
    return code.argsort()


def in_clusters(triangles: torch.Tensor) -> torch.Tensor:
    """triangles [T, 3, 3] in ``clusters``' order (what ``any_hit(..., clustered=True)`` reads)."""
    return triangles[clusters(triangles)]


def _culled_any_hit(origins, directions, t_max, triangles, grow, clustered=False):
    """``any_hit`` through bounding boxes of Morton clusters (module docstring); the same answer as the
    dense test (the boxes only drop pairs that cannot meet)."""
    s = origins.shape[0]
    dtype = origins.dtype
    t_max = torch.as_tensor(t_max, dtype=dtype, device=origins.device).expand(s)
    triangles = triangles.to(dtype)
    if not clustered:
        triangles = in_clusters(triangles)
    n_tri = triangles.shape[0]
    k = -(-n_tri // CLUSTER)
    padded = torch.cat([triangles, triangles[-1:].expand(k * CLUSTER - n_tri, 3, 3)])  # repeats: boxes only
    corners = padded.reshape(k, CLUSTER * 3, 3)
    lo, hi = corners.amin(1), corners.amax(1)  # [K, 3]
    pad = BOX_PAD + 2 * abs(grow) * (hi - lo).amax(-1, keepdim=True)
    lo, hi = lo - pad, hi + pad
    tiny = torch.finfo(dtype).tiny
    inv = 1.0 / torch.where(directions.abs() < tiny, torch.full_like(directions, tiny), directions)  # finite
    reach = torch.empty(s, k, dtype=torch.bool, device=origins.device)
    step = max(1, CHUNK // (4 * k))
    for r0 in range(0, s, step):
        o, i = origins[r0 : r0 + step, None], inv[r0 : r0 + step, None]  # [S, 1, 3]
        t1, t2 = (lo - o) * i, (hi - o) * i  # [S, K, 3] where the ray crosses each box's slabs
        near = torch.minimum(t1, t2).amax(-1)
        far = torch.maximum(t1, t2).amin(-1)
        reach[r0 : r0 + step] = (near <= far) & (far >= 0) & (near <= t_max[r0 : r0 + step, None])
    hit = torch.zeros(s, dtype=torch.bool, device=origins.device)
    for j in range(k):
        rays = (reach[:, j] & ~hit).nonzero().squeeze(1)
        if rays.numel():
            tri = triangles[j * CLUSTER : (j + 1) * CLUSTER]
            hit[rays] |= _dense_any_hit(origins[rays], directions[rays], t_max[rays], tri, grow)
    return hit


def winding_number(points: torch.Tensor, triangles: torch.Tensor) -> torch.Tensor:
    """The generalized winding number of each point [S, 3] (Jacobson et al. 2013): the solid angle the
    triangles [T, 3, 3] subtend there (signed by their winding, counter-clockwise seen from outside) over 4 pi:
    [S] float. 1 inside a closed surface and 0 outside, 2 inside two overlapping shells, and in between near
    the holes of an open one. Van Oosterom and Strackee's formula, per triangle, chunked."""
    out = torch.zeros(points.shape[0], dtype=torch.float64, device=points.device)
    tri = triangles.to(points.dtype)  # in the points' precision (float32 for cells), summed in float64
    step = max(1, CHUNK // (4 * max(tri.shape[0], 1)))
    for s0 in range(0, points.shape[0], step):
        r = tri[None] - points[s0 : s0 + step, None, None]  # [S, T, 3 corners, 3]
        a, b, c = r.unbind(2)
        la, lb, lc = a.norm(dim=-1), b.norm(dim=-1), c.norm(dim=-1)
        det = (a * torch.linalg.cross(b, c, dim=-1)).sum(-1)
        div = la * lb * lc + (a * b).sum(-1) * lc + (a * c).sum(-1) * lb + (b * c).sum(-1) * la
        out[s0 : s0 + step] = 2 * torch.atan2(det, div).double().sum(-1)
    return out / (4 * math.pi)


def inside(points: torch.Tensor, triangles: torch.Tensor) -> torch.Tensor:
    """Whether each point [S, 3] is inside the mesh: its winding number is above 1/2 (``winding_number``):
    bool [S]. Exactly the inside of a closed mesh, the union of overlapping closed shells, and for an open
    surface what its near-closure holds (a lone sheet has no inside)."""
    return winding_number(points, triangles) > 0.5


def distance_to_surface(points: torch.Tensor, triangles: torch.Tensor) -> torch.Tensor:
    """The distance from each point [S, 3] to the nearest triangle [T, 3, 3]: [S] (brute force, chunked)."""
    out = torch.empty(points.shape[0], dtype=points.dtype, device=points.device)
    tri = triangles.to(points.dtype)
    v0, e1, e2 = triangle_frames(tri)
    normal = torch.linalg.cross(e1, e2, dim=-1)
    normal = normal / normal.norm(dim=-1, keepdim=True)
    gram = torch.stack([(e1 * e1).sum(-1), (e1 * e2).sum(-1), (e2 * e2).sum(-1)], dim=-1)
    det = gram[:, 0] * gram[:, 2] - gram[:, 1] ** 2
    step = max(1, CHUNK // (4 * tri.shape[0]))
    for s0 in range(0, points.shape[0], step):
        p = points[s0 : s0 + step, None] - v0[None]  # [S, T, 3]
        plane = (p * normal).sum(-1)
        d1, d2 = (p * e1).sum(-1), (p * e2).sum(-1)
        u = (gram[:, 2] * d1 - gram[:, 1] * d2) / det
        v = (gram[:, 0] * d2 - gram[:, 1] * d1) / det
        over_face = (u >= 0) & (v >= 0) & (u + v <= 1)
        edges = torch.stack(
            [
                _segment_distance(p, torch.zeros_like(e1), e1),
                _segment_distance(p, torch.zeros_like(e1), e2),
                _segment_distance(p, e1, e2),
            ]
        ).amin(0)
        out[s0 : s0 + step] = torch.where(over_face, plane.abs(), edges).amin(dim=1)
    return out


def _segment_distance(p, a, b):
    """Distance from p [S, T, 3] to the segments a-b [T, 3]."""
    ab = b - a
    t = (((p - a) * ab).sum(-1) / (ab * ab).sum(-1)).clamp(0, 1)
    return (p - a - t[..., None] * ab).norm(dim=-1)


def segments_blocked(
    starts: torch.Tensor, ends: torch.Tensor, triangles: torch.Tensor, grow: float = 0.0, clustered: bool = False
):
    """Whether the open segment from each start [S, 3] to its end [S, 3] crosses a triangle [T, 3, 3]: bool [S]
    (``clustered`` as ``any_hit``'s)."""
    return any_hit(starts, ends - starts, 1.0, triangles, grow=grow, clustered=clustered)
