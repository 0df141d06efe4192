"""``deepcov bench --world 3d`` (deepcov/experiments/bench3d.py): its pieces on small inputs, its table, and
the options it refuses. The full benchmark takes a minute or two and is run by hand."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from deepcov.cli import main
from deepcov.experiments import bench3d
from deepcov.sim3d import embree, scene
from deepcov.sim3d.config import World3DConfig
from deepcov.sim3d.mesh import check_mesh
from deepcov.sim3d.world import World3D

pytest.importorskip("manifold3d")


def test_the_table_mesh_is_a_new_closed_2016_triangle_torus_per_seed():
    a, b = bench3d.torus_mesh(1), bench3d.torus_mesh(2)
    assert len(a.faces) == 2016 and a.closed
    assert a.vertices[:, 2].min() == pytest.approx(0.0, abs=1e-9)
    assert not np.allclose(a.vertices, b.vertices)


def test_embree_answers_segments_like_the_tracer_on_a_wall():
    pytest.importorskip("embreex")
    wall = np.array([[(0, -1, 0), (0, -1, 2), (0, 1, 2)], [(0, -1, 0), (0, 1, 2), (0, 1, 0)]], dtype=float)
    starts = np.array([(-1, 0, 1), (-1, 0, 1), (-1, 1.5, 1)], dtype=float)
    ends = np.array([(1, 0, 0.8), (-0.2, 0, 1), (1, 1.5, 1)], dtype=float)
    assert embree.embree_segments_blocked(wall, starts, ends).tolist() == [True, False, False]
    segments = bench3d.table_segments(bench3d.torus_mesh(0), World3DConfig(), 3, 0)
    assert segments[0].shape == segments[1].shape == (3 * 500, 3)


def test_world_steps_per_second_with_and_without_resets():
    cube = [(x, y, z) for z in (0.0, 1.0) for y in (-0.5, 0.5) for x in (-0.5, 0.5)]
    faces = [(0, 2, 1), (1, 2, 3), (4, 5, 6), (5, 7, 6), (0, 1, 5), (0, 5, 4)]
    faces += [(2, 6, 7), (2, 7, 3), (0, 4, 6), (0, 6, 2), (1, 3, 7), (1, 7, 5)]
    config = World3DConfig(n_points=16, max_steps=3)  # episodes end every few steps: resets are exercised
    world = World3D(config, [scene.make_scene(check_mesh(cube, faces, config), config)], seed=0)
    for resets in (True, False):
        assert bench3d.world_steps_per_second(world, 8, 5, 1, seed=0, resets=resets) > 0


def test_the_table_says_whether_each_goal_is_met():
    spread = {"median": 1.0, "min": 0.9, "max": 1.1, "runs": [0.9, 1.0, 1.1]}
    row = {"mesh": "ring:0", "triangles": 1024, "segments": 32000, "deepcov_cpu_rays_per_s": 8e4}
    row.update(deepcov_cpu_pairs_per_s=8e7, deepcov_cpu_seconds=spread, embree_rays_per_s=2e6)
    row.update(embree_seconds=spread, disagreements=1, blocked_fraction=0.1)
    report = {
        "tracer": [row],
        "table": {"triangles": 2016, "points": 256, "poses": 32000, "seconds": {**spread, "median": 1.4}},
        "env_steps_per_s": {"4096": 9e5},
        "step_only_env_steps_per_s": {"4096": 1.2e6},
        "steps_spread": {"with_resets": {"4096": {**spread, "median": 9e5}}, "step_only": {"4096": spread}},
        "library": {"scenes": 7},
        "steps_goal": 1_000_000,
        "device": "cpu",
        "threads": 2,
        "torch": torch.__version__,
        "repeats": 3,
    }
    report["table"].update(parts_seconds={"free_cells": 0.3, "visibility_table": 1.0}, goal_seconds=5.0)
    text = bench3d.format_table3d(report)
    assert "ring:0" in text and "80,000" in text and "2,000,000" in text and "0.04" in text
    assert "1.40 s" in text and "meets the goal of 5 s" in text
    assert "900,000 steps/s" in text and "misses the goal of 1,000,000" in text and "step alone 1,200,000" in text


@pytest.mark.parametrize("flag", ["--fixed", "--compile"])
def test_options_of_the_2d_bench_are_refused_in_3d(capsys, flag):
    assert main(["bench", "--world", "3d", flag]) == 2
    err = capsys.readouterr().err
    assert f"{flag} is an option of --world 2d only" in err and err.count("\n") == 1
