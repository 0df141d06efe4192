"""Figures a researcher reads: the notebooks' Q-value explorer, training curves with the optimum, legends."""

import numpy as np
import pytest
import torch

from deepcov.eval.scoring import evaluation_world
from deepcov.figures import explore
from deepcov.figures.training import oracle_mean_steps, plot_dqn_history, plot_training, shapes_title
from deepcov.sim import draw, episodes
from deepcov.sim.config import WorldConfig
from deepcov.sim.policies import GreedyPolicy


@pytest.mark.slow
def test_explorer_figure_and_controls():
    world = evaluation_world(WorldConfig())
    q = lambda state: torch.arange(45, dtype=torch.float64).expand(state.batch_size, 45)  # noqa: E731
    covered = [i < 3 for i in range(11)]
    fig = explore.explorer_figure(world, q, GreedyPolicy(), (8.0, 8.0, 2.0), covered, camera=1, start_cell=95)
    left, right = fig.axes[:2]
    assert "(a, b, c) = (8, 8, 2)" in left.get_title() and "3 points covered" in left.get_title()
    assert "greedy episode from cell 95" in right.get_title()
    blocked = explore.explorer_figure(world, q, GreedyPolicy(), (8.0, 8.0, 2.0), covered, start_cell=24)
    assert "collides" in blocked.axes[1].get_title()
    pytest.importorskip("ipywidgets")
    ui = explore.explorer(world, q, GreedyPolicy(), label="test")
    assert len(ui.children) == 4  # a, b, c / start cell, camera / the mask toggles / the figure


def test_an_episode_can_start_with_points_covered():
    world = evaluation_world(WorldConfig())
    all_but_one = torch.tensor([i != 5 for i in range(11)])
    episode = episodes.record_episode(world, (8.0, 8.0, 2.0), 95, policy=GreedyPolicy(), covered=all_but_one)
    assert episode.seen[:, 5].any() and len(episode.cameras) < 10  # only p5 was left to cover


def test_episode_figure_has_a_legend_for_every_mark():
    world = evaluation_world(WorldConfig())
    episode = episodes.record_episode(world, (8.0, 8.0, 2.0), 95, actions=[2, 7, 12])
    fig = draw.episode_figure(world, episode)
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    for mark in ("agent", "never covered", "FOV", "ray", "colliding cell", "object segments"):
        assert any(mark in label for label in labels), mark


def test_training_figures_name_the_object_and_draw_the_optimum(tmp_path):
    rng = np.random.default_rng(0)
    episodes = {"steps": rng.integers(5, 100, 300), "discounted": rng.normal(size=300)}
    config = WorldConfig(shapes=[(8.0, 8.0, 2.0)])
    assert oracle_mean_steps(config)[0] == pytest.approx(477 / 88)  # world.md §9: 5.42 over the 88 free starts
    assert shapes_title(config) == "(a, b, c) = (8, 8, 2)" and "random objects" in shapes_title(WorldConfig())
    paths = plot_training(episodes, tmp_path, False, 0.8, config)
    assert [p.name for p in paths] == ["fig5a_reward.png", "fig5b_coverage_time.png"]
    history = [{"frames": f, "ratio_to_optimal": 3 / (1 + f), "success_rate": f / 4} for f in range(1, 5)]
    history[0]["ratio_to_optimal"] = None  # no validation episode succeeded yet
    assert plot_dqn_history(history, tmp_path, "test").name == "learning_curve.png"
