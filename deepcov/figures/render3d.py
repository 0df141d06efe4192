"""Figures of the 3D world: scenes, episodes (PNG and GIF) and a picture of each mesh family.

The drawing blocks come from ``deepcov.sim3d.draw`` (mesh, targets, camera and frustum, one moment);
this module records episodes and puts the blocks together:

- ``record_episode``: one episode of a policy (``GreedyNBV``, ``CoverThenTour``, a learner) or of given
  actions on one scene of a ``World3D``, as numpy arrays (``Episode3D``);
- ``scene_figure``: a scene's mesh and targets (covered, missed, seen from no pose), optionally one pose;
- ``episode_figure``: an episode: the mesh, the targets it covered and missed, the trajectory of camera
  positions coloured by time, and the frustum of each view that saw something new (or of every view);
- ``save_figure``, ``save_gif``: a figure as PNG; an episode as a GIF of one frame per step (Pillow);
- ``family_figure``, ``families_figure``, ``save_family_pictures``: each family's mesh (the README's pictures).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import torch
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from deepcov.sim3d import draw
from deepcov.sim3d.config import World3DConfig
from deepcov.sim3d.families import FAMILIES, family_mesh
from deepcov.sim3d.scene import Scene
from deepcov.sim3d.world import Pose, World3D
from deepcov.util import files

MISSED_COLOUR = "tab:red"
TIME_CMAP = "plasma"


@dataclasses.dataclass(frozen=True)
class Episode3D:
    """One recorded episode of one environment (T steps, N targets); numpy arrays.

    poses: [T + 1, 4] int (cell, pan step, tilt level, zoom level) after step t (row 0: the start);
    positions: [T + 1, 3] metres; covered: [T + 1, N] bool, the targets seen after step t; new, collided,
    reward: [T] per step; targets: [N] bool (seen from some pose); terminated: every target seen.
    """

    scene: int
    name: str
    poses: np.ndarray
    positions: np.ndarray
    covered: np.ndarray
    new: np.ndarray
    collided: np.ndarray
    reward: np.ndarray
    targets: np.ndarray
    terminated: bool

    @property
    def steps(self) -> int:
        return len(self.new)

    @property
    def first_seen(self) -> np.ndarray:
        """[N] int: the step t (1..T) that first saw each target, 0 where never seen."""
        ever = self.covered[-1]
        return np.where(ever, self.covered.argmax(0), 0)

    @property
    def fraction_covered(self) -> float:
        return float((self.covered[-1] & self.targets).sum() / max(int(self.targets.sum()), 1))


def record_episode(
    world: World3D,
    policy: Callable | None = None,
    actions: Sequence[int] | None = None,
    scene: int = 0,
    start: Sequence[int] | None = None,
    max_steps: int | None = None,
) -> Episode3D:
    """Run one episode on scene ``scene`` of ``world`` and record it: the given ``actions``, or ``policy``
    (``policy(world, state) -> LongTensor [1]``) until done or ``max_steps`` (default: the config's).

    start: (cell, pan, tilt, zoom), or None for the world's draw (``World3D.reset``)."""
    if (actions is None) == (policy is None):
        raise ValueError("record_episode needs exactly one of actions and policy")
    device = world.device
    pose = None if start is None else Pose(*(torch.tensor([int(v)], device=device) for v in start))
    state = world.reset(torch.tensor([scene], device=device), pose)
    limit = len(actions) if actions is not None else (max_steps or world.config.max_steps)
    centres = draw.to_numpy(world_centres(world))
    n = world.scenes[scene].points.shape[0]
    poses, covered, new, collided, reward = [_pose(state)], [_covered(world, state, n)], [], [], []
    terminated = False
    for t in range(limit):
        action = torch.tensor([int(actions[t])], device=device) if actions is not None else policy(world, state)
        out = world.step(state, action)
        state = out.state
        poses.append(_pose(state))
        covered.append(_covered(world, state, n))
        new.append(int(out.new[0]))
        collided.append(bool(out.collided[0]))
        reward.append(float(out.reward[0]))
        if bool(out.done[0]):
            terminated = bool(out.terminated[0])
            break
    poses_np = np.array(poses, dtype=np.int64)
    return Episode3D(
        scene,
        world.scenes[scene].mesh.name,
        poses_np,
        centres[poses_np[:, 0]],
        np.array(covered),
        np.array(new, dtype=np.int64),
        np.array(collided, dtype=bool),
        np.array(reward),
        draw.to_numpy(world.targets[scene])[:n].astype(bool),
        terminated,
    )


def world_centres(world: World3D) -> torch.Tensor:
    from deepcov.sim3d.camera import cell_centres

    return cell_centres(world.config, torch.float64)


def _pose(state) -> list[int]:
    return [int(v[0]) for v in (state.cell, state.pan, state.tilt, state.zoom)]


def _covered(world: World3D, state, n: int) -> np.ndarray:
    return draw.to_numpy(world.covered_mask(state)[0])[:n].astype(bool)


# --------------------------------------------------------------------------- scenes
def scene_figure(
    scene: Scene,
    config: World3DConfig,
    covered=None,
    pose: Sequence[int] | None = None,
    title: str | None = None,
    size_px: int = 560,
) -> Figure:
    """A scene: its mesh and targets (covered [N] bool green, others red when ``covered`` is given, white
    otherwise; targets no pose sees grey crosses), and the camera of ``pose`` (cell, pan, tilt, zoom)."""
    fig, ax = draw.frame_figure(size_px)
    draw.setup_axes(ax, config)
    draw.draw_mesh(ax, scene.mesh, edges=True)
    targets = draw.to_numpy(scene.coverable).astype(bool)
    draw_outcome(ax, scene.points, covered, targets)
    if pose is not None:
        cell, pan, tilt, zoom = (int(v) for v in pose)
        draw.draw_camera(ax, config, draw.cell_position(config, cell), *draw.pose_angles(config, pan, tilt), zoom)
    n = len(targets)
    ax.set_title(
        title
        or f"{scene.mesh.name}: {len(scene.mesh.faces)} triangles, {int(targets.sum())}/{n} "
        "targets seen from some pose",
        fontsize=8,
    )
    ax.legend(handles=outcome_handles(covered is not None), loc="upper right", fontsize=6, framealpha=0.85)
    return fig


def draw_outcome(ax, points, covered, targets) -> None:
    """The targets: covered [N] green and missed red (white without ``covered``); no pose's grey crosses."""
    if covered is None:
        draw.draw_targets(ax, points, None, targets)
        return
    covered = draw.to_numpy(covered).astype(bool)
    draw.draw_targets(ax, points, covered, targets)
    missed = targets & ~covered
    if missed.any():
        q = draw.to_numpy(points)[missed]
        ax.scatter(
            q[:, 0],
            q[:, 1],
            q[:, 2],
            s=16,
            c=MISSED_COLOUR,
            edgecolors="black",
            linewidths=0.5,
            depthshade=False,
            zorder=5,
        )


def outcome_handles(outcome: bool) -> list[Line2D]:
    """The legend of ``draw_outcome``'s marks."""
    handles = [
        Line2D(
            [],
            [],
            ls="",
            marker="o",
            color=draw.SEEN_COLOUR if outcome else draw.UNSEEN_COLOUR,
            mec="black",
            label="covered" if outcome else "target",
        ),
        Line2D([], [], ls="", marker="x", color=draw.UNCOVERABLE_COLOUR, label="seen from no pose"),
    ]
    if outcome:
        handles.insert(1, Line2D([], [], ls="", marker="o", color=MISSED_COLOUR, mec="black", label="missed"))
    return handles


# --------------------------------------------------------------------------- episodes
def episode_figure(
    world: World3D, episode: Episode3D, title: str | None = None, frustums: str = "new", size_px: int = 640
) -> Figure:
    """An episode: the mesh, the targets it covered (green) and missed (red), the trajectory of camera
    positions coloured by time (start dark, end bright), and the frustums of the views: ``frustums`` "new"
    (each view that saw a target first, drawn as deep as the farthest target it saw first), "all" (every
    view, to its range) or "none"."""
    if frustums not in ("new", "all", "none"):
        raise ValueError(f"frustums must be 'new', 'all' or 'none', got {frustums!r}")
    c = world.config
    scene = world.scenes[episode.scene]
    fig, ax = draw.frame_figure(size_px)
    draw.setup_axes(ax, c)
    draw.draw_mesh(ax, scene.mesh, edges=len(scene.mesh.faces) <= 400)
    cmap, norm = colormaps[TIME_CMAP], Normalize(0, max(episode.steps, 1))
    box = draw.workspace_box(c)
    points = draw.to_numpy(scene.points)
    for t in range(1, episode.steps + 1):
        if frustums == "all" or (frustums == "new" and episode.new[t - 1] > 0):
            cell, pan, tilt, zoom = episode.poses[t]
            fresh = episode.covered[t] & ~episode.covered[t - 1]
            far = np.linalg.norm(points[fresh] - episode.positions[t], axis=1)
            reach = min(c.ranges_m[zoom], 1.1 * far.max()) if len(far) else None
            corners = draw.frustum(c, episode.positions[t], *draw.pose_angles(c, pan, tilt), zoom, reach)
            draw.draw_frustum(ax, corners, cmap(norm(t)), alpha=0.035, lw=0.6, box=box)
    draw_outcome(ax, scene.points, episode.covered[-1], episode.targets)
    p = episode.positions
    for t in range(episode.steps):
        ax.plot(*zip(p[t], p[t + 1], strict=True), color=cmap(norm(t + 1)), lw=1.6, zorder=3)
    ax.scatter(
        p[:, 0],
        p[:, 1],
        p[:, 2],
        c=[cmap(norm(t)) for t in range(len(p))],
        s=12,
        edgecolors="black",
        linewidths=0.3,
        depthshade=False,
        zorder=6,
    )
    ax.scatter([p[0, 0]], [p[0, 1]], [p[0, 2]], s=60, marker="s", c="black", depthshade=False, zorder=7)
    seen, total = int((episode.covered[-1] & episode.targets).sum()), int(episode.targets.sum())
    result = f"{episode.steps} steps, {seen}/{total} targets seen, {int(episode.collided.sum())} collisions" + (
        "" if episode.terminated else ", not finished"
    )
    ax.set_title(f"{title}\n{result}" if title else f"{episode.name}: {result}", fontsize=8)
    handles = outcome_handles(True) + [
        Line2D([], [], ls="", marker="s", color="black", label="start"),
        Line2D([], [], color=cmap(0.6), lw=1.6, label="trajectory (by time)"),
    ]
    ax.legend(handles=handles, loc="upper right", fontsize=6, framealpha=0.85)
    return fig


def save_figure(fig: Figure, path: str | Path, dpi: int = 100) -> Path:
    """Write ``fig`` as an image (PNG by the suffix); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not isinstance(fig.canvas, FigureCanvasAgg):
        FigureCanvasAgg(fig)
    files.save_figure(fig, path, dpi=dpi)  # whole or not at all
    return path


def episode_frames(world: World3D, episode: Episode3D, title: str = "", size_px: int = 480):
    """Frame t (0 .. T) of ``episode`` as H x W x 3 uint8 (H = W = ``size_px``): the camera after step t,
    its frustum, the targets seen so far and the trajectory. A generator."""
    c, scene = world.config, world.scenes[episode.scene]
    for t in range(episode.steps + 1):
        fig, ax = draw.frame_figure(size_px)
        heading = draw.moment_title(episode.name, t, episode.covered[t], episode.targets)
        draw.draw_moment(
            ax,
            c,
            scene.mesh,
            scene.points,
            episode.covered[t],
            episode.targets,
            episode.poses[t],
            path=episode.positions[: t + 1],
            title=f"{title}\n{heading}" if title else heading,
        )
        ax.legend(handles=draw.legend_handles(), loc="upper right", fontsize=6, framealpha=0.85)
        yield draw.canvas_pixels(fig)


def save_gif(
    world: World3D, episode: Episode3D, path: str | Path, title: str = "", fps: float = 2, size_px: int = 480
) -> int:
    """Animate ``episode`` into a looping GIF of ``size_px`` square frames, one per step (``episode_frames``,
    written by Pillow). Returns the number of frames (T + 1)."""
    from PIL import Image

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    frames = [Image.fromarray(f) for f in episode_frames(world, episode, title, size_px)]
    with files.atomic_path(Path(path)) as tmp:  # whole or not at all
        frames[0].save(tmp, format="GIF", save_all=True, append_images=frames[1:], duration=int(1000 / fps), loop=0)
    return len(frames)


# --------------------------------------------------------------------------- families (README)
def draw_family(ax, family: str, seed: int, config: World3DConfig) -> None:
    """``family``'s mesh drawn with ``seed`` on a 3D ``ax``, titled with its name and size."""
    mesh = family_mesh(family, seed, config)
    lo, hi = mesh.vertices.min(0), mesh.vertices.max(0)
    half = max(hi[0] - lo[0], hi[1] - lo[1]) / 2 + 0.1
    mid = (lo + hi) / 2
    draw.setup_axes(ax, config, box=([mid[0] - half, mid[1] - half, 0.0], [mid[0] + half, mid[1] + half, hi[2] + 0.1]))
    draw.draw_mesh(ax, mesh, edges=len(mesh.faces) <= 400)
    ax.set_title(f"{family} (seed {seed}): {len(mesh.faces)} triangles", fontsize=8)


def family_figure(family: str, seed: int = 0, config: World3DConfig | None = None, size_px: int = 400) -> Figure:
    """One picture of ``family``'s mesh drawn with ``seed``."""
    fig, ax = draw.frame_figure(size_px)
    draw_family(ax, family, seed, config or World3DConfig())
    return fig


def families_figure(
    seed: int = 0,
    config: World3DConfig | None = None,
    families: Sequence[str] | None = None,
    columns: int = 4,
    panel_px: int = 300,
) -> Figure:
    """Every family's mesh (default: all of ``FAMILIES``) drawn with ``seed``, one panel each."""
    names = list(families or FAMILIES)
    rows = -(-len(names) // columns)
    cols = min(columns, len(names))
    fig = Figure(figsize=(cols * panel_px / 100, rows * panel_px / 100), dpi=100)
    FigureCanvasAgg(fig)
    fig.subplots_adjust(left=0.0, right=1.0, bottom=0.02, top=0.95, wspace=0.0, hspace=0.1)
    for k, name in enumerate(names):
        draw_family(fig.add_subplot(rows, cols, k + 1, projection="3d"), name, seed, config or World3DConfig())
    return fig


def save_family_pictures(
    out_dir: str | Path,
    seed: int = 0,
    config: World3DConfig | None = None,
    families: Sequence[str] | None = None,
    size_px: int = 400,
) -> list[Path]:
    """One PNG per family, ``out_dir/family3d_<name>.png`` (the README's pictures); returns the paths."""
    return [
        save_figure(family_figure(name, seed, config, size_px), Path(out_dir) / f"family3d_{name}.png")
        for name in (families or FAMILIES)
    ]
