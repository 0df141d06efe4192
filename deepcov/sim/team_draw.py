"""Drawing a team episode (team.md): each agent's trajectory and views in its own colour, as a figure or a GIF.

Built from ``deepcov.sim.draw``'s blocks (cells, object, FOV triangles, points); what each view covers is the
episode's own record (``TeamEpisode.seen``, from ``TeamWorld.step``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from deepcov.sim import draw
from deepcov.sim.team import TeamWorld
from deepcov.util.files import atomic_path

AGENT_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan")


@dataclass(frozen=True)
class TeamEpisode:
    """One team episode: shape (a, b, c) or points [P, 2]; cells [T + 1, K]; cameras [T, K]; seen [T, K, P] bool;
    success."""

    shape: np.ndarray
    cells: np.ndarray
    cameras: np.ndarray
    seen: np.ndarray
    success: bool


def record(team: TeamWorld, shape, start_cells, policy) -> TeamEpisode:
    """Run ``policy(team, state) -> [1, K]`` from ``start_cells`` [K] on one object until the episode ends."""
    w = team.world
    state = team.reset(shapes=w.as_objects(shape), start_cells=torch.as_tensor(start_cells)[None])
    cells, cameras, seen = [state.cell[0]], [], []
    while True:
        out = team.step(state, policy(team, state))
        state = out.state
        cells.append(state.cell[0])
        cameras.append(state.camera[0])
        seen.append(out.seen[0])
        if bool(out.done[0]):
            break
    return TeamEpisode(
        np.asarray(torch.as_tensor(shape).cpu()),
        torch.stack(cells).cpu().numpy(),
        torch.stack(cameras).cpu().numpy(),
        torch.stack(seen).cpu().numpy(),
        bool(out.terminated[0]),
    )


def _scene(ax, world, episode: TeamEpisode, t: int, title: str) -> None:
    """The episode after step t (0 .. T): paths so far, the views of step t, the points covered so far."""
    obj = world.objects(world.as_objects(episode.shape))
    points = obj["points"][0]
    draw.draw_cells(ax, world, obj["free"][0])
    draw.draw_object(ax, world, episode.shape, points, hull=False)
    centres = world.cell_centres.cpu().numpy()
    covered = episode.seen[:t].any((0, 1)) if t else np.zeros(episode.seen.shape[-1], bool)
    handles = []
    for k in range(episode.cells.shape[1]):
        colour = AGENT_COLOURS[k % len(AGENT_COLOURS)]
        path = centres[episode.cells[: t + 1, k]]
        ax.plot(path[:, 0], path[:, 1], color=colour, lw=1.2, marker="o", ms=3, zorder=4)
        if t:
            deg = float(world.camera_deg[int(episode.cameras[t - 1, k])])
            draw.draw_fov(ax, world, path[-1], deg, colour, alpha=0.12)
        ax.scatter(*path[-1], s=70, marker="s", color=colour, edgecolors="black", zorder=7)
        ax.scatter(*path[0], s=40, marker="^", color=colour, edgecolors="black", zorder=7)
        handles.append(Line2D([], [], color=colour, marker="s", mec="black", label=f"agent {k}"))
    draw.draw_points(ax, points, colours=np.where(covered, "tab:green", "white"), numbers=False)
    ax.legend(handles=handles, loc="upper right", fontsize=6, framealpha=0.85)
    ax.set_title(f"{title}\nstep {t}: {int(covered.sum())}/{covered.size} points covered", fontsize=8)


def team_figure(world, episode: TeamEpisode, title: str = "", ax=None) -> Figure:
    """The whole episode: every agent's trajectory (triangle: start, square: end) and its last views, in its
    own colour; each view that covered a point for the first time drawn lightly. On ``ax`` when given (a panel
    of a larger figure), else on a figure of its own."""
    if ax is None:
        fig = Figure(figsize=(6.4, 6.4), layout="constrained")
        FigureCanvasAgg(fig)
        ax = fig.add_subplot()
    steps = episode.cameras.shape[0]
    centres = world.cell_centres.cpu().numpy()
    first = np.zeros(episode.seen.shape[-1], bool)
    for t in range(steps):  # the views that covered something new, agent by agent
        for k in range(episode.cells.shape[1]):
            new = episode.seen[t, k] & ~first
            if new.any():
                deg = float(world.camera_deg[int(episode.cameras[t, k])])
                draw.draw_fov(ax, world, centres[episode.cells[t + 1, k]], deg, AGENT_COLOURS[k % 8], alpha=0.06)
        first |= episode.seen[t].any(0)
    _scene(ax, world, episode, steps, f"{title} ({'success' if episode.success else 'failure'}, {steps} steps)")
    return ax.figure


def save_team_gif(world, episode: TeamEpisode, path: str | Path, title: str = "", fps: float = 2, dpi: int = 100):
    """Animate the episode, one frame per step (0 .. T). Returns the number of frames."""
    from matplotlib.animation import FuncAnimation, PillowWriter

    fig = Figure(figsize=(6.4, 6.4), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    frames = episode.cameras.shape[0] + 1

    def frame(t: int):
        ax.clear()
        _scene(ax, world, episode, t, title)
        return []

    with atomic_path(path) as tmp:
        FuncAnimation(fig, frame, frames=frames, blit=False).save(str(tmp), writer=PillowWriter(fps=fps), dpi=dpi)
    return frames
