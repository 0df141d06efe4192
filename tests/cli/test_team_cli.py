"""``deepcov evaluate`` and ``deepcov render`` with team cases (team.md §5)."""

from __future__ import annotations

import json

import pytest
from cli_run import one_line_error, run_cli, run_json


def _cases(tmp_path, entries):
    path = tmp_path / "team.json"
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
