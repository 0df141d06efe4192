"""The 3D commands: inspect --mesh, evaluate --policy, compare and render on 3D cases files."""

from __future__ import annotations

import math

import pytest
import trimesh
from cli_run import one_line_error, run_cli, run_json
from tiny import tiny_3d

from deepcov.sim3d.cases import Case3D, write_cases

pytestmark = pytest.mark.xdist_group("test_world3d_cli")


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    where = tmp_path_factory.mktemp("world3d")
    # a 1 m cube on the ground at the origin, and a 1 m wall in front of it (x = -1.3 .. -1.2)
    cube = trimesh.creation.box(extents=(1, 1, 1))
    cube.apply_translation([0, 0, 0.5])
    cube.export(where / "cube.stl")
    wall = trimesh.creation.box(extents=(0.1, 2.0, 2.0))
    wall.apply_translation([-1.25, 0, 1.0])
    trimesh.util.concatenate([cube, wall]).export(where / "walled.stl")
    cases = [Case3D(family="house", seed=1), Case3D(family="tower", seed=2), Case3D(mesh="cube.stl", seed=3)]
    write_cases(cases, where / "cases.json", tiny_3d())
    return where


def test_inspect_a_mesh_reports_the_workspace_targets_and_one_pose(capsys, files):
    out = run_json(
        capsys,
        ["inspect", "--mesh", str(files / "cube.stl"), "--points", "64", "--pose", "-2", "0", "0.5", "0", "0", "0"],
    )
    assert out["workspace"] == [[-2.5, -2.5, 0.0], [2.5, 2.5, 2.5]]
    assert len(out["points"]) == len(out["normals"]) == len(out["in_view"]) == len(out["visible"]) == 64
    assert out["camera"] == [-2.0, 0.0, 0.5]
    # looking along +x from x = -2 at the cube's face x = -0.5: every point on that face is in view and visible,
    # no point of another face is (facing away, or beyond the 80 degree frustum's reach)
    for p, n, seen, vis in zip(out["points"], out["normals"], out["in_view"], out["visible"], strict=True):
        on_face = math.isclose(p[0], -0.5, abs_tol=1e-6) and n[0] < -0.99
        assert vis == seen
        if not on_face:
            assert not seen
    assert any(out["visible"])


def test_a_wall_hides_the_cube_face_behind_it(capsys, files):
    out = run_json(
        capsys,
        ["inspect", "--mesh", str(files / "walled.stl"), "--points", "256", "--pose", "-2", "0", "0.5", "0", "0", "0"],
    )
    face = [
        i
        for i, (p, n) in enumerate(zip(out["points"], out["normals"], strict=True))
        if math.isclose(p[0], -0.5, abs_tol=1e-6) and n[0] < -0.99
    ]
    assert face  # the cube's face toward the camera, behind the wall
    assert all(out["in_view"][i] and not out["visible"][i] for i in face)
    assert any(out["visible"])  # the wall's own face toward the camera is seen


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["inspect", "--mesh", "nowhere.stl"], "no such mesh file"),
        (["inspect", "--mesh", "{cube}", "--points", "x"], "number of targets"),
        (["inspect", "--mesh", "{cube}", "--pose", "0", "0", "1", "0", "0", "7"], "ZOOM"),
        (
            ["inspect", "--a", "8", "--b", "8", "--c", "2", "--pose", "0", "0", "1", "0", "0", "0"],
            "--pose does not apply to 2D cases (it goes with --mesh)",
        ),
        (["evaluate", "--policy", "greedy", "--cases", "heldout"], "3D cases file or the greedy team"),
        (["render", "--policy", "greedy", "--out", "x.png"], "--cases"),
    ],
)
def test_bad_3d_requests_end_in_one_line(capsys, files, argv, match):
    one_line_error(capsys, [a.replace("{cube}", str(files / "cube.stl")) for a in argv], match)


@pytest.mark.slow
def test_evaluate_and_compare_score_the_planners_on_3d_cases(capsys, files, tmp_path):
    cases = str(files / "cases.json")
    out = run_json(capsys, ["evaluate", "--policy", "cover-then-tour", "--cases", cases])
    assert len(out["results"]) == 3
    for r in out["results"]:
        assert r["success"] and r["fraction_covered"] == 1.0 and 0 < r["bound"] <= r["steps"]
    rows = {r["policy"]: r for r in run_json(capsys, ["compare", "--cases", cases, "--exact"])["rows"]}
    assert set(rows) == {"greedy", "cover-then-tour", "random", "optimal", "bound"}
    assert rows["cover-then-tour"]["ratio_to_best_planner"] == 1.0  # never worse than greedy, case by case
    assert rows["optimal"]["mean_steps"] <= rows["cover-then-tour"]["mean_steps"]
    assert rows["bound"]["mean_steps"] <= rows["optimal"]["mean_steps"]
    for key in ("success_rate", "mean_fraction_covered", "mean_steps", "ratio_to_bound", "seconds_per_case"):
        assert key in rows["greedy"]
    code, _, err = run_cli(
        capsys, ["render", "--policy", "greedy", "--cases", cases, "--case", "1", "--out", str(tmp_path / "e.gif")]
    )
    assert code == 0, err
    assert (tmp_path / "e.gif").stat().st_size > 1000


def test_3d_search_is_refused_for_a_planner_and_for_mirror(capsys, files):
    cases = str(files / "cases.json")
    one_line_error(capsys, ["evaluate", "--policy", "greedy", "--cases", cases, "--search", "beam:2"], "Q-values")
    one_line_error(capsys, ["compare", "--cases", cases, "--search", "beam:2"], "--checkpoint")


@pytest.mark.slow
def test_3d_search_plans_with_the_3d_dqn(capsys, tmp_path):
    """``--search`` on the shipped 3D DQN over a few held-out meshes: beam:1 is the DQN's greedy policy; beam:2
    succeeds where it does, never returns less (more steps only with fewer collisions), and reports its planning
    time; compare and render take it too."""
    import json

    from deepcov.runs import shipped

    few = tmp_path / "few.json"
    few.write_text(json.dumps(json.loads(shipped.resolve_cases("world3d/heldout").read_text())[:3]))
    base = ["evaluate", "--checkpoint", "dqn3d", "--cases", str(few)]
    plain = run_json(capsys, base)
    one = run_json(capsys, [*base, "--search", "beam:1"])
    beam = run_json(capsys, [*base, "--search", "beam:2"])
    assert [r["steps"] for r in one["results"]] == [r["steps"] for r in plain["results"]]
    assert beam["summary"]["search"] == "beam:2" and beam["summary"]["ms_per_decision"] > 0
    for p, b in zip(plain["results"], beam["results"], strict=True):
        assert b["success"] >= p["success"]
        if p["success"] and b["collisions"] >= p["collisions"]:
            assert b["steps"] <= p["steps"]
    rows = run_json(capsys, ["compare", "--cases", str(few), "--checkpoint", "dqn3d", "--search", "beam:2"])["rows"]
    searched = next(r for r in rows if r["policy"] == "dqn3d + search beam:2")
    assert searched["search"] == "beam:2" and searched["mean_steps"] == pytest.approx(beam["summary"]["mean_steps"])
    out = tmp_path / "searched.png"
    code, _, err = run_cli(
        capsys, ["render", "--checkpoint", "dqn3d", "--search", "beam:2", "--cases", str(few), "--out", str(out)]
    )
    assert code == 0, err
    assert out.stat().st_size > 1000
