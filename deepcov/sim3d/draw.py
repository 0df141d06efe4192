"""Drawing the 3D world with matplotlib's mplot3d: the mesh, its targets, the camera and its frustum.

The building blocks take a 3D ``Axes`` and numpy-convertible arrays (metres, degrees), so a figure or a
notebook can compose them; ``state_frame`` puts them together into the pixels of one moment of an episode
(the 3D gymnasium env's ``render()``), and ``deepcov.figures.render3d`` draws scenes, episodes and GIFs.

- ``draw_mesh``: the triangles as one ``Poly3DCollection``, each face shaded by its normal;
- ``draw_targets``: seen targets green, targets not yet seen white, targets no pose sees grey crosses;
- ``frustum``, ``draw_frustum``, ``draw_camera``: a pose's view pyramid (apex at the camera, far corners
  at the zoom level's range) from the camera's own frames (``camera.orientation_frames``);
- ``setup_axes``: the workspace box, equal scale on every axis, one view angle.
"""

from __future__ import annotations

import numpy as np
import torch
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from deepcov.sim3d import camera
from deepcov.sim3d.config import World3DConfig
from deepcov.sim3d.mesh import Mesh

MESH_COLOUR = np.array([0.72, 0.74, 0.78])
SEEN_COLOUR, UNSEEN_COLOUR, UNCOVERABLE_COLOUR = "tab:green", "white", "#9a9a9a"
CAMERA_COLOUR = "tab:blue"
LIGHT = np.array([0.4, -0.5, 0.75]) / np.linalg.norm([0.4, -0.5, 0.75])  # unit direction towards the light
VIEW = (28.0, -58.0)  # (elevation, azimuth) in degrees, matplotlib's view_init


def to_numpy(x) -> np.ndarray:
    """A tensor (any device) or array-like as a numpy array."""
    return x.detach().cpu().numpy() if isinstance(x, torch.Tensor) else np.asarray(x)


# --------------------------------------------------------------------------- poses
def pose_angles(config: World3DConfig, pan: int, tilt: int) -> tuple[float, float]:
    """(pan, tilt) in degrees of the lattice pose's pan step and tilt level (camera.py's convention)."""
    return 360.0 * int(pan) / config.pan_steps, float(config.tilts_deg[int(tilt)])


def cell_position(config: World3DConfig, cell: int) -> np.ndarray:
    """[3] the centre of ``cell``, metres (``camera.cell_centres``)."""
    return to_numpy(camera.cell_centres(config, torch.float64)[int(cell)])


def frustum(
    config: World3DConfig, position, pan_deg: float, tilt_deg: float, zoom: int, reach: float | None = None
) -> np.ndarray:
    """[5, 3] the view pyramid of a pose: the apex (the camera), then the far corners (right-up,
    left-up, left-down, right-down), each at the zoom level's range from the apex (world3d.md §5), or at
    ``reach`` metres when given."""
    f = camera.orientation_frames(config, [pan_deg], [tilt_deg], torch.float64)
    k = int(zoom)
    forward, right, up = (to_numpy(v[k]) for v in (f.forward, f.right, f.up))
    tan, reach = float(f.tan_half[k]), float(f.reach[k]) if reach is None else float(reach)
    corners = [forward + tan * (sr * right + su * up) for sr, su in ((1, 1), (-1, 1), (-1, -1), (1, -1))]
    scale = reach / np.linalg.norm(corners[0])
    apex = np.asarray(to_numpy(position), dtype=np.float64)
    return np.vstack([apex, *(apex + scale * c for c in corners)])


# --------------------------------------------------------------------------- building blocks
def setup_axes(ax, config: World3DConfig, view: tuple[float, float] = VIEW, ticks: bool = False, box=None) -> None:
    """The workspace box (or ``box``: lo [3], hi [3] metres) as the axes' limits, equal scale on x, y and z,
    the view angle; no tick labels unless asked."""
    lo, hi = workspace_box(config) if box is None else (np.asarray(box[0], float), np.asarray(box[1], float))
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(tuple(hi - lo))
    ax.view_init(*view)
    ax.computed_zorder = False  # layers by zorder: mesh, frustums, trajectory, targets, camera
    if not ticks:
        ax.set_xticklabels([])
        ax.set_yticklabels([])
        ax.set_zticklabels([])
    ax.set_xlabel("x", labelpad=-12)
    ax.set_ylabel("y", labelpad=-12)
    ax.set_zlabel("z", labelpad=-12)


def shaded(normals: np.ndarray, colour=MESH_COLOUR) -> np.ndarray:
    """[F, 4] RGBA face colours: ``colour`` lit by ``LIGHT`` (ambient 0.45, diffuse 0.55)."""
    light = 0.45 + 0.55 * np.clip(normals @ LIGHT, 0, 1)
    rgb = np.clip(np.asarray(colour)[None] * light[:, None] * 1.1, 0, 1)
    return np.hstack([rgb, np.ones((len(rgb), 1))])


def draw_mesh(ax, mesh: Mesh, colour=MESH_COLOUR, alpha: float = 1.0, edges: bool = False):
    """The mesh's triangles, each face shaded by its normal. Returns the ``Poly3DCollection``."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    faces = shaded(mesh.face_normals, colour)
    faces[:, 3] = alpha
    poly = Poly3DCollection(
        mesh.triangles, facecolors=faces, edgecolors=(0.3, 0.3, 0.3, 0.4) if edges else "none", linewidths=0.3
    )
    poly.set_zorder(1)
    ax.add_collection3d(poly)
    return poly


def draw_targets(ax, points, covered=None, targets=None, size: float = 14.0) -> None:
    """Targets [N, 3]: covered [N] bool green, the rest white; targets [N] bool False (no pose sees the
    point, so it is no target of the episode) as grey crosses."""
    p = to_numpy(points).astype(float)
    n = len(p)
    covered = np.zeros(n, bool) if covered is None else to_numpy(covered).astype(bool)[:n]
    targets = np.ones(n, bool) if targets is None else to_numpy(targets).astype(bool)[:n]
    for mask, colour in ((targets & ~covered, UNSEEN_COLOUR), (targets & covered, SEEN_COLOUR)):
        if mask.any():
            q = p[mask]
            ax.scatter(
                q[:, 0],
                q[:, 1],
                q[:, 2],
                s=size,
                c=colour,
                edgecolors="black",
                linewidths=0.5,
                depthshade=False,
                zorder=5,
            )
    if (~targets).any():
        q = p[~targets]
        ax.scatter(q[:, 0], q[:, 1], q[:, 2], s=size, c=UNCOVERABLE_COLOUR, marker="x", depthshade=False, zorder=5)


def clip_polygon(polygon: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """A convex polygon [K, 3] cut to the box lo <= p <= hi (Sutherland-Hodgman, one plane at a time):
    [K', 3], empty where nothing of it is inside."""
    poly = np.asarray(polygon, dtype=float)
    for axis in range(3):
        for bound, sign in ((lo[axis], 1.0), (hi[axis], -1.0)):
            if len(poly) == 0:
                return poly
            d = sign * (poly[:, axis] - bound)  # >= 0 inside
            out = []
            for i in range(len(poly)):
                a, b, da, db = poly[i], poly[(i + 1) % len(poly)], d[i], d[(i + 1) % len(poly)]
                if da >= 0:
                    out.append(a)
                if (da >= 0) != (db >= 0):
                    out.append(a + (b - a) * (da / (da - db)))
            poly = np.array(out).reshape(-1, 3)
    return poly


def clip_segment(a, b, lo: np.ndarray, hi: np.ndarray) -> np.ndarray | None:
    """The part [2, 3] of the segment a -> b inside the box lo <= p <= hi (Liang-Barsky), None if none."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    t0, t1, d = 0.0, 1.0, b - a
    for axis in range(3):
        for p, q in ((-d[axis], a[axis] - lo[axis]), (d[axis], hi[axis] - a[axis])):
            if p == 0:
                if q < 0:
                    return None
                continue
            t = q / p
            if p < 0:
                t0 = max(t0, t)
            else:
                t1 = min(t1, t)
            if t0 > t1:
                return None
    return np.vstack([a + t0 * d, a + t1 * d])


def workspace_box(config: World3DConfig) -> tuple[np.ndarray, np.ndarray]:
    w, h = config.half_width, config.height
    return np.array([-w, -w, 0.0]), np.array([w, w, h])


def draw_frustum(
    ax,
    corners: np.ndarray,
    colour=CAMERA_COLOUR,
    alpha: float = 0.12,
    lw: float = 0.8,
    box: tuple[np.ndarray, np.ndarray] | None = None,
    zorder: float = 2,
) -> None:
    """A view pyramid [5, 3] (``frustum``): four translucent sides and its edges, cut to ``box`` (lo [3],
    hi [3]; mplot3d does not clip to the axes)."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    apex, far = corners[0], corners[1:]
    sides = [np.array([apex, far[i], far[(i + 1) % 4]]) for i in range(4)]
    edges = [(apex, c) for c in far] + [(far[i], far[(i + 1) % 4]) for i in range(4)]
    if box is not None:
        sides = [p for p in (clip_polygon(s, *box) for s in sides) if len(p) >= 3]
        edges = [e for e in (clip_segment(a, b, *box) for a, b in edges) if e is not None]
    if sides:
        poly = Poly3DCollection(sides, facecolors=colour, edgecolors="none", alpha=alpha)
        poly.set_zorder(zorder)
        ax.add_collection3d(poly)
    for a, b in edges:
        ax.plot(*zip(a, b, strict=True), color=colour, lw=lw, alpha=min(1.0, 4 * alpha + 0.2), zorder=zorder)


def draw_camera(
    ax,
    config: World3DConfig,
    position,
    pan_deg: float,
    tilt_deg: float,
    zoom: int,
    colour=CAMERA_COLOUR,
    alpha: float = 0.12,
) -> None:
    """The camera at ``position`` [3] (a square marker) and its frustum."""
    p = to_numpy(position).astype(float)
    ax.scatter([p[0]], [p[1]], [p[2]], s=40, marker="s", c=colour, edgecolors="black", depthshade=False, zorder=6)
    draw_frustum(ax, frustum(config, p, pan_deg, tilt_deg, zoom), colour, alpha, box=workspace_box(config))


def legend_handles() -> list[Line2D]:
    return [
        Line2D([], [], ls="", marker="o", color=SEEN_COLOUR, mec="black", label="seen"),
        Line2D([], [], ls="", marker="o", color=UNSEEN_COLOUR, mec="black", label="not yet seen"),
        Line2D([], [], ls="", marker="x", color=UNCOVERABLE_COLOUR, label="seen from no pose"),
        Line2D([], [], ls="", marker="s", color=CAMERA_COLOUR, mec="black", label="camera"),
    ]


def canvas_pixels(fig: Figure) -> np.ndarray:
    """The figure drawn by matplotlib's Agg canvas: H x W x 3 uint8."""
    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


# --------------------------------------------------------------------------- one moment of an episode
def draw_moment(
    ax, config: World3DConfig, mesh: Mesh, points, covered, targets, pose, path=None, title: str | None = None
) -> None:
    """One moment of an episode on a 3D ``ax``: the mesh, its targets (covered [N] bool, targets [N] bool:
    the points some pose sees), the camera at pose (cell, pan step, tilt level, zoom level) and its frustum;
    path [T, 3] (metres) drawn as the trajectory so far."""
    setup_axes(ax, config)
    draw_mesh(ax, mesh)
    draw_targets(ax, points, covered, targets)
    if path is not None and len(path) > 1:
        q = np.asarray(path, dtype=float)
        ax.plot(q[:, 0], q[:, 1], q[:, 2], color="#606060", lw=1.0, zorder=3)
    cell, pan, tilt, zoom = (int(v) for v in pose)
    pan_deg, tilt_deg = pose_angles(config, pan, tilt)
    draw_camera(ax, config, cell_position(config, cell), pan_deg, tilt_deg, zoom)
    if title:
        ax.set_title(title, fontsize=8)


def moment_title(name: str, step: int, covered, targets) -> str:
    covered, targets = to_numpy(covered).astype(bool), to_numpy(targets).astype(bool)
    return f"{name}, step {step}: {int((covered & targets).sum())}/{int(targets.sum())} targets seen"


def frame_figure(size_px: int = 480):
    """A square figure of ``size_px`` pixels on an Agg canvas and its 3D axes (the frames' layout)."""
    fig = Figure(figsize=(size_px / 100, size_px / 100), dpi=100)
    FigureCanvasAgg(fig)
    return fig, fig.add_axes((0, 0, 1, 0.95), projection="3d")


def state_frame(world, state, index: int = 0, size_px: int = 480, path=None) -> np.ndarray:
    """Entry ``index`` of a ``State3D`` of ``world`` (a ``World3D``) drawn as an H x W x 3 uint8 array
    (H = W = ``size_px``); path [T, 3]: the camera positions so far (metres), drawn as the trajectory."""
    m = int(state.scene[index])
    scene = world.scenes[m]
    n = scene.points.shape[0]
    covered = to_numpy(world.covered_mask(state)[index])[:n]
    targets = to_numpy(world.targets[m])[:n]
    pose = [int(v[index]) for v in (state.cell, state.pan, state.tilt, state.zoom)]
    fig, ax = frame_figure(size_px)
    title = moment_title(scene.mesh.name, int(state.steps[index]), covered, targets)
    draw_moment(ax, world.config, scene.mesh, scene.points, covered, targets, pose, path, title)
    ax.legend(handles=legend_handles(), loc="upper right", fontsize=6, framealpha=0.85)
    return canvas_pixels(fig)
