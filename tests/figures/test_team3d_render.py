"""A 3D team episode recorded and drawn (``deepcov.figures.team3d_render``): the record is the team runner's
episode (same steps, success and coverage), its paths start at the cameras' start cells and move one lattice step
at a time, and the figure has one path per camera."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from tiny import tiny_3d

from deepcov.figures.render3d import world_centres
from deepcov.figures.team3d_render import record_team_episode, team_episode_figure
from deepcov.sim.interface import index_state
from deepcov.sim3d.cases import Case3D, build_cases
from deepcov.sim3d.team import TeamGreedy3D, TeamWorld3D, run_team3d, team_starts


@pytest.fixture(scope="module")
def team_and_start():
    built = build_cases([Case3D(family="block", seed=3), Case3D(family="arch", seed=2)], tiny_3d())
    team = TeamWorld3D(built.world, 3)
    start = team.reset(built.start.scene, team_starts(built.world, built.start, 3, seed=31))
    return team, start


def test_the_record_is_the_runners_episode_and_its_paths_walk_the_lattice(team_and_start):
    team, start = team_and_start
    whole = run_team3d(team, start, TeamGreedy3D())
    centres = world_centres(team.world).numpy()
    step = team.world.config.cell
    for i in range(start.batch_size):
        one = index_state(start, torch.tensor([i]))
        episode = record_team_episode(team, one, TeamGreedy3D())
        assert episode.steps == int(whole["steps"][i]) and episode.success == bool(whole["success"][i])
        assert episode.positions.shape == (episode.steps + 1, 3, 3)
        np.testing.assert_allclose(episode.positions[0], centres[one.cell[0].numpy()])
        moves = np.abs(np.diff(episode.positions, axis=0)).max(-1)  # Chebyshev moves of one cell at most
        assert (moves <= step + 1e-9).all()
        if episode.success:
            assert (episode.covered | ~episode.targets).all()


def test_the_figure_draws_one_path_per_camera(team_and_start):
    team, start = team_and_start
    episode = record_team_episode(team, index_state(start, torch.tensor([0])), TeamGreedy3D())
    fig = team_episode_figure(team, episode, title="three cameras")
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert [x for x in labels if x.startswith("camera")] == ["camera 0", "camera 1", "camera 2"]
    assert len(ax.lines) == 3 and f"{episode.steps} steps" in ax.get_title()
