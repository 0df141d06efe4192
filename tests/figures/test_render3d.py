"""Drawing the 3D world: frustums, recorded episodes, scene and episode PNGs, GIFs, family pictures."""

import numpy as np
import pytest
import torch
from PIL import Image

from deepcov.envs.gym_env3d import scene_world
from deepcov.figures import render3d
from deepcov.sim3d import draw
from deepcov.sim3d.camera import orientation_frames
from deepcov.sim3d.config import World3DConfig

CONFIG = World3DConfig(n_points=32, half_width=1.5, height=2.0, max_steps=3)
ACTIONS = [34, 12, 125]


@pytest.fixture(scope="module")
def world():
    return scene_world(CONFIG, 0, family="house")


@pytest.fixture(scope="module")
def episode(world):
    return render3d.record_episode(world, actions=ACTIONS, start=(80, 5, 2, 0))


def test_frustum_corners_lie_at_range_around_the_view_direction():
    corners = draw.frustum(CONFIG, [0.0, 0.0, 1.0], 90.0, -30.0, 1)
    apex, far = corners[0], corners[1:]
    np.testing.assert_allclose(np.linalg.norm(far - apex, axis=1), CONFIG.ranges_m[1])
    forward = orientation_frames(CONFIG, [90.0], [-30.0], torch.float64).forward[1].numpy()
    axis = far.mean(0) - apex
    np.testing.assert_allclose(axis / np.linalg.norm(axis), forward, atol=1e-12)
    lo, hi = draw.workspace_box(CONFIG)
    assert len(draw.clip_polygon(far, lo, hi)) == 0  # the far face lies outside the workspace
    cut = draw.clip_polygon(corners[:3], lo, hi)  # a side: its apex is inside
    assert len(cut) >= 3 and any(np.allclose(apex, q) for q in cut)
    assert (cut >= lo - 1e-9).all() and (cut <= hi + 1e-9).all()
    assert draw.clip_segment([5, 5, 5], [6, 6, 6], lo, hi) is None


def test_record_episode_follows_the_world(world, episode):
    assert episode.steps == 3 and episode.poses.shape == (4, 4) and episode.covered.shape == (4, 32)
    assert episode.poses[0].tolist() == [80, 5, 2, 0]
    assert not episode.covered[0].any() and (episode.covered[1:] >= episode.covered[:-1]).all()
    np.testing.assert_array_equal(np.diff(episode.covered.sum(1)), episode.new)
    first = episode.first_seen
    assert ((first > 0) == episode.covered[-1]).all()
    with pytest.raises(ValueError, match="exactly one"):
        render3d.record_episode(world)


@pytest.mark.slow
def test_episode_and_scene_pngs(world, episode, tmp_path):
    path = render3d.save_figure(render3d.episode_figure(world, episode, title="test", size_px=300), tmp_path / "e.png")
    assert path.stat().st_size > 1000 and Image.open(path).size == (300, 300)
    fig = render3d.scene_figure(
        world.scenes[0], CONFIG, covered=episode.covered[-1], pose=episode.poses[0], size_px=200
    )
    path = render3d.save_figure(fig, tmp_path / "s.png")
    assert Image.open(path).size == (200, 200)
    with pytest.raises(ValueError, match="frustums"):
        render3d.episode_figure(world, episode, frustums="some")


@pytest.mark.slow
def test_gif_has_one_frame_per_step(world, episode, tmp_path):
    n = render3d.save_gif(world, episode, tmp_path / "e.gif", size_px=160)
    image = Image.open(tmp_path / "e.gif")
    assert n == 4 and image.n_frames == 4 and image.size == (160, 160)
    assert (tmp_path / "e.gif").stat().st_size > 1000


@pytest.mark.slow
def test_family_pictures(tmp_path):
    paths = render3d.save_family_pictures(tmp_path, families=["house", "block"], config=CONFIG, size_px=150)
    assert [p.name for p in paths] == ["family3d_house.png", "family3d_block.png"]
    assert all(Image.open(p).size == (150, 150) and p.stat().st_size > 500 for p in paths)
    fig = render3d.families_figure(families=["house", "arch", "block"], columns=2, panel_px=100, config=CONFIG)
    assert len(fig.axes) == 3 and tuple(fig.get_size_inches() * fig.dpi) == (200, 200)
