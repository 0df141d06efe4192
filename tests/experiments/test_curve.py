"""``deepcov curve``: every checkpoint of a run on held-out cases, when it first reaches a target, over runs.

A run directory is made of shipped checkpoints (``dqn_first`` then ``dqn`` as its periodic checkpoints,
their frames and wall times set by hand), so the curve's points can be checked against ``deepcov
evaluate`` on each file and the first checkpoint reaching a target is known in advance; one slow test
trains a tiny run (``deepcov train``'s own periodic checkpoints) and reads it the same way.
"""

from __future__ import annotations

import contextlib
import io
import json

import pytest
import torch
from cli_run import one_line_error, run_cli, run_json

from deepcov.cli import main
from deepcov.experiments import curve
from deepcov.experiments.training import run_training
from deepcov.learners import load_run_config
from deepcov.runs import shipped
from deepcov.runs.checkpoints import load_checkpoint

# one xdist worker runs this module, so its module-scoped fixtures are built once (--dist loadgroup)
pytestmark = pytest.mark.xdist_group("test_curve")

PNG = b"\x89PNG\r\n\x1a\n"
NUMBERS = ("success_rate", "mean_steps", "ratio_to_optimal", "collisions")


def make_run(root, steps: list[tuple[str, int, float]], final: str):
    """A run directory: periodic checkpoints (shipped name, frames, wall_s) and a final one."""
    (root / "checkpoints").mkdir(parents=True)
    for name, frames, wall_s in steps:
        data = load_checkpoint(shipped.checkpoint(name))
        data.update(frames=frames, wall_s=wall_s)
        torch.save(data, root / "checkpoints" / f"step_{frames:09d}.pt")
    torch.save(load_checkpoint(shipped.checkpoint(final)), root / "checkpoint.pt")
    return root


CASES = [0, 1, 2, 3, 4, 5, 6, 9, 20]  # held-out cases where dqn_first is worse than dqn, and neither always optimal


@pytest.fixture(scope="module")
def cases(tmp_path_factory):
    path = tmp_path_factory.mktemp("cases") / "heldout_9.json"
    every = json.loads(shipped.resolve_cases("heldout").read_text())
    path.write_text(json.dumps([every[i] for i in CASES]))
    return path


def evaluated(capsys, name: str, cases) -> dict:
    return run_json(capsys, ["evaluate", "--checkpoint", name, "--cases", str(cases)])["summary"]


@pytest.fixture(scope="module")
def summaries(cases):
    """``deepcov evaluate``'s summary of dqn_first and dqn on the cases (computed once)."""
    out = {}
    for name in ("dqn_first", "dqn"):
        buffer = io.StringIO()
        with contextlib.redirect_stdout(buffer):
            assert main(["evaluate", "--checkpoint", name, "--cases", str(cases), "--json"]) == 0
        out[name] = json.loads(buffer.getvalue())["summary"]
    return out


def expected_first(points: list[dict], ratio: float, min_success: float):
    """The first (frames, wall_s) meeting the target, scanning the points by hand."""
    for p in points:
        if p["success_rate"] >= min_success and p["ratio_to_optimal"] is not None and p["ratio_to_optimal"] <= ratio:
            return p["frames"], p["wall_s"]
    return None


@pytest.mark.slow
def test_curve_scores_every_checkpoint_and_finds_the_first_to_reach_each_target(capsys, tmp_path, cases, summaries):
    run = make_run(tmp_path / "run", [("dqn_first", 100, 10.0), ("dqn", 200, 20.0)], final="dqn")
    first, fast = summaries["dqn_first"], summaries["dqn"]
    assert first["success_rate"] == fast["success_rate"] == 1.0
    assert first["ratio_to_optimal"] > fast["ratio_to_optimal"] > 1.0  # what these cases were chosen for
    loose, tight = first["ratio_to_optimal"], fast["ratio_to_optimal"]
    argv = ["curve", str(run), "--cases", str(cases), "--targets", str(loose), str(tight), "1"]
    out = run_json(capsys, argv)
    assert out["cases"] == 9 and out["min_success"] == 0.99 and out["targets"] == [loose, tight, 1.0]
    (c,) = out["runs"]
    assert c["run"] == str(run) and [p["frames"] for p in c["points"]] == [100, 200]
    assert [p["checkpoint"] for p in c["points"]] == ["step_000000100.pt", "step_000000200.pt"]
    for p, summary, wall in zip(c["points"], (first, fast), (10.0, 20.0), strict=True):
        assert {k: p[k] for k in NUMBERS} == pytest.approx({k: summary[k] for k in NUMBERS})
        assert p["wall_s"] == wall and p["eval_s"] >= 0
    assert c["final"]["frames"] == load_checkpoint(shipped.checkpoint("dqn"))["frames"]
    assert c["final"]["ratio_to_optimal"] == pytest.approx(tight)
    reached = c["reached"]
    assert reached[format(loose, "g")] == {"checkpoint": "step_000000100.pt", "frames": 100, "wall_s": 10.0}
    assert reached[format(tight, "g")] == {"checkpoint": "step_000000200.pt", "frames": 200, "wall_s": 20.0}
    assert reached["1"] is None  # no checkpoint is optimal on all nine
    s = out["summary"]
    assert s[format(tight, "g")]["reached"] == 1 and s[format(tight, "g")]["runs"] == 1
    assert s[format(tight, "g")]["frames"] == {"mean": 200.0, "iqm": 200.0, "ci": [200.0, 200.0]}  # one run
    assert s["1"]["reached"] == 0 and s["1"]["frames"]["mean"] is None
    assert s["final_success_rate"]["mean"] == 1.0
    text = curve.format_report(out, [1.0])  # what the command prints without --json
    assert f"{run}: to 1x not reached; final " in text and "to 1x: reached by 0 of 1 runs" in text


@pytest.mark.slow
def test_curve_over_a_sweeps_trials_counts_a_run_that_never_reaches_apart(capsys, tmp_path, cases, summaries):
    sweep = tmp_path / "sweep"
    make_run(sweep / "trials" / "a", [("dqn_first", 100, 10.0), ("dqn", 300, 30.0)], final="dqn")
    make_run(sweep / "trials" / "b", [("dqn", 200, 25.0)], final="dqn")
    make_run(sweep / "trials" / "c", [("dqn_first", 400, 40.0)], final="dqn_first")
    (sweep / "trials" / "d").mkdir()  # a trial that failed before its first checkpoint: skipped, with a warning
    fast = summaries["dqn"]["ratio_to_optimal"]
    code, out, err = run_cli(capsys, ["curve", str(sweep), "--cases", str(cases), "--targets", str(fast), "--json"])
    assert code == 0, err
    assert "trial skipped" in err
    out = json.loads(out)
    assert [c["run"] for c in out["runs"]] == [str(sweep / "trials" / t) for t in "abc"]
    assert [c["reached"][format(fast, "g")] for c in out["runs"]] == [
        {"checkpoint": "step_000000300.pt", "frames": 300, "wall_s": 30.0},
        {"checkpoint": "step_000000200.pt", "frames": 200, "wall_s": 25.0},
        None,  # dqn_first alone never reaches dqn's ratio
    ]
    s = out["summary"][format(fast, "g")]
    assert s["reached"] == 2 and s["runs"] == 3  # the run that never reaches it is counted apart
    assert s["frames"]["mean"] == 250.0 and s["frames"]["ci"] == pytest.approx([200.0, 300.0])
    assert s["wall_s"]["mean"] == 27.5


@pytest.mark.slow
def test_curve_out_draws_the_figure_and_labels_name_the_runs(capsys, tmp_path, cases):
    run = make_run(tmp_path / "run", [("dqn", 100, 1.0)], final="dqn")
    png = tmp_path / "curve.png"
    code, text, err = run_cli(
        capsys, ["curve", str(run), "--cases", str(cases), "--out", str(png), "--labels", "fast", "--targets", "2"]
    )
    assert code == 0, err
    assert png.read_bytes().startswith(PNG)
    assert "\nfast: to 2x 100 frames, 1 s;" in text and f"wrote {png}" in text


@pytest.mark.slow
def test_curve_history_reads_the_checkpoints_validation_history(capsys, tmp_path):
    out = run_json(capsys, ["curve", "--history", "dqn_first", "dqn", "--targets", "1.15"])
    assert out["cases"] is None and [c["run"] for c in out["runs"]] == ["dqn_first", "dqn"]
    for c, name in zip(out["runs"], ("dqn_first", "dqn"), strict=True):
        history = load_checkpoint(shipped.checkpoint(name))["history"]
        assert [p["frames"] for p in c["points"]] == [h["frames"] for h in history]
        key = "ratio_to_optimal" if "ratio_to_optimal" in history[0] else "steps_over_optimum"  # dqn_first: the old
        assert [p["ratio_to_optimal"] for p in c["points"]] == [h[key] for h in history]
        first, got = expected_first(c["points"], 1.15, 0.99), c["reached"]["1.15"]
        assert got is None if first is None else (got["frames"], got["wall_s"]) == first
    png = tmp_path / "shipped.png"
    code, _, err = run_cli(
        capsys, ["curve", "--history", "dqn_plain", "dqn_points", "--labels", "plain", "points", "--out", str(png)]
    )
    assert code == 0, err
    assert png.read_bytes().startswith(PNG)


def test_curve_errors_are_one_line(capsys, tmp_path, cases):
    one_line_error(capsys, ["curve", str(tmp_path / "missing")], "run directory")
    (tmp_path / "empty").mkdir()
    one_line_error(capsys, ["curve", str(tmp_path / "empty"), "--cases", str(cases)], "holds no checkpoint")
    one_line_error(capsys, ["curve", str(tmp_path / "empty"), "--targets", "0.5"], "at least 1")
    one_line_error(capsys, ["curve", str(tmp_path / "empty"), "--labels", "a", "b"], "--labels: 2 labels for 1 runs")
    one_line_error(capsys, ["curve", "--history", "dqn", "--cases", "heldout"], "leave out --cases")
    one_line_error(capsys, ["curve", "--history", str(tmp_path / "gone.pt")], "gone.pt does not exist")
    one_line_error(capsys, ["curve", "--history", "tabular_single"], "holds no validation history")
    one_line_error(capsys, ["curve", str(tmp_path / "empty"), "--cases", str(tmp_path / "no.json")], "no.json")


def test_first_reaching_needs_both_the_success_rate_and_the_ratio():
    points = [
        {"checkpoint": "a", "frames": 1, "wall_s": 1.0, "success_rate": 0.98, "ratio_to_optimal": 1.0},
        {"checkpoint": "b", "frames": 2, "wall_s": 2.0, "success_rate": 1.0, "ratio_to_optimal": None},
        {"checkpoint": "c", "frames": 3, "wall_s": None, "success_rate": 0.99, "ratio_to_optimal": 1.1},
    ]
    assert curve.first_reaching(points, 1.15) == {"checkpoint": "c", "frames": 3, "wall_s": None}
    assert curve.first_reaching(points, 1.05) is None
    assert curve.first_reaching(points, 1.05, min_success=0.9)["checkpoint"] == "a"


@pytest.mark.slow
def test_curve_of_a_tiny_training_run_finds_its_first_checkpoint_meeting_a_loose_target(capsys, tmp_path, cases):
    """A tiny run with the oracle as a demonstrator (so its checkpoints succeed on some cases): the curve's
    frames are the periodic checkpoints' own, its numbers ``deepcov evaluate``'s, and the first reaching
    a loose target is found by hand the same way."""
    torch.set_num_threads(1)
    overrides = [
        "settings.collector.total_frames=384",
        "settings.collector.init_random_frames=128",
        "settings.collector.frames_per_batch=128",
        "settings.collector.time_limit_s=null",
        "settings.env.num_envs=16",
        "settings.env.threads=1",
        "settings.buffer.buffer_size=4096",
        "settings.model.hidden=[32]",
        "settings.logger.val_cases=4",
        "settings.logger.log_every_frames=128",
        "settings.logger.val_every_frames=128",
        "settings.logger.checkpoint_every_frames=128",
        "settings.expert.objects=16",
        "settings.expert.pretrain_steps=200",
        "settings.expert.dagger_every_frames=0",
    ]
    run_training(load_run_config("configs/dqn_fast_expert.yaml", overrides), tmp_path / "run", device="cpu")
    out = run_json(
        capsys,
        ["curve", str(tmp_path / "run"), "--cases", str(cases), "--targets", "100", "--min-success", "0.5"],
    )
    (c,) = out["runs"]
    periodic = sorted((tmp_path / "run" / "checkpoints").glob("step_*.pt"))
    assert [p["frames"] for p in c["points"]] == [int(p.stem.split("_")[1]) for p in periodic] == [128, 256]
    for p, path in zip(c["points"], periodic, strict=True):
        summary = evaluated(capsys, str(path), cases)
        assert {k: p[k] for k in NUMBERS} == pytest.approx({k: summary[k] for k in NUMBERS})
        assert p["wall_s"] > 0
    first = expected_first(c["points"], 100, 0.5)
    assert first is not None  # pretrained on the oracle: half of six cases at least
    assert (c["reached"]["100"]["frames"], c["reached"]["100"]["wall_s"]) == first
    assert c["final"]["frames"] == 384
