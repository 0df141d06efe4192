"""Frames of the scene as pixels: the gymnasium env's ``render()`` and ``deepcov render --out FILE.gif``.

``draw_state`` draws one moment of an episode (object, free cells, the agent, its FOV and rays,
covered and uncovered points, the path so far) from ``deepcov.sim.draw``' building blocks;
``state_frame`` turns it into an H x W x 3 uint8 array (matplotlib's Agg canvas), and
``save_gif`` animates a recorded ``Episode`` with one frame per step (``PillowWriter``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from deepcov.sim import draw
from deepcov.sim.episodes import Episode, to_numpy
from deepcov.sim.world import State, World
from deepcov.util.files import atomic_path

COVERED_COLOUR = "tab:green"


def draw_state(
    ax: Axes, world: World, shape, position, camera: int, covered, path=None, title: str | None = None, angle=None
) -> None:
    """One moment of an episode on ``ax``.

    shape: (a, b, c) or points [P, 2]; position [2] metres; camera: index of the last camera (-1: none yet, as
    after reset: no FOV drawn); angle: its angle in degrees where it is not the camera's (the continuous-action
    world); covered [P] bool: points covered so far; path [T, 2]: the positions visited so far (drawn as a line).
    """
    obj = world.objects(world.as_objects(to_numpy(shape)))
    points = obj["points"][0]
    draw.draw_cells(ax, world, obj["free"][0])
    draw.draw_object(ax, world, shape, points, hull=False)
    if path is not None and len(path) > 1:
        p = np.asarray(path, dtype=float)
        ax.plot(p[:, 0], p[:, 1], color="#808080", lw=0.8, zorder=3)
    handles = [
        Line2D([], [], color="#9a9a9a", ls=":", label="f(x)"),
        Line2D([], [], color=draw.OBJECT_COLOUR, lw=1.4, label="object segments"),
    ]
    if camera >= 0:
        draw.draw_view(ax, world, points, position, int(camera), angle=angle)
        handles += [
            Line2D([], [], color=draw.FOV_COLOUR, lw=6, alpha=0.3, label="field of view"),
            Line2D([], [], color=draw.FOV_COLOUR, lw=1.0, marker="D", ms=4, label="ray to its last hit"),
            Line2D([], [], ls="", marker="o", ms=9, mfc="none", mec=draw.FOV_COLOUR, label="seen in this view"),
        ]
    else:
        x = to_numpy(position)
        ax.scatter([x[0]], [x[1]], s=60, marker="s", color=draw.FOV_COLOUR, edgecolors="black", zorder=7)
    covered = to_numpy(covered).astype(bool)
    draw.draw_points(ax, points, colours=np.where(covered, COVERED_COLOUR, "white"), numbers=False)
    handles += [
        Line2D([], [], ls="", marker="s", color=draw.FOV_COLOUR, mec="black", label="agent"),
        Line2D([], [], ls="", marker="o", color=COVERED_COLOUR, mec="black", label="covered point"),
        Line2D([], [], ls="", marker="o", color="white", mec="black", label="uncovered point"),
    ]
    ax.legend(handles=handles, loc="upper right", fontsize=6, framealpha=0.85)
    if title:
        ax.set_title(title, fontsize=8)


def state_title(world: World, shape, t: int, covered) -> str:
    covered = to_numpy(covered).astype(bool)
    return f"{draw.object_name(shape)}, step {t}: {int(covered.sum())}/{covered.size} points covered"


def state_frame(world: World, state: State, index: int = 0, size_px: int = 480) -> np.ndarray:
    """Entry ``index`` of ``state`` drawn as an H x W x 3 uint8 array (H = W = ``size_px``)."""
    fig = Figure(figsize=(size_px / 100, size_px / 100), dpi=100, layout="constrained")
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    shape, covered = state.shape[index], state.covered[index]
    if not torch.equal(world.objects(shape[None])["points"][0], state.points[index]):
        shape = state.points[index]  # not a bell: the object is its points
    draw_state(
        ax,
        world,
        shape,
        state.position[index],
        int(state.camera[index]),
        covered,
        title=state_title(world, shape, int(state.t[index]), covered),
    )
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def save_gif(world: World, episode: Episode, path: str | Path, title: str = "", fps: float = 2, dpi: int = 100):
    """Animate ``episode``: frame t (0 .. T) shows the agent after step t, the points covered so far
    and the path; written with matplotlib's ``PillowWriter``. Returns the number of frames (T + 1)."""
    from matplotlib.animation import FuncAnimation, PillowWriter

    fig = Figure(figsize=(6.4, 6.4), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    steps = len(episode.cameras)
    covered = np.vstack([np.zeros((1, episode.seen.shape[1]), bool), np.logical_or.accumulate(episode.seen, 0)])

    def frame(t: int):
        ax.clear()
        camera = int(episode.cameras[t - 1]) if t > 0 else -1
        heading = state_title(world, episode.shape, t, covered[t])
        draw_state(
            ax,
            world,
            episode.shape,
            episode.positions[t],
            camera,
            covered[t],
            path=episode.positions[: t + 1],
            title=f"{title}\n{heading}" if title else heading,
            angle=float(episode.angles[t - 1]) if t > 0 else None,
        )
        return []

    with atomic_path(path) as tmp:
        FuncAnimation(fig, frame, frames=steps + 1, blit=False).save(str(tmp), writer=PillowWriter(fps=fps), dpi=dpi)
    return steps + 1
