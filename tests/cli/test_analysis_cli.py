"""``deepcov configs``, ``stats``, ``families`` and ``cases``: end to end on the shipped checkpoints and a few cases.

Each command's numbers are checked against another command that computes them its own way
(``deepcov compare`` for ``stats``, ``deepcov evaluate`` for ``families``, ``draw_cases`` for ``cases``);
``deepcov curve`` is in tests/experiments/test_curve.py.
"""

from __future__ import annotations

import json

import pytest
from cli_run import one_line_error, run_cli, run_json

from deepcov.eval.scoring import evaluation_world
from deepcov.runs import shipped
from deepcov.sim.cases import draw_cases, parse_cases, read_cases
from deepcov.sim.config import WorldConfig
from deepcov.sim.objects import FAMILIES

ROW_NUMBERS = ("success_rate", "mean_steps", "ratio_to_optimal", "collisions")


def first_cases(tmp_path, name: str, n: int):
    """The first n cases of a shipped cases file, as a file of their own."""
    path = tmp_path / f"{name.replace('/', '_')}_{n}.json"
    path.write_text(json.dumps(json.loads(shipped.resolve_cases(name).read_text())[:n]))
    return path


# ------------------------------------------------------------------------------ configs
def test_configs_lists_every_shipped_config_checkpoint_and_cases_file(capsys):
    inv = run_json(capsys, ["configs"])
    assert [c["name"] for c in inv["configs"]] == shipped.config_names()
    described = {c["name"]: c for c in inv["configs"]}
    assert described["paper_single"]["description"].startswith("The paper's single-object run")
    assert described["dqn_objects"]["description"] == "DQN on a mix of shape families"  # to the header's colon
    assert described["paper_single"]["makes"].startswith("deepcov/checkpoints/tabular_single.pt")  # "# Makes: ..."
    checkpoints = {c["name"]: c for c in inv["checkpoints"]}
    assert sorted(checkpoints) == shipped.checkpoint_names()
    assert checkpoints["dqn"]["learner"] == "dqn" and checkpoints["tabular_single"]["learner"] == "tabular"
    assert checkpoints["dqn"]["size_bytes"] == shipped.checkpoint("dqn").stat().st_size
    assert checkpoints["dqn_points"]["frames"] == 2_720_000 and checkpoints["tabular_single"]["episodes"] == 5000
    cases = {c["name"]: c for c in inv["cases"]}
    assert cases["heldout"] == {"name": "heldout", "cases": 256, "objects": "bell"}
    assert cases["families/star"] == {"name": "families/star", "cases": 100, "objects": "points"}
    assert {f"families/{f}" for f in FAMILIES} <= set(cases) and "objects/step" not in cases  # an object, not cases
    code, out, _ = run_cli(capsys, ["configs"])
    assert code == 0 and "paper_random" in out and "dqn_objects" in out and "families/bell" in out


# ------------------------------------------------------------------------------ stats
@pytest.mark.slow
def test_stats_of_one_checkpoint_twice_is_its_compare_row_with_a_zero_width_interval(capsys, tmp_path):
    cases = str(first_cases(tmp_path, "heldout", 4))
    compared = run_json(capsys, ["compare", "--cases", cases, "--dqn", "dqn_plain"])["rows"]
    mine = next(r for r in compared if r["learner"] == "dqn")
    out = run_json(capsys, ["stats", "dqn_plain", "dqn_plain", "--cases", cases])
    assert out["cases"] == 4 and len(out["rows"]) == 2
    for r in out["rows"]:
        assert {k: r[k] for k in ROW_NUMBERS} == {k: mine[k] for k in ROW_NUMBERS}
        assert r["learner"] == "dqn" and r["checkpoint"] == mine["checkpoint"]
    assert mine["ratio_to_optimal"] is not None
    for key in ("success_rate", "ratio_to_optimal"):
        agg = out["aggregate"][key]
        assert agg["mean"] == pytest.approx(mine[key]) and agg["ci"] == pytest.approx([mine[key], mine[key]])


@pytest.mark.slow
def test_stats_over_two_checkpoints_in_the_order_given(capsys, tmp_path):
    cases = str(first_cases(tmp_path, "heldout", 4))
    out = run_json(capsys, ["stats", "dqn_points", "dqn_plain", "--cases", cases])
    assert [r["checkpoint"] for r in out["rows"]] == ["dqn_points", "dqn_plain"]  # as named on the command line
    ratios = [r["ratio_to_optimal"] for r in out["rows"]]
    agg = out["aggregate"]["ratio_to_optimal"]
    assert agg["mean"] == pytest.approx(sum(ratios) / 2)
    assert agg["ci"][0] == pytest.approx(min(ratios)) and agg["ci"][1] == pytest.approx(max(ratios))  # 2 runs
    code, text, _ = run_cli(capsys, ["stats", "dqn_points", "dqn_plain", "--cases", cases])
    assert code == 0 and "ratio_to_optimal over 2 checkpoints: " in text and text.startswith("4 cases")


def test_stats_errors_are_one_line(capsys, tmp_path):
    one_line_error(capsys, ["stats", str(tmp_path / "missing.pt")], "missing.pt does not exist")
    one_line_error(capsys, ["stats", "dqn", "--cases", str(tmp_path / "none.json")], "none.json does not exist")


# ------------------------------------------------------------------------------ families
@pytest.mark.slow
def test_families_rows_are_what_evaluate_gives_on_each_familys_cases(capsys, tmp_path):
    out = run_json(capsys, ["families", "dqn_objects", "--families", "star", "bell", "--limit", "3"])
    assert out["checkpoints"] == ["dqn_objects"]
    assert [f["family"] for f in out["families"]] == ["star", "bell"]
    for f in out["families"]:
        ev = run_json(
            capsys,
            [
                "evaluate",
                "--checkpoint",
                "dqn_objects",
                "--cases",
                str(first_cases(tmp_path, f"families/{f['family']}", 3)),
            ],
        )
        assert f["cases"] == 3
        assert f["optimal_mean_steps"] == pytest.approx(ev["summary"]["mean_optimal_steps"])
        (r,) = f["rows"]
        assert r["learner"] == "dqn" and r["checkpoint"] == "dqn_objects"
        assert {k: r[k] for k in ROW_NUMBERS} == pytest.approx({k: ev["summary"][k] for k in ROW_NUMBERS})
    code, text, _ = run_cli(capsys, ["families", "dqn_objects", "--families", "box", "--limit", "2"])
    lines = text.splitlines()
    assert code == 0 and lines[0].startswith("| family | cases | optimum | dqn_objects: success |")
    assert lines[2].startswith("| box | 2 | ")


def test_families_errors_are_one_line(capsys, tmp_path):
    one_line_error(capsys, ["families", "dqn", "--families", "bell", "teapot"], "unknown family 'teapot'")
    one_line_error(capsys, ["families", str(tmp_path / "gone.pt"), "--families", "bell"], "gone.pt does not exist")
    one_line_error(capsys, ["families", "dqn", "--limit", "0"], "--limit 0")


# ------------------------------------------------------------------------------ cases
def test_cases_writes_the_draw_of_the_held_out_rule(capsys, tmp_path):
    path = tmp_path / "five.json"
    code, out, err = run_cli(capsys, ["cases", "--shapes", "5", "--seed", "3", "--out", str(path)])
    assert code == 0, err
    assert out.strip() == f"wrote {path}: 5 cases (seed 3)"
    cases = read_cases(path, evaluation_world(WorldConfig()))  # every case valid and coverable
    drawn = draw_cases(WorldConfig(), 5, 3)
    assert len(cases) == 5 and bool(cases.coverable.all())
    assert cases.objects.equal(drawn.objects) and cases.start_cells.equal(drawn.start_cells)


def test_cases_per_family_remakes_the_shipped_family_files(capsys, tmp_path):
    out = run_json(
        capsys, ["cases", "--families", "star", "box", "--seed", "2024", "--out", str(tmp_path), "world.dtype=float64"]
    )
    assert [f["family"] for f in out["files"]] == ["star", "box"] and all(f["cases"] == 100 for f in out["files"])
    for name in ("star", "box"):  # drawn as the shipped ones were: 100 cases, seed 2024, float64
        assert (tmp_path / f"{name}.json").read_text() == shipped.resolve_cases(f"families/{name}").read_text()
    assert all(0 <= f["uncoverable_share"] <= 1 and f["free_cells"] > 50 for f in out["files"])
    small = run_json(
        capsys, ["cases", "--families", "bell", "--shapes", "2", "--seed", "1", "--out", str(tmp_path / "s")]
    )
    objects, cells = parse_cases(small["files"][0]["path"])
    drawn = draw_cases(WorldConfig(), 2, 1)  # bells alone is the default world
    assert objects.equal(drawn.objects) and cells.equal(drawn.start_cells)


def test_cases_errors_are_one_line(capsys, tmp_path):
    out = str(tmp_path / "x.json")
    one_line_error(capsys, ["cases", "--seed", "1", "--out", out], "give --shapes N")
    one_line_error(capsys, ["cases", "--shapes", "0", "--seed", "1", "--out", out], "--shapes 0")
    one_line_error(capsys, ["cases", "--families", "teapot", "--seed", "1", "--out", out], "unknown family 'teapot'")
    one_line_error(capsys, ["cases", "--shapes", "2", "--seed", "1", "--out", out, "seed=3"], "only world.KEY=VALUE")
    one_line_error(capsys, ["cases", "--shapes", "2", "--seed", "1", "--out", out, "world.grid=1"], "grid")
    one_line_error(capsys, ["cases", "--shapes", "2", "--out", out], "--seed")
