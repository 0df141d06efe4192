"""A 3D team episode as a figure (team.md §8): the mesh, the targets the team saw and missed, and each camera's
trajectory in its own colour (the 2D team's colours, ``deepcov.sim.team_draw``), its start a square.

``record_team_episode`` plays one case of a ``BuiltTeam`` with ``deepcov.sim.play.play`` and keeps every pose;
``team_episode_figure`` draws it. ``deepcov render --cases TEAM3D.json`` and ``benchmarks/team3d_episodes.py`` use
them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from matplotlib.lines import Line2D

from deepcov.figures.render3d import draw_outcome, outcome_handles, world_centres
from deepcov.sim.interface import index_state
from deepcov.sim.play import play
from deepcov.sim.team_draw import AGENT_COLOURS
from deepcov.sim3d import draw
from deepcov.sim3d.team import TeamWorld3D


@dataclass(frozen=True)
class TeamEpisode3D:
    """One 3D team episode: scene index and name; positions [T + 1, K, 3] metres (row 0 the starts); covered [N]
    the targets seen at the end; targets [N] those some pose sees; steps, success, collisions."""

    scene: int
    name: str
    positions: np.ndarray
    covered: np.ndarray
    targets: np.ndarray
    steps: int
    success: bool
    collisions: int


def record_team_episode(team: TeamWorld3D, start, policy) -> TeamEpisode3D:
    """Play ``policy(team, state) -> [1, K]`` from the one-episode team state ``start`` to its end."""
    with torch.no_grad():
        played = play(team, policy, start, keep_states=True)
    world = team.world
    scene = int(start.scene[0])
    steps = int(played.steps[0])
    centres = draw.to_numpy(world_centres(world))
    cells = torch.stack([s.cell[0] for s in played.states[: steps + 1]]).cpu().numpy()
    n = world.scenes[scene].points.shape[0]
    return TeamEpisode3D(
        scene,
        world.scenes[scene].mesh.name,
        centres[cells],
        draw.to_numpy(world.covered_mask(played.state.agent(0))[0])[:n].astype(bool),
        draw.to_numpy(world.targets[scene])[:n].astype(bool),
        steps,
        bool(played.success[0]),
        int(played.collisions[0]),
    )


def record_case(built_team, i: int, policy) -> TeamEpisode3D:
    """``record_team_episode`` on case ``i`` of a ``BuiltTeam``."""
    start = index_state(built_team.start, torch.tensor([i], device=built_team.team.device))
    return record_team_episode(built_team.team, start, policy)


def team_episode_figure(team: TeamWorld3D, episode: TeamEpisode3D, title: str | None = None, size_px: int = 640):
    """The episode: the mesh, the targets seen (green) and missed (red), camera k's path in colour k."""
    world = team.world
    scene = world.scenes[episode.scene]
    fig, ax = draw.frame_figure(size_px)
    draw.setup_axes(ax, world.config)
    draw.draw_mesh(ax, scene.mesh, edges=len(scene.mesh.faces) <= 400)
    draw_outcome(ax, scene.points, episode.covered, episode.targets)
    for k in range(episode.positions.shape[1]):
        colour = AGENT_COLOURS[k % len(AGENT_COLOURS)]
        p = episode.positions[:, k]
        ax.plot(p[:, 0], p[:, 1], p[:, 2], color=colour, lw=1.8, zorder=4)
        ax.scatter(p[1:, 0], p[1:, 1], p[1:, 2], s=10, c=colour, edgecolors="black", linewidths=0.3, zorder=6)
        ax.scatter([p[0, 0]], [p[0, 1]], [p[0, 2]], s=60, marker="s", c=colour, edgecolors="black", zorder=7)
    seen, total = int((episode.covered & episode.targets).sum()), int(episode.targets.sum())
    result = f"{episode.steps} steps, {seen}/{total} targets seen, {episode.collisions} collisions" + (
        "" if episode.success else ", not finished"
    )
    ax.set_title(f"{title}\n{result}" if title else f"{episode.name}: {result}", fontsize=8)
    handles = outcome_handles(True) + [
        Line2D([], [], color=AGENT_COLOURS[k % len(AGENT_COLOURS)], lw=1.8, label=f"camera {k}")
        for k in range(episode.positions.shape[1])
    ]
    ax.legend(handles=handles, loc="upper right", fontsize=6, framealpha=0.85)
    return fig
