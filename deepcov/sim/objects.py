"""Objects of interest beyond the bell: boundary points, their validation and a registry of shape families.

An object is P boundary points standing on the ground; the world uses only them: the closed
polygon p_0 -> ... -> p_(P-1) -> p_0, closed by the base chord (world.md §2), and their convex hull
(world.md §3). An object is given either by its points or by a shape family:

- ``check_points``: the one rule for user-given points (finite, inside the workspace, on or above
  the ground, a simple polygon with an area, leaving some cell free), refused with one line.
- ``FAMILIES``: the registry. Each family draws random outlines from its own ranges (a profile
  from p_0's end to p_(P-1)'s end); ``resample`` turns an outline into P points uniform in arc
  length (world.md §2's rule: cumulative chord length, linear interpolation). The paper's bell stays
  the default family and keeps its exact world.md §2 sampling.
- ``draw``: a batch of objects from a weighted mix of families (``WorldConfig.families``).

``bell_equivalent`` gives every object an (a, b, c): observations that read the bell's parameters
(the plain observation) see the true (a, b, c) for bells, and for any other object its height,
the middle and a sixth of its x-extent (the bell's b and c for an untruncated bell), clamped into
the bell ranges so those observations stay within their bounds. The points are the object.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import torch

from deepcov.sim import geometry, schema

TOL = 1e-9  # metres: touching segments count as crossing, closer points as coinciding
MARGIN = 0.1  # metres: outlines drawn by the families stay this far inside the workspace
SIDE = 2.0  # metres: footprints leave a column of cells free beside them (a wall at x = 0 is seen from nowhere)


# --------------------------------------------------------------------------- arc-length rule
def resample(outline: torch.Tensor, n_points: int) -> torch.Tensor:
    """P points uniform in arc length along polylines ``outline`` [B, N, 2] (world.md §2's rule).

    The cumulative chord length L of the outline's vertices; the k-th point is the linear
    interpolation at L_total * k / (P - 1). Exact for polygons (their vertices suffice) and the
    world.md §2 rule for dense samples of a curve. Returns [B, P, 2]; p_0 and p_(P-1) are the ends.
    """
    n_vertices = outline.shape[1]
    length = torch.nn.functional.pad(outline.diff(dim=1).norm(dim=-1).cumsum(dim=1), (1, 0))  # [B, N]
    frac = torch.arange(n_points, dtype=outline.dtype, device=outline.device) / (n_points - 1)
    target = length[:, -1:] * frac  # [B, P]
    j = torch.searchsorted(length.contiguous(), target, right=True).sub_(1).clamp_(0, n_vertices - 2)
    l0, l1 = length.gather(1, j), length.gather(1, j + 1)
    w = ((target - l0) / (l1 - l0).clamp_min(torch.finfo(outline.dtype).tiny)).clamp_(0, 1)
    v0 = outline.gather(1, j[..., None].expand(-1, -1, 2))
    v1 = outline.gather(1, (j + 1)[..., None].expand(-1, -1, 2))
    return torch.lerp(v0, v1, w[..., None])


def bell_equivalent(points: torch.Tensor, ranges) -> torch.Tensor:
    """The (a, b, c) of objects ``points`` [B, P, 2]: height, middle and a sixth of the x-extent,
    clamped into ``ranges`` (``config.ShapeRanges``). Returns [B, 3]."""
    x, y = points[..., 0], points[..., 1]
    lo, hi = x.amin(-1), x.amax(-1)
    raw = torch.stack([y.amax(-1), (lo + hi) / 2, (hi - lo) / 6], -1)
    low = torch.tensor([ranges.a[0], ranges.b[0], ranges.c[0]], dtype=points.dtype, device=points.device)
    high = torch.tensor([ranges.a[1], ranges.b[1], ranges.c[1]], dtype=points.dtype, device=points.device)
    return torch.maximum(torch.minimum(raw, high), low)


# --------------------------------------------------------------------------- validation
def _cross(o: torch.Tensor, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    return (a[..., 0] - o[..., 0]) * (b[..., 1] - o[..., 1]) - (a[..., 1] - o[..., 1]) * (b[..., 0] - o[..., 0])


def _point_segment_distance(p: torch.Tensor, u: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    d = v - u
    t = ((p - u) * d).sum(-1) / (d * d).sum(-1).clamp_min(torch.finfo(p.dtype).tiny)
    return (p - (u + t.clamp(0, 1)[..., None] * d)).norm(dim=-1)


def crossing_segments(points: torch.Tensor, tol: float = TOL) -> torch.Tensor:
    """Which pairs of segments of the closed polygons meet where they should not. [B, P, 2] -> bool [B, S, S].

    Non-adjacent segments may not touch at all; adjacent ones (sharing a vertex) may not fold
    back onto each other. Symmetric; the diagonal is False. A polygon is simple when none is True.
    """
    p = points.shape[1]
    a, b = points, points.roll(-1, dims=1)  # segment k: a_k -> b_k
    ai, bi, aj, bj = a[:, :, None], b[:, :, None], a[:, None, :], b[:, None, :]  # [B, S, S, 2]
    d1, d2 = _cross(aj, bj, ai), _cross(aj, bj, bi)
    d3, d4 = _cross(ai, bi, aj), _cross(ai, bi, bj)
    proper = (d1 * d2 < 0) & (d3 * d4 < 0)
    touch = (
        (_point_segment_distance(ai, aj, bj) <= tol)
        | (_point_segment_distance(bi, aj, bj) <= tol)
        | (_point_segment_distance(aj, ai, bi) <= tol)
        | (_point_segment_distance(bj, ai, bi) <= tol)
    )
    k = torch.arange(p, device=points.device)
    gap = (k[None, :] - k[:, None]) % p
    adjacent = (gap == 1) | (gap == p - 1)
    # Segment k ends where segment k + 1 starts: they fold back when they leave that vertex in the
    # same direction (collinear, positive dot product).
    u, v = a - b, b.roll(-1, dims=1) - b  # from the shared vertex b_k to a_k and to b_(k+1)
    folds = (_cross(torch.zeros_like(u), u, v).abs() <= tol * u.norm(dim=-1) * v.norm(dim=-1)) & ((u * v).sum(-1) > 0)
    fold = torch.zeros_like(proper)
    fold[:, k, (k + 1) % p] = folds
    fold = fold | fold.transpose(1, 2)
    return torch.where(adjacent, fold, (proper | touch) & (gap != 0))


def polygon_area(points: torch.Tensor) -> torch.Tensor:
    """Signed shoelace area of the closed polygons [B, P, 2] -> [B] (positive counter-clockwise)."""
    nxt = points.roll(-1, dims=1)
    return 0.5 * (points[..., 0] * nxt[..., 1] - nxt[..., 0] * points[..., 1]).sum(-1)


def point_faults(points: torch.Tensor, workspace: float, cells: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
    """Every rule of an object, batched (float64 advised). points [B, P, 2]; cells [C, 2] centres.

    Returns bool tensors, True where a rule is broken: ``finite`` [B, P], ``below`` [B, P] (y < 0),
    ``outside`` [B, P] (outside [0, W]^2), ``coincide`` [B, P] (p_k == p_(k+1)), ``crossing``
    [B, S, S], ``flat`` [B] (no area) and, with ``cells``, ``no_free`` [B] (the hull covers every
    cell centre). Later rules are only meaningful where the earlier ones hold.
    """
    finite = ~torch.isfinite(points).all(-1)
    safe = torch.nan_to_num(points)
    x, y = safe[..., 0], safe[..., 1]
    faults = {
        "finite": finite,
        "below": ~finite & (y < -TOL),
        "outside": ~finite & ((x < -TOL) | (x > workspace + TOL) | (y > workspace + TOL)),
        "coincide": (safe - safe.roll(-1, dims=1)).norm(dim=-1) <= TOL,
        "crossing": crossing_segments(safe),
        "flat": polygon_area(safe).abs() <= TOL,
    }
    if cells is not None:
        normals, offsets = geometry.hull_halfplanes(safe, merge=True)
        free = ~geometry.collides(cells.to(safe).expand(safe.shape[0], -1, -1), normals, offsets)
        faults["no_free"] = ~free.any(-1)
    return faults


def valid_points(points: torch.Tensor, workspace: float, cells: torch.Tensor | None = None) -> torch.Tensor:
    """True where objects ``points`` [B, P, 2] break no rule of ``point_faults``. Returns bool [B]."""
    faults = point_faults(points.double(), workspace, cells)
    return ~torch.stack([f.reshape(f.shape[0], -1).any(-1) for f in faults.values()], -1).any(-1)


def check_points(points, n_points: int = 11, workspace: float = 20.0, cells: torch.Tensor | None = None):
    """One object's boundary points, validated: float64 [P, 2]; ValueError (one line) naming what is wrong.

    points: a sequence of P [x, y] pairs (or an array [P, 2]); cells: the world's cell centres
    [C, 2], to refuse an object whose hull leaves no cell free.
    """
    try:
        pts = torch.as_tensor(points, dtype=torch.float64)
    except (TypeError, ValueError, RuntimeError):
        raise ValueError(f"points must be {n_points} [x, y] pairs of numbers") from None
    if pts.shape != (n_points, 2):
        raise ValueError(f"points must be {n_points} [x, y] pairs, got an array of shape {tuple(pts.shape)}")
    faults = {k: v[0] for k, v in point_faults(pts[None], workspace, cells).items()}

    def at(k: int) -> str:
        return f"point {k} ({pts[k, 0].item():g}, {pts[k, 1].item():g})"

    for rule, text in (
        ("finite", "is not finite"),
        ("below", "lies below the ground y = 0"),
        ("outside", f"lies outside the workspace [0, {workspace:g}] x [0, {workspace:g}]"),
    ):
        if bool(faults[rule].any()):
            raise ValueError(f"{at(int(faults[rule].nonzero()[0, 0]))} {text}")
    if bool(faults["coincide"].any()):
        k = int(faults["coincide"].nonzero()[0, 0])
        raise ValueError(f"points {k} and {(k + 1) % n_points} coincide")
    if bool(faults["crossing"].any()):
        i, j = faults["crossing"].nonzero()[0].tolist()

        def seg(k: int) -> str:
            return f"segment {k} (p{k}-p{(k + 1) % n_points})"

        raise ValueError(f"the polygon is not simple: {seg(i)} meets {seg(j)}")
    if bool(faults["flat"]):
        raise ValueError("the polygon has no area")
    if "no_free" in faults and bool(faults["no_free"]):
        raise ValueError("the object's hull covers every cell centre: no start cell is free")
    return pts


def load_points(path) -> list[list[float]]:
    """The points of a JSON file ``{"points": [[x, y], ...]}`` (``deepcov.sim.schema.PointsFile``; checked by
    ``check_points`` against a world later); ValueError (one line) for a missing or malformed file."""
    data = schema.read_json(path, "points file")
    try:
        return schema.parse_points(data)
    except ValueError as err:
        raise ValueError(f"points file {path}: {err}") from None


def read_points(path, config) -> list[list[float]]:
    """``load_points`` checked by ``check_points`` for a world ``config`` (a ``WorldConfig``);
    ValueError (one line) naming the file and what is wrong."""
    pts = load_points(path)
    ij = torch.stack(torch.meshgrid(torch.arange(config.grid), torch.arange(config.grid), indexing="xy"), -1)
    centres = (ij.reshape(-1, 2).double() + 0.5) * config.cell_size
    try:
        check_points(pts, config.n_points, config.workspace, centres)
    except ValueError as err:
        raise ValueError(f"points file {path}: {err}") from None
    return pts


# --------------------------------------------------------------------------- families
@dataclass(frozen=True)
class Draw:
    """Uniform draws from one generator, in one dtype and device (what every family needs)."""

    generator: torch.Generator
    dtype: torch.dtype
    device: torch.device

    def uniform(self, n: int, low: float, high: float, *size: int) -> torch.Tensor:
        u = torch.rand(n, *size, generator=self.generator, dtype=self.dtype, device=self.device)
        return low + (high - low) * u

    def integers(self, n: int, low: int, high: int) -> torch.Tensor:
        """Integers in low .. high (inclusive), [n]."""
        return torch.randint(low, high + 1, (n,), generator=self.generator, device=self.device)


def _footprint(draw: Draw, n: int, workspace: float) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Centre x ~ U[5, 15], half-width ~ U[1.5, 6] (at least ``SIDE`` from the workspace's sides),
    height ~ U[2, 16]; each [n, 1]."""
    centre = draw.uniform(n, 0.25, 0.75, 1) * workspace
    half = draw.uniform(n, 1.5, 6.0, 1)
    half = torch.minimum(half, torch.minimum(centre, workspace - centre) - SIDE)
    height = draw.uniform(n, 2.0, 16.0, 1)
    return centre, half, height


def _xy(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """Outline vertices [n, N, 2]; y = 0 stays on the ground (sin(pi) rounds below it)."""
    return torch.stack([x, y.clamp_min(0.0)], -1)


def _on_ground(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """The profile y(x) [n, N] with its ends dropped to the ground: a graph above a base on y = 0."""
    zero = torch.zeros_like(y[:, :1])
    return _xy(torch.cat([x[:, :1], x, x[:, -1:]], 1), torch.cat([zero, y, zero], 1))


def box(draw: Draw, n: int, workspace: float) -> torch.Tensor:
    """A rectangle standing on the ground (a crate, a building)."""
    cx, w, h = _footprint(draw, n, workspace)
    zero = torch.zeros_like(h)
    return _xy(torch.cat([cx - w, cx - w, cx + w, cx + w], 1), torch.cat([zero, h, h, zero], 1))


def dome(draw: Draw, n: int, workspace: float) -> torch.Tensor:
    """Half an ellipse (a dome, a tank), sampled densely."""
    cx, w, h = _footprint(draw, n, workspace)
    theta = torch.linspace(math.pi, 0.0, 201, dtype=draw.dtype, device=draw.device)
    return _xy(cx + w * torch.cos(theta), h * torch.sin(theta))


def trapezoid(draw: Draw, n: int, workspace: float) -> torch.Tensor:
    """A trapezoid: the top 0.2 .. 1.5 times the base (wider tops overhang), shifted sideways."""
    cx, w, h = _footprint(draw, n, workspace)
    top = w * draw.uniform(n, 0.2, 1.5, 1)
    mid = cx + w * draw.uniform(n, -0.5, 0.5, 1)
    left = (mid - top).clamp(SIDE, workspace - SIDE)
    right = (mid + top).clamp(SIDE, workspace - SIDE)
    right = torch.maximum(right, left + 0.5)
    zero = torch.zeros_like(h)
    return _xy(torch.cat([cx - w, left, right, cx + w], 1), torch.cat([zero, h, h, zero], 1))


def l_shape(draw: Draw, n: int, workspace: float) -> torch.Tensor:
    """A step: a tall block beside a low one, on either side."""
    cx, w, h = _footprint(draw, n, workspace)
    split = cx - w + 2 * w * draw.uniform(n, 0.3, 0.7, 1)
    low = h * draw.uniform(n, 0.2, 0.6, 1)
    zero = torch.zeros_like(h)
    x = torch.cat([cx - w, cx - w, split, split, cx + w, cx + w], 1)
    tall_left = torch.cat([zero, h, h, low, low, zero], 1)
    tall_right = torch.cat([zero, low, low, h, h, zero], 1)
    y = torch.where(draw.uniform(n, 0, 1, 1) < 0.5, tall_left, tall_right)
    return _xy(x, y)


def house(draw: Draw, n: int, workspace: float) -> torch.Tensor:
    """Walls with a gable roof: walls 0.3 .. 0.8 of the height, the ridge anywhere over the middle half."""
    cx, w, h = _footprint(draw, n, workspace)
    walls = h * draw.uniform(n, 0.3, 0.8, 1)
    ridge = cx + w * draw.uniform(n, -0.5, 0.5, 1)
    zero = torch.zeros_like(h)
    return _xy(torch.cat([cx - w, cx - w, ridge, cx + w, cx + w], 1), torch.cat([zero, walls, h, walls, zero], 1))


def star(draw: Draw, n: int, workspace: float) -> torch.Tensor:
    """A random polygon star-shaped about the middle of its base: 4 .. 8 vertices at random angles
    and radii 0.35 .. 1 of the footprint, the base spanning it (simple by construction; it may overhang)."""
    cx, w, h = _footprint(draw, n, workspace)
    inner = 8
    count = draw.integers(n, 4, 8)  # vertices over the ground; the unused slots repeat the last one
    angle = torch.sort(draw.uniform(n, 0.05, math.pi - 0.05, inner), dim=1, descending=True).values
    used = torch.arange(inner, device=draw.device)[None] < count[:, None]
    angle = torch.where(used, angle, angle.gather(1, (count - 1)[:, None]).expand(-1, inner))
    radius = draw.uniform(n, 0.35, 1.0, inner + 2)
    last = radius[:, 1:-1].gather(1, (count - 1)[:, None]).expand(-1, inner)
    ends = torch.ones_like(radius[:, :1])  # the base spans the footprint: nothing undercuts its ends
    radius = torch.cat([ends, torch.where(used, radius[:, 1:-1], last), ends], 1)
    pi_, zero_ = torch.full_like(cx, math.pi), torch.zeros_like(cx)
    angle = torch.cat([pi_, angle, zero_], 1)
    return _xy(cx + w * radius * torch.cos(angle), h * radius * torch.sin(angle))


def blob(draw: Draw, n: int, workspace: float) -> torch.Tensor:
    """A smooth star-shaped outline: radius 1 + three random Fourier terms about the base's middle
    (mushrooms, leaning rocks: it may overhang)."""
    cx, w, h = _footprint(draw, n, workspace)
    theta = torch.linspace(math.pi, 0.0, 201, dtype=draw.dtype, device=draw.device)
    k = torch.arange(1, 4, dtype=draw.dtype, device=draw.device)
    amp = draw.uniform(n, -0.3, 0.3, 3) / k
    phase = draw.uniform(n, 0.0, 2 * math.pi, 3)
    radius = 1 + (amp[:, :, None] * torch.cos(k[None, :, None] * theta + phase[:, :, None])).sum(1)
    radius = radius.clamp_min(0.3) / radius.amax(1, keepdim=True).clamp_min(1.0)
    return _xy(cx + w * radius * torch.cos(theta), h * radius * torch.sin(theta))


def bumps(draw: Draw, n: int, workspace: float) -> torch.Tensor:
    """A sum of 2 .. 4 Gaussian bumps (hills, two-humped shapes), dropped to the ground at its ends."""
    cx, w, h = _footprint(draw, n, workspace)
    most = 4
    count = draw.integers(n, 2, most)
    used = (torch.arange(most, device=draw.device)[None] < count[:, None]).to(draw.dtype)
    peak = h * draw.uniform(n, 0.3, 1.0, most) * used
    mean = cx + w * draw.uniform(n, -0.7, 0.7, most)
    width = w * draw.uniform(n, 0.12, 0.35, most)
    lo = (mean - 3 * width).amin(1, keepdim=True).clamp_min(MARGIN)
    hi = (mean + 3 * width).amax(1, keepdim=True).clamp_max(workspace - MARGIN)
    x = lo + (hi - lo) * torch.linspace(0, 1, 401, dtype=draw.dtype, device=draw.device)
    y = (peak[:, :, None] * torch.exp(-(((x[:, None] - mean[:, :, None]) / width[:, :, None]) ** 2) / 2)).sum(1)
    return _on_ground(x, y.clamp_max(workspace - MARGIN))


def spline(draw: Draw, n: int, workspace: float) -> torch.Tensor:
    """A smooth random profile: 3 .. 5 random heights at equal spacing over the footprint, zero at
    its ends, joined by cubic Hermite (smoothstep) segments."""
    cx, w, h = _footprint(draw, n, workspace)
    inner = 5
    count = draw.integers(n, 3, inner)  # knots over the ground
    heights = h * draw.uniform(n, 0.15, 1.0, inner)
    t = torch.linspace(0, 1, 401, dtype=draw.dtype, device=draw.device)[None].expand(n, -1)  # along the footprint
    pos = t * (count[:, None] + 1).to(draw.dtype)  # knot coordinate: 0 and count + 1 are the ends
    j = torch.minimum(pos.floor().long(), count[:, None])  # knot interval; t = 1 ends the last one
    knots = torch.nn.functional.pad(heights, (1, 1))  # [n, inner + 2]: zero-height end knots
    last = (count + 1)[:, None]
    y0 = torch.where(j == 0, 0.0, knots.gather(1, j.clamp_max(inner + 1)))
    y1 = torch.where(j + 1 >= last, 0.0, knots.gather(1, (j + 1).clamp_max(inner + 1)))
    s = (pos - j.to(draw.dtype)).clamp(0, 1)
    y = y0 + (y1 - y0) * s * s * (3 - 2 * s)
    x = cx - w + 2 * w * t
    return _on_ground(x, y)


@dataclass(frozen=True)
class Family:
    """A kind of object: ``outline(draw, n, workspace)`` draws n outlines [n, N, 2] from its own ranges."""

    name: str
    outline: Callable[[Draw, int, float], torch.Tensor] | None  # None: the paper's bell (world.md §2)

    @property
    def description(self) -> str:
        bell = "the paper's bell a exp(-(x - b)^2 / 2c^2) (world.md §2)"
        return bell if self.outline is None else self.outline.__doc__


# The registry: one table names every family (the bell first, the default).
FAMILIES: dict[str, Family] = {
    f.name: f
    for f in (
        Family("bell", None),
        Family("box", box),
        Family("dome", dome),
        Family("trapezoid", trapezoid),
        Family("l_shape", l_shape),
        Family("house", house),
        Family("star", star),
        Family("blob", blob),
        Family("bumps", bumps),
        Family("spline", spline),
    )
}
MAX_REDRAWS = 50


def draw(config, n: int, generator: torch.Generator, dtype: torch.dtype, device, cells: torch.Tensor):
    """n random objects from the mix ``config.families`` (family name -> weight).

    config: a ``WorldConfig``; cells: its cell centres [C, 2]. Each entry's family is drawn by
    weight, then its object from the family's ranges; outlines that break a rule of
    ``point_faults`` (rare: a crowded corner) are drawn again. Returns (shape [n, 3], points
    [n, P, 2], family [n] long index into ``FAMILIES``); shape is the true (a, b, c) for bells
    and ``bell_equivalent`` otherwise.
    """
    names = list(config.families)
    weights = torch.tensor([config.families[k] for k in names], dtype=torch.float64)
    which = torch.multinomial(weights, n, replacement=True, generator=_cpu(generator)).to(device)
    rnd = Draw(generator, dtype, device)
    shape = torch.zeros(n, 3, dtype=dtype, device=device)
    points = torch.zeros(n, config.n_points, 2, dtype=dtype, device=device)
    for i, name in enumerate(names):  # a loop over families, not over objects
        idx = (which == i).nonzero().squeeze(1)
        if idx.numel() == 0:
            continue
        s, p = _draw_family(FAMILIES[name], config, rnd, idx.numel(), cells)
        shape[idx], points[idx] = s, p
    index = torch.tensor([list(FAMILIES).index(k) for k in names], device=device)[which]
    return shape, points, index


def _draw_family(family: Family, config, rnd: Draw, n: int, cells: torch.Tensor):
    r = config.shape_ranges
    if family.outline is None:
        low = torch.tensor([r.a[0], r.b[0], r.c[0]], dtype=rnd.dtype, device=rnd.device)
        high = torch.tensor([r.a[1], r.b[1], r.c[1]], dtype=rnd.dtype, device=rnd.device)
        shape = low + (high - low) * torch.rand(n, 3, generator=rnd.generator, dtype=rnd.dtype, device=rnd.device)
        return shape, geometry.boundary_points(shape, config.n_points, config.n_samples, config.workspace)
    points = resample(family.outline(rnd, n, config.workspace), config.n_points)
    for _ in range(MAX_REDRAWS):
        bad = (~valid_points(points, config.workspace, cells)).nonzero().squeeze(1)
        if bad.numel() == 0:
            return bell_equivalent(points, r), points
        points[bad] = resample(family.outline(rnd, bad.numel(), config.workspace), config.n_points)
    raise RuntimeError(f"family {family.name}: {bad.numel()} objects still invalid after {MAX_REDRAWS} draws")


def _cpu(generator: torch.Generator) -> torch.Generator | None:
    """torch.multinomial on CPU weights needs a CPU generator: a CPU world's own, else one seeded from it."""
    if generator.device.type == "cpu":
        return generator
    seed = int(torch.randint(0, 2**62, (1,), generator=generator, device=generator.device))
    return torch.Generator().manual_seed(seed)
