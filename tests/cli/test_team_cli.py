"""``deepcov evaluate`` and ``deepcov render`` with team cases (team.md §5)."""

from __future__ import annotations

import json

import pytest
from cli_run import one_line_error, run_cli, run_json


def _cases(tmp_path, entries, name="team.json"):
    path = tmp_path / name
    path.write_text(json.dumps(entries))
    return str(path)


def test_evaluate_team_greedy_reports_the_joint_optimum(capsys, tmp_path):
    path = _cases(tmp_path, [{"a": 8, "b": 8, "c": 2, "start_cells": [0, 9]}])
    out = run_json(capsys, ["evaluate", "--policy", "greedy", "--cases", path])
    (result,) = out["results"]
    assert result["optimal_steps"] == 3 and result["success"] and result["steps"] >= 3
    assert out["summary"]["agents"] == 2


def test_evaluate_team_refuses_bad_starts_and_a_single_agent_checkpoint(capsys, tmp_path):
    same = _cases(tmp_path, [{"a": 8, "b": 8, "c": 2, "start_cells": [0, 0]}])
    one_line_error(capsys, ["evaluate", "--policy", "greedy", "--cases", same], "same cell")
    ok = _cases(tmp_path, [{"a": 8, "b": 8, "c": 2, "start_cells": [0, 9]}])
    one_line_error(capsys, ["evaluate", "--checkpoint", "dqn", "--cases", ok], "needs a team learner's checkpoint")


@pytest.mark.slow
def test_render_team_png_and_gif(capsys, tmp_path):
    for name in ("team.png", "team.gif"):
        out = tmp_path / name
        code, text, err = run_cli(
            capsys,
            ["render", "--greedy", "--a", "8", "--b", "8", "--c", "2", "--start-cells", "0", "9", "--out", str(out)],
        )
        assert code == 0, err
        assert out.stat().st_size > 1000


def test_team_search_needs_a_team_checkpoint_and_refuses_mirror(capsys, tmp_path):
    ok = _cases(tmp_path, [{"a": 8, "b": 8, "c": 2, "start_cells": [0, 9]}])
    one_line_error(capsys, ["evaluate", "--policy", "greedy", "--cases", ok, "--search", "beam:2"], "--search beam:2")
    three = _cases(tmp_path, [{"a": 8, "b": 8, "c": 2, "start_cells": [0, 9, 20]}], "three.json")
    one_line_error(capsys, ["compare", "--cases", three, "--search", "beam:2"], "no team checkpoint of 3 agents")
    err = one_line_error(capsys, ["evaluate", "--checkpoint", "team2", "--cases", ok, "--search", "beam:2,mirror"])
    assert "--search beam:2,mirror" in err and "2D" in err


@pytest.mark.slow
def test_team_search_plans_for_the_team_and_never_does_worse(capsys, tmp_path):
    """``--search`` on the shipped team of two, on the first 48 held-out team cases: beam:1 is the team's greedy
    policy exactly; beam:3 succeeds where it does, scores at least its return (never more steps unless fewer
    collisions), and reports its planning time."""
    from deepcov.runs import shipped

    first = json.loads(shipped.resolve_cases("team_heldout2").read_text())[:48]
    (tmp_path / "team.json").write_text(json.dumps(first))
    cases = ["--cases", str(tmp_path / "team.json")]
    plain = run_json(capsys, ["evaluate", "--checkpoint", "team2", *cases])
    one = run_json(capsys, ["evaluate", "--checkpoint", "team2", *cases, "--search", "beam:1"])
    beam = run_json(capsys, ["evaluate", "--checkpoint", "team2", *cases, "--search", "beam:3"])
    assert [r["steps"] for r in one["results"]] == [r["steps"] for r in plain["results"]]
    assert beam["summary"]["search"] == "beam:3" and beam["summary"]["ms_per_decision"] > 0
    assert "search" not in plain["summary"]
    for p, b in zip(plain["results"], beam["results"], strict=True):
        assert b["success"] >= p["success"]
        if p["success"] and b["collisions"] >= p["collisions"]:  # a step costs w1, a collision w2: equal cover
            assert b["steps"] <= p["steps"]
    rows = run_json(capsys, ["compare", *cases, "--team", "team2", "--search", "beam:3"])["rows"]
    searched = next(r for r in rows if r["learner"].endswith("+ search beam:3"))
    assert searched["search"] == "beam:3" and searched["mean_steps"] == pytest.approx(beam["summary"]["mean_steps"])
