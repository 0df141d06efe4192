"""``deepcov plan``: a mesh file of one's own in, a plan in the file's frame and units out, replayed
independently (the camera model and the tracer, not the world's tables) to see every target it claims."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import torch
from cli_run import one_line_error, run_cli

trimesh = pytest.importorskip("trimesh")

from deepcov.sim3d import camera, tracer  # noqa: E402
from deepcov.sim3d.config import World3DConfig  # noqa: E402
from deepcov.sim3d.frame import MeshFrame, make_frame, read_user_mesh  # noqa: E402
from deepcov.sim3d.mesh import MeshError  # noqa: E402
from deepcov.sim3d.scene import SURFACE_OFFSET  # noqa: E402

pytestmark = pytest.mark.xdist_group("plan")


def _box_file(path, extents, centre, extra_faces=()):
    """A closed box (file units) as OBJ, with ``extra_faces`` (corner index triples) appended."""
    box = trimesh.creation.box(extents=extents)
    faces = np.concatenate([box.faces, np.asarray(extra_faces, dtype=np.int64).reshape(-1, 3)])
    trimesh.Trimesh(box.vertices + np.asarray(centre), faces, process=False).export(path)
    return str(path)


def test_frame_round_trip_and_the_y_up_rotation():
    frame = MeshFrame("mm", "y", 0.002, (1.0, -2.0, 0.5))
    points = np.array([[3.0, 4.0, 5.0], [-1.0, 0.0, 2.0]])
    assert np.allclose(frame.from_world(frame.to_world(points)), points)
    # y up: the file's +y is the world's +z, and the world's +x is the file's +x
    up = frame.to_world([[0.0, 1.0, 0.0]]) - frame.to_world([[0.0, 0.0, 0.0]])
    assert np.allclose(up / 0.002, [[0.0, 0.0, 1.0]])
    assert np.allclose(frame.direction_from_world([[1.0, 0.0, 0.0]]), [[1.0, 0.0, 0.0]])
    assert np.allclose(frame.direction_from_world([[0.0, 0.0, 1.0]]), [[0.0, 1.0, 0.0]])
    assert frame.length_from_world(frame.length_to_world(7.0)) == pytest.approx(7.0)


def test_fit_centres_grounds_and_scales_like_the_families():
    config = World3DConfig()
    # a 40 m x 10 m x 20 m building (z up) standing 1 km from the origin
    vertices = np.array([[1000.0, 500.0, 3.0], [1040.0, 510.0, 23.0]])
    frame = make_frame(vertices, "m", "z", True, config)
    lo, hi = frame.to_world(vertices)
    assert lo[2] == pytest.approx(0.0) and (lo[:2] + hi[:2]) == pytest.approx([0.0, 0.0])
    # limited by its width: 20 m half-extent -> half of the 2.5 m half width
    assert frame.scale == pytest.approx(0.5 * 2.5 / 20.0)
    tall = make_frame(np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 100.0]]), "m", "z", True, config)
    assert tall.scale == pytest.approx(0.7 * 2.5 / 100.0)


def test_degenerate_and_repeated_faces_are_dropped_and_counted(tmp_path):
    # face 0 again (its corners in another order), and a face with two equal corners
    a, b, c = trimesh.creation.box().faces[0]
    path = _box_file(tmp_path / "box.obj", (1.0, 1.0, 1.0), (0.0, 0.0, 0.5), [[b, c, a], [a, a, b]])
    mesh, frame, report = read_user_mesh(path, World3DConfig())
    assert (report.triangles, report.degenerate_dropped, report.duplicates_dropped) == (12, 1, 1)
    assert report.shells == 1 and report.closed and mesh.closed
    assert frame.scale == 1.0 and frame.offset == (0.0, 0.0, 0.0)
    with pytest.raises(MeshError, match=r"does not fit the workspace.*--fit scales and places it"):
        read_user_mesh(_box_file(tmp_path / "far.obj", (1.0, 1.0, 1.0), (9.0, 0.0, 0.5)), World3DConfig())


def _replay(plan: dict, path: str, units: str, up: str) -> set[int]:
    """The targets each step's pose sees, computed from the plan file alone and the mesh (camera model and
    tracer); asserts each step's new targets are among them; returns every target seen."""
    config = World3DConfig(n_points=len(plan["targets"]))
    mesh, frame, _ = read_user_mesh(path, config, units, up, fit=True)
    points = torch.tensor(frame.to_world(plan["targets"]), dtype=torch.float32)
    normals = torch.tensor(frame.direction_to_world(plan["normals"]), dtype=torch.float32)
    triangles = torch.as_tensor(mesh.triangles, dtype=torch.float32)
    seen: set[int] = set()
    for step in plan["steps"]:
        cam = torch.tensor(frame.to_world([step["position"]]), dtype=torch.float32)
        frames = camera.orientation_frames(config, [step["pan_deg"]], [step["tilt_deg"]])
        view = camera.in_view(cam, frames, points, normals, config.max_incidence_deg)[0, step["zoom"]]
        starts = points + SURFACE_OFFSET * normals
        visible = view & ~tracer.segments_blocked(starts, cam.expand_as(starts), triangles)
        claimed = set(step["new_targets"])
        assert claimed <= set(visible.nonzero().squeeze(1).tolist()), step
        assert not claimed & seen  # first seen there
        seen |= claimed
    return seen


def test_a_plan_in_the_files_frame_sees_every_target_it_claims(tmp_path, capsys):
    # a 4 m x 2 m x 1.5 m box in millimetres, y up, 10 m from the origin
    path = _box_file(tmp_path / "box.obj", (4000.0, 1500.0, 2000.0), (10_000.0, 750.0, -3000.0))
    out = tmp_path / "plan.json"
    argv = ["plan", "--mesh", path, "--units", "mm", "--up", "y", "--fit", "--points", "32", "--policy", "greedy"]
    code, text, err = run_cli(capsys, [*argv, "--out", str(out)])
    assert code == 0, err
    assert "steps of greedy, coverage 1.000" in text
    plan = json.loads(out.read_text())
    assert plan["units"] == "mm" and plan["up"] == "y" and plan["policy"] == "greedy" and plan["success"]
    assert plan["coverage"] == 1.0 and plan["unseeable"] == [] and plan["mesh"]["triangles"] == 12
    targets = np.array(plan["targets"])
    # the targets lie on the box's faces, in millimetres, in the file's frame
    lo, hi = np.array([8000.0, 0.0, -4000.0]), np.array([12000.0, 1500.0, -2000.0])
    assert ((targets > lo - 1) & (targets < hi + 1)).all()
    assert (np.minimum(abs(targets - lo), abs(targets - hi)).min(axis=1) < 1).all()
    positions = np.array([s["position"] for s in plan["steps"]])
    assert (positions[:, 1] > 0).all()  # above the ground, which is the file's y = 0
    assert plan["world"]["cell"] == pytest.approx(2000.0 / 1.25 * 0.5)  # half-extent 2 000 mm fitted to 1.25 m
    assert plan["steps"][0]["range"] == pytest.approx(2.5 / 0.5 * plan["world"]["cell"])
    for s in plan["steps"]:
        assert np.linalg.norm(s["direction"]) == pytest.approx(1.0)
    steps = np.diff(positions, axis=0)
    assert plan["path_length"] == pytest.approx(np.linalg.norm(steps, axis=1).sum())
    assert _replay(plan, path, "mm", "y") == set(range(32))
    # the CSV: the same steps, one row each
    csv_out = tmp_path / "plan.csv"
    assert run_cli(capsys, [*argv, "--out", str(csv_out)])[0] == 0
    rows = list(csv.DictReader(csv_out.open()))
    assert len(rows) == len(plan["steps"])
    assert [float(rows[-1][k]) for k in "xyz"] == pytest.approx(plan["steps"][-1]["position"])
    assert rows[0]["new_targets"].split() == [str(i) for i in plan["steps"][0]["new_targets"]]


@pytest.mark.slow
def test_cover_then_tour_and_the_learned_planner_on_a_fitted_mesh(tmp_path, capsys):
    path = _box_file(tmp_path / "box.stl", (30.0, 12.0, 9.0), (-200.0, 40.0, 4.5))
    plans = {}
    for name, args in {
        "cover-then-tour": ["--policy", "cover-then-tour"],
        "dqn3d + search beam:2": ["--checkpoint", "dqn3d", "--search", "beam:2"],
    }.items():
        out = tmp_path / f"{len(plans)}.json"
        code, _, err = run_cli(capsys, ["plan", "--mesh", path, "--fit", *args, "--out", str(out)])
        assert code == 0, err
        plans[name] = json.loads(out.read_text())
        assert plans[name]["policy"] == name and plans[name]["coverage"] == 1.0
        assert _replay(plans[name], path, "m", "z") == set(range(128))


@pytest.mark.parametrize(
    "extra, words",
    [
        (["--policy", "greedy", "--checkpoint", "dqn3d"], "name a planner with --policy"),
        (["--policy", "greedy", "--search", "beam:2"], "--search: searches a learned policy"),
        (["--policy", "greedy", "--out", "plan.txt"], "a .json or .csv file"),
        (["--policy", "greedy", "--cell", "-1"], "--cell -1: a positive length"),
        (["--policy", "greedy", "--cell", "0.01"], "at most 100000"),
        (["--policy", "greedy", "--start", "0", "0", "0.5"], "collides with the mesh"),
        (["--policy", "greedy", "--start", "90", "0", "0.5"], "outside the workspace"),
        (["--checkpoint", "dqn3d", "--cell", "0.25"], "another 3D lattice"),
    ],
)
def test_what_plan_cannot_do_is_refused_in_one_line(tmp_path, capsys, extra, words):
    path = _box_file(tmp_path / "box.obj", (1.0, 1.0, 1.0), (0.0, 0.0, 0.5))
    out = [] if "--out" in extra else ["--out", str(tmp_path / "p.json")]
    one_line_error(capsys, ["plan", "--mesh", path, "--points", "16", *extra, *out], words)
    assert not (tmp_path / "p.json").exists()


@pytest.mark.parametrize("suffix", [".glb", ".stl", ".ply"])
def test_glb_stl_and_ply_plan_like_obj(tmp_path, capsys, suffix):
    box = trimesh.creation.box(extents=(1.0, 1.0, 1.0)).apply_translation((0.0, 0.0, 0.5))
    plans = []
    for name in ("box.obj", f"box{suffix}"):
        box.export(tmp_path / name)
        out = tmp_path / f"{name}.json"
        argv = ["plan", "--mesh", str(tmp_path / name), "--points", "16", "--policy", "greedy", "--out", str(out)]
        assert run_cli(capsys, argv)[0] == 0
        plans.append(json.loads(out.read_text()))
    assert plans[0]["mesh"]["triangles"] == plans[1]["mesh"]["triangles"] == 12
    assert [s["position"] for s in plans[0]["steps"]] == [s["position"] for s in plans[1]["steps"]]
