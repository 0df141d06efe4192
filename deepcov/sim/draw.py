"""Drawing the coverage world with matplotlib: scenes, single views, episodes, the sensor model.

Building blocks take a matplotlib ``Axes`` and numpy-convertible arrays (metres, degrees),
so a notebook can compose them; the figure functions put them together:

- ``scene_figure``: object, numbered points, segments, hull, free/colliding cells and one view
  (FOV triangle, the rays up to their last hit, the points they cover) — ``deepcov inspect --out``;
- ``episode_figure``: one episode as in the paper's Fig. 6 — agent states numbered and coloured
  by time, each point coloured by the step that first covered it, the FOV triangles and rays at
  the steps that covered something;
- ``sensor_figure``: the sensor model as in Fig. 1 and 4 — the FOV at every camera rotation with
  its rays, and a view where the object blocks rays so that a point inside the FOV is occluded.

Rays, their hits and the hull are the world's own (``deepcov.sim.geometry``: ``ray_hits``,
``hull_halfplanes``, ``rotation``); which points a view covers always comes from ``World.trace``
or from the episode's own ``Step.seen``.
"""

from __future__ import annotations

import numpy as np
import torch
from matplotlib.axes import Axes
from matplotlib.colors import LinearSegmentedColormap, Normalize
from matplotlib.figure import Figure
from matplotlib.patches import Polygon, Rectangle

from deepcov.sim import geometry
from deepcov.sim.episodes import Episode
from deepcov.sim.episodes import to_numpy as _np
from deepcov.sim.world import World, coverable_points

# The paper's Fig. 6 colours states from black (start) through blue, cyan, green and yellow to deep red (end).
TIME_CMAP = LinearSegmentedColormap.from_list("deepcov_time", ["black", "blue", "cyan", "green", "gold", "darkred"])
FREE_COLOUR, COLLIDING_COLOUR = "#f4f7fb", "#f2c4c4"
OBJECT_COLOUR, HULL_COLOUR, FOV_COLOUR = "#4a4a4a", "#b07020", "tab:blue"


# --------------------------------------------------------------------------- geometry for drawing
# Everything drawn comes from the world's own geometry (deepcov.sim.geometry): no second tracer or hull here.
def _view(world: World, position, camera_deg: float) -> tuple[torch.Tensor, torch.Tensor]:
    kw = dict(dtype=world.dtype, device=world.device)
    return torch.as_tensor(_np(position), **kw).reshape(1, 2), torch.deg2rad(torch.tensor([float(camera_deg)], **kw))


def fov_triangle(world: World, position, camera_deg: float) -> np.ndarray:
    """Corners [3, 2] of F_t = Q(theta) F_o + x_t (world.md §5): apex, then the base corners."""
    c = world.config
    _, base = geometry.fov_lengths(c.fov_deg, c.range_m)
    pos, theta = _view(world, position, camera_deg)
    local = torch.tensor([[0.0, 0.0], [-base / 2, -c.range_m], [base / 2, -c.range_m]], dtype=pos.dtype)
    return _np(geometry.to_world(local[None].to(pos.device), pos, theta)[0])


def ray_origins(world: World, position, camera_deg: float) -> np.ndarray:
    """The view's ray origins rho_i on the FOV base (world.md §6, ``geometry.ray_origins``) -> [R, 2]."""
    pos, theta = _view(world, position, camera_deg)
    return _np(geometry.ray_origins(pos, theta, world.config.range_m, world.ray_offsets)[0])


def ray_hits(world: World, points, position, camera_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """``geometry.ray_hits`` of one view: hits [R, 2] (NaN for a ray that meets nothing), seen segments [R, S]."""
    pos, theta = _view(world, position, camera_deg)
    pts = torch.as_tensor(_np(points), dtype=world.dtype, device=world.device)[None]
    hits, seen = geometry.ray_hits(pts, pos, theta, world.config.range_m, world.ray_offsets)
    return _np(hits[0]), _np(seen[0]).astype(bool)


def hull_ring(points) -> np.ndarray:
    """The convex hull's corners [H, 2] in counter-clockwise order, from the world's own half-planes
    (``geometry.hull_halfplanes``, world.md §3): the points on some hull edge, sorted by angle."""
    pts = torch.as_tensor(_np(points))[None]
    normals, offsets = geometry.hull_halfplanes(pts)
    edge = normals.abs().sum(-1) > 0  # [1, H] the real edges (the rest are padding)
    on = ((pts @ normals.transpose(1, 2) - offsets[:, None]).abs() <= 1e-6) & edge[:, None]  # [1, P, H]
    corners = pts[0][on[0].any(-1)].unique(dim=0)
    rel = corners - corners.mean(0)
    return _np(corners[torch.argsort(torch.atan2(rel[:, 1], rel[:, 0]))])


# --------------------------------------------------------------------------- building blocks
def draw_cells(ax: Axes, world: World, free=None, labels: bool = False) -> None:
    """The grid; with ``free`` [C] bool, colliding cells shaded; ``labels`` writes cell indices."""
    c = world.config
    size = c.cell_size
    free = np.ones(c.n_cells, bool) if free is None else _np(free).astype(bool)
    for k, (i, j) in enumerate(world.cell_ij.tolist()):
        colour = FREE_COLOUR if free[k] else COLLIDING_COLOUR
        ax.add_patch(Rectangle((i * size, j * size), size, size, facecolor=colour, edgecolor="#d0d0d0", lw=0.5))
        if labels:
            ax.text((i + 0.5) * size, (j + 0.5) * size, str(k), ha="center", va="center", fontsize=5, color="#a0a0a0")
    ax.set_xlim(0, c.workspace)
    ax.set_ylim(0, c.workspace)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def draw_object(ax: Axes, world: World, shape, points, hull: bool = True) -> None:
    """For a bell ``shape`` (a, b, c) its curve f(x) = a exp(-(x - b)^2 / 2c^2) (nothing for point
    objects), then the closed polygon of segments and the hull."""
    if _np(shape).size == 3:
        a, b, c = _np(shape).reshape(3).tolist()
        x = np.linspace(0, world.config.workspace, 800)
        ax.plot(x, a * np.exp(-((x - b) ** 2) / (2 * c * c)), color="#9a9a9a", lw=0.8, ls=":", label="f(x)")
    pts = _np(points)
    ring = np.vstack([pts, pts[:1]])
    ax.plot(ring[:, 0], ring[:, 1], color=OBJECT_COLOUR, lw=1.4, label="segments")
    if hull:
        ax.add_patch(Polygon(hull_ring(pts), closed=True, fill=False, ls="--", lw=0.8, ec=HULL_COLOUR, label="hull"))


def draw_points(
    ax: Axes, points, colours=None, numbers: bool = True, crossed=None, label: str = "uncoverable", size: float = 40
) -> None:
    """Boundary points, numbered p0.. (``colours`` [P] or one colour); ``crossed`` [P] bool: points
    marked with a red x, under the legend entry ``label``."""
    pts = _np(points)
    colours = "white" if colours is None else colours
    ax.scatter(pts[:, 0], pts[:, 1], s=size, c=colours, edgecolors="black", linewidths=0.8, zorder=5)
    if crossed is not None and np.any(bad := _np(crossed).astype(bool)):
        ax.scatter(pts[bad, 0], pts[bad, 1], s=size * 2.5, marker="x", c="red", zorder=6, label=label)
    if numbers:
        for k, (px, py) in enumerate(pts):
            ax.annotate(f"p{k}", (px, py), xytext=(3, 4), textcoords="offset points", fontsize=7, zorder=7)


def draw_fov(ax: Axes, world: World, position, camera_deg: float, colour=FOV_COLOUR, alpha: float = 0.15) -> None:
    """The closed FOV triangle of one view (world.md §5), filled lightly."""
    corners = fov_triangle(world, position, camera_deg)
    ax.add_patch(Polygon(corners, closed=True, facecolor=colour, edgecolor=colour, alpha=alpha, lw=1))
    ax.add_patch(Polygon(corners, closed=True, fill=False, edgecolor=colour, lw=0.8))


def draw_rays(ax: Axes, world: World, points, position, camera_deg: float, colour=FOV_COLOUR) -> np.ndarray:
    """The view's rays rho_i -> x_t (world.md §6): dotted over their whole length, solid from the
    last hit to the sensor, the hit marked. Returns the seen segments [S] bool."""
    rho = ray_origins(world, position, camera_deg)
    hits, seen = ray_hits(world, points, position, camera_deg)
    x = _np(position)
    for origin, hit in zip(rho, hits, strict=True):
        ax.plot([origin[0], x[0]], [origin[1], x[1]], color=colour, lw=0.6, ls=":")
        if np.isfinite(hit).all():
            ax.plot([hit[0], x[0]], [hit[1], x[1]], color=colour, lw=1.0)
            ax.scatter([hit[0]], [hit[1]], s=12, marker="D", color=colour, zorder=6)
    return seen.any(0)


def draw_view(
    ax: Axes, world: World, points, position, camera: int, colour=FOV_COLOUR, covered=None, angle: float | None = None
) -> np.ndarray:
    """One view: FOV triangle, rays, visible segments thickened and covered points ringed.

    camera: index into the world's cameras; angle: the view's angle in degrees instead (any angle, the
    continuous-action world's). covered [P] bool: the points it covers (traced when None). Returns covered [P] bool.
    """
    deg = float(world.camera_deg[camera]) if angle is None else float(angle)
    pts = torch.as_tensor(_np(points), dtype=world.dtype, device=world.device)
    if covered is None:
        pos, theta = _view(world, position, deg)
        covered = world.trace_at(pts[None], pos, theta)[0]
    covered = _np(covered).astype(bool)
    draw_fov(ax, world, position, deg, colour)
    seen_segments = draw_rays(ax, world, points, position, deg, colour)
    p = _np(points)
    for k in np.flatnonzero(seen_segments):
        q = p[[k, (k + 1) % len(p)]]
        ax.plot(q[:, 0], q[:, 1], color=colour, lw=3, alpha=0.6, solid_capstyle="round")
    ax.scatter(p[covered, 0], p[covered, 1], s=130, facecolors="none", edgecolors=colour, linewidths=1.6, zorder=6)
    x = _np(position)
    ax.scatter([x[0]], [x[1]], s=60, marker="s", color=colour, edgecolors="black", zorder=7)
    return covered


# --------------------------------------------------------------------------- figures
def _figure(ax: Axes | None, size=(6.4, 6.4)) -> tuple[Figure | None, Axes]:
    if ax is not None:
        return None, ax
    fig = Figure(figsize=size, layout="constrained")
    return fig, fig.add_subplot()


def scene_figure(world: World, shape, cell: int, camera: int, ax: Axes | None = None, labels: bool = True):
    """The scene of ``deepcov inspect --out``: cells, object, points, hull and one view.

    shape: (a, b, c) or points [P, 2]; cell: index of the view's cell centre; camera: camera index. Uncoverable
    points (no free cell centre and camera covers them) are marked with a red x.
    Returns the new Figure (or None when drawing into a given ``ax``).
    """
    fig, ax = _figure(ax)
    obj = world.objects(world.as_objects(_np(shape)))
    points, free = obj["points"][0], obj["free"][0]
    table = world.visibility_table(obj["points"])[0]  # [C, K, P]
    coverable = coverable_points(table[None], free[None])[0]
    draw_cells(ax, world, free, labels=labels)
    draw_object(ax, world, shape, points)
    covered = draw_view(ax, world, points, world.cell_centres[cell], camera, covered=table[cell, camera])
    draw_points(ax, points, crossed=~coverable)
    seen = ", ".join(f"p{k}" for k in np.flatnonzero(covered)) or "nothing"
    where = "" if bool(free[cell]) else " (colliding)"
    missing = ", ".join(f"p{k}" for k in np.flatnonzero(_np(~coverable)))
    ax.set_title(
        f"{object_name(shape)}: {int(free.sum())} free cells, {int(coverable.sum())}/{len(points)} "
        f"coverable{f' (uncoverable: {missing})' if missing else ''}\n"
        f"cell {cell}{where}, camera {camera} ({float(world.camera_deg[camera]):g}°) covers {seen}",
        fontsize=9,
    )
    ax.legend(handles=[*ax.get_legend_handles_labels()[0], *view_legend_handles()], loc="upper right", fontsize=7)
    return fig


def object_name(shape) -> str:
    """A title for an object: its (a, b, c), or "object of P points"."""
    v = _np(shape)
    if v.size == 3:
        a, b, c = v.reshape(3).tolist()
        return f"(a, b, c) = ({a:g}, {b:g}, {c:g})"
    return f"object of {len(v)} points"


def episode_figure(world: World, episode: Episode, ax: Axes | None = None, title: str | None = None):
    """One episode drawn as in the paper's Fig. 6.

    Agent states x_t are squares numbered t and coloured by t (black at the start to deep red
    at the end, ``TIME_CMAP``); each point takes the colour of the step that first covered it
    (white: never covered); the FOV triangle and rays are drawn only at steps that covered a
    point for the first time. Returns the new Figure (or None when drawing into ``ax``).
    """
    fig, ax = _figure(ax, size=(7.0, 7.6))
    obj = world.objects(world.as_objects(episode.shape))
    points = obj["points"][0]
    steps = len(episode.cameras)
    norm = Normalize(0, max(steps, 1))
    draw_cells(ax, world, obj["free"][0])
    draw_object(ax, world, episode.shape, points)
    first = episode.first_covered
    for t in sorted(set(first[first > 0].tolist())):
        colour = TIME_CMAP(norm(t))
        draw_fov(ax, world, episode.positions[t], float(episode.angles[t - 1]), colour, alpha=0.08)
        draw_rays(ax, world, points, episode.positions[t], float(episode.angles[t - 1]), colour)
    pos = episode.positions
    ax.plot(pos[:, 0], pos[:, 1], color="#808080", lw=0.8, zorder=3)
    ax.scatter(pos[:, 0], pos[:, 1], c=[TIME_CMAP(norm(t)) for t in range(len(pos))], marker="s", s=70, zorder=4)
    # One label per position: the first and last visit (a looping policy would pile up labels).
    visits: dict[tuple[float, float], list[int]] = {}
    for t, (x, y) in enumerate(pos.tolist()):
        visits.setdefault((round(x, 6), round(y, 6)), []).append(t)
    for (x, y), ts in visits.items():
        label = str(ts[0]) if len(ts) == 1 else f"{ts[0]}..{ts[-1]}" if len(ts) > 2 else f"{ts[0]},{ts[1]}"
        ax.annotate(label, (x, y), xytext=(5, -9), textcoords="offset points", fontsize=7, zorder=8)
    colours = [TIME_CMAP(norm(t)) if t > 0 else (1, 1, 1, 1) for t in first.tolist()]
    draw_points(ax, points, colours=colours)
    done = int((first > 0).sum())
    summary = f"{steps} steps, {done}/{len(first)} points covered, {int(episode.collided.sum())} collisions"
    ax.set_title(title or summary, fontsize=9)
    if fig is not None:
        fig.colorbar(_scalar_mappable(norm), ax=ax, label="time step t", shrink=0.7)
        fig.legend(handles=episode_legend_handles(), loc="outside lower center", ncol=3, fontsize=7)
    else:
        ax.legend(handles=episode_legend_handles(), loc="upper right", fontsize=6, framealpha=0.85)
    return fig


def view_legend_handles(colour=FOV_COLOUR) -> list:
    """Legend entries for the marks of ``draw_view``: FOV, rays, seen segments, covered points, the agent."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    return [
        Patch(facecolor=colour, alpha=0.25, edgecolor=colour, label="field of view"),
        Line2D([], [], color=colour, lw=0.6, ls=":", label="ray, whole length"),
        Line2D([], [], color=colour, lw=1.0, marker="D", ms=3, label="ray from its last hit to the sensor"),
        Line2D([], [], color=colour, lw=3, alpha=0.6, label="segment a ray sees"),
        Line2D([], [], ls="", marker="o", ms=9, mfc="none", mec=colour, label="covered by this view"),
        Line2D([], [], ls="", marker="s", ms=7, color=colour, mec="black", label="agent (sensor)"),
    ]


def episode_legend_handles() -> list:
    """Legend entries for every mark of ``episode_figure``."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    mid = TIME_CMAP(0.5)
    return [
        Line2D([], [], color="#9a9a9a", ls=":", label="f(x)"),
        Line2D([], [], color=OBJECT_COLOUR, lw=1.4, label="object segments"),
        Line2D([], [], color=HULL_COLOUR, lw=0.8, ls="--", label="convex hull (collision)"),
        Line2D([], [], ls="", marker="s", ms=7, mfc=mid, mec=mid, label="agent at step t (number: t)"),
        Line2D([], [], ls="", marker="o", ms=6, color=mid, mec="black", label="point (colour: step covering it)"),
        Line2D([], [], ls="", marker="o", ms=6, color="white", mec="black", label="point never covered"),
        Patch(facecolor=mid, alpha=0.25, edgecolor=mid, label="FOV of a step that covered a point"),
        Line2D([], [], color=mid, lw=0.6, ls=":", label="ray, whole length"),
        Line2D([], [], color=mid, lw=1.0, marker="D", ms=3, label="ray from its last hit to the sensor"),
        Patch(facecolor=COLLIDING_COLOUR, edgecolor="#d0d0d0", label="colliding cell"),
    ]


def _scalar_mappable(norm):
    from matplotlib.cm import ScalarMappable

    return ScalarMappable(norm=norm, cmap=TIME_CMAP)


def occluding_view(world: World, shape) -> tuple[int, int]:
    """A (free cell, camera) whose FOV holds a point the object hides: the one with the most
    occluded points in the FOV (then the most covered ones), for ``sensor_figure``."""
    obj = world.objects(world.as_objects(_np(shape)))
    points, free = obj["points"], obj["free"][0]
    c = world.config
    cells, cams, p = world.cell_centres.shape[0], len(c.cameras_deg), c.n_points
    pos = world.cell_centres[:, None].expand(cells, cams, 2).reshape(-1, 2)
    cam = torch.arange(cams, device=world.device).repeat(cells)
    theta = torch.deg2rad(world.camera_deg[cam])
    pts = points.expand(cells * cams, p, 2)
    inside = geometry.in_fov(pts, pos, theta, c.fov_deg, c.range_m)
    covered = world.trace(pts, pos, cam)
    score = ((inside & ~covered).sum(-1) * (p + 1) + covered.sum(-1)).reshape(cells, cams)
    score = torch.where(free[:, None], score, -1)
    best = int(score.argmax())
    return best // cams, best % cams


def sensor_figure(world: World, shape=(8.0, 8.0, 2.0), position=(10.0, 15.0), view: tuple[int, int] | None = None):
    """The sensor model as in the paper's Fig. 1 and 4, two panels.

    Left: from ``position`` (metres), the FOV triangle and rays at every camera rotation, with
    h, phi, s_l and b_l marked on the unrotated one. Right: the object ``shape`` and a view
    (``view`` = (cell, camera), default ``occluding_view``) in which the object blocks rays, so
    a point inside the FOV is occluded (red x) while others are covered (ringed).
    """
    c = world.config
    fig = Figure(figsize=(12, 6), layout="constrained")
    left, right = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    draw_cells(left, world)
    x = np.asarray(position, dtype=float)
    colours = TIME_CMAP(np.linspace(0.15, 0.95, len(c.cameras_deg)))
    side, base = geometry.fov_lengths(c.fov_deg, c.range_m)
    for deg, colour in zip(c.cameras_deg, colours, strict=True):
        draw_fov(left, world, x, deg, colour, alpha=0.1)
        rho = ray_origins(world, x, deg)
        for origin in rho:
            left.plot([origin[0], x[0]], [origin[1], x[1]], color=colour, lw=0.6)
        left.annotate(
            f"θ = {deg:g}°",
            x + (rho.mean(0) - x) * 0.8,
            ha="center",
            fontsize=8,
            color=colour,
            bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.8),
        )
    left.scatter([x[0]], [x[1]], marker="s", s=60, color="black", zorder=7)
    left.annotate("$x_t$", x, xytext=(6, 6), textcoords="offset points")
    apex, lo, hi = fov_triangle(world, x, 0.0)
    left.annotate(
        f"h = {c.range_m:g} m",
        (x[0], x[1] - c.range_m / 2),
        xytext=(-4, 0),
        textcoords="offset points",
        ha="right",
        fontsize=8,
    )
    left.annotate(
        f"$b_\\ell$ = {base:.2f} m", (lo + hi) / 2, xytext=(0, -12), textcoords="offset points", ha="center", fontsize=8
    )
    left.annotate(f"$s_\\ell$ = {side:.2f} m", (apex + hi) / 2, xytext=(8, 0), textcoords="offset points", fontsize=8)
    left.annotate(f"φ = {c.fov_deg:g}°", apex, xytext=(0, -22), textcoords="offset points", ha="center", fontsize=8)
    left.set_title(f"FOV at the {len(c.cameras_deg)} camera rotations, {c.n_rays} rays each", fontsize=9)

    cell, camera = view if view is not None else occluding_view(world, shape)
    obj = world.objects(world.as_objects(_np(shape)))
    points, free = obj["points"][0], obj["free"][0]
    draw_cells(right, world, free)
    draw_object(right, world, shape, points, hull=False)
    covered = draw_view(right, world, points, world.cell_centres[cell], camera)
    deg = float(world.camera_deg[camera])
    inside = _np(
        geometry.in_fov(
            points[None],
            world.cell_centres[cell][None],
            torch.deg2rad(world.camera_deg[camera])[None],
            c.fov_deg,
            c.range_m,
        )[0]
    ).astype(bool)
    draw_points(right, points, crossed=inside & ~covered, label="occluded")
    right.legend(handles=[*right.get_legend_handles_labels()[0], *view_legend_handles()], loc="upper right", fontsize=7)
    hidden = ", ".join(f"p{k}" for k in np.flatnonzero(inside & ~covered)) or "none"
    right.set_title(
        f"cell {cell}, camera {deg:g}°: rays stop at the last segment hit;\n"
        f"covered (ringed): {', '.join(f'p{k}' for k in np.flatnonzero(covered)) or 'none'}; "
        f"in the FOV but occluded (x): {hidden}",
        fontsize=9,
    )
    return fig
