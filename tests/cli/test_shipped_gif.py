"""Shipped checkpoints from any directory; episodes animated as GIFs."""

import json
import re
from pathlib import Path

import pytest
import torch
from PIL import Image

from deepcov.cli import main
from deepcov.eval.scoring import evaluation_world
from deepcov.runs import shipped
from deepcov.sim.config import WorldConfig
from deepcov.sim.oracle import case_optimal_steps

ROOT = Path(__file__).resolve().parents[2]


def _main(capsys, argv):
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_shipped_checkpoints_exist_beside_the_package():
    for path in (shipped.checkpoint("tabular_single"), shipped.checkpoint("tabular_random"), shipped.checkpoint("dqn")):
        assert path.is_file() and path.is_absolute()


@pytest.mark.slow
def test_compare_and_evaluate_from_another_directory(tmp_path, monkeypatch, capsys):
    cases = tmp_path / "cases.json"
    cases.write_text(
        json.dumps([{"a": 8, "b": 8, "c": 2, "start_cell": 95}, {"a": 10, "b": 10, "c": 2.5, "start_cell": 95}])
    )
    monkeypatch.chdir(tmp_path)  # no checkpoints/ here
    code, out, err = _main(capsys, ["compare", "--cases", "cases.json", "--json"])
    assert code == 0, err
    rows = {r["learner"]: r for r in json.loads(out)["rows"]}
    assert set(rows) == {"tabular", "dqn", "greedy", "random", "optimal"} and "skipped" not in err
    assert rows["dqn"]["success_rate"] == 1.0
    # a relative checkpoints/... path names the shipped file when it is not here
    code, out, err = _main(
        capsys,
        [
            "evaluate",
            "--checkpoint",
            "checkpoints/tabular_single.pt",
            "--shape",
            "8",
            "8",
            "2",
            "--start-cell",
            "95",
            "--json",
        ],
    )
    assert code == 0, err
    assert json.loads(out)["results"][0]["success"] is True
    code, _, err = _main(
        capsys, ["evaluate", "--checkpoint", "checkpoints/none.pt", "--shape", "8", "8", "2", "--start-cell", "95"]
    )
    assert code == 2 and "none.pt" in err


@pytest.mark.slow
@pytest.mark.parametrize("source", [["--optimal"], ["--checkpoint", "checkpoints/tabular_single.pt"]])
def test_render_gif_has_one_frame_per_step(source, tmp_path, capsys):
    out = tmp_path / "episode.gif"
    code, text, err = _main(
        capsys,
        ["render", *source, "--a", "8", "--b", "8", "--c", "2", "--start-cell", "95", "--out", str(out), "--dpi", "50"],
    )
    assert code == 0, err
    frames = int(text.split("(")[1].split()[0])
    with Image.open(out) as gif:
        assert gif.n_frames == frames and gif.size == (320, 320)
    if source == ["--optimal"]:  # the start, then one frame per step of the oracle's plan
        world = evaluation_world(WorldConfig())
        assert frames == 1 + int(case_optimal_steps(world, torch.tensor([[8.0, 8.0, 2.0]]), torch.tensor([95]))[0])


def test_render_gif_needs_an_episode(tmp_path, capsys):
    code, _, err = _main(capsys, ["render", "--sensor", "--out", str(tmp_path / "s.gif")])
    assert code == 2 and "episode" in err and err.count("\n") == 1


def test_evaluate_reports_the_optimum_and_the_ratio(capsys):
    argv = ["evaluate", "--checkpoint", "checkpoints/tabular_single.pt", "--shape", "8", "8", "2", "--all-starts"]
    code, out, err = _main(capsys, [*argv, "--json"])
    assert code == 0, err
    data = json.loads(out)
    best = [r["optimal_steps"] for r in data["results"]]
    assert len(best) == 88 and min(best) == 4 and max(best) == 8 and sum(best) / 88 == pytest.approx(5.42, abs=0.005)
    for r in data["results"]:
        assert r["ratio_to_optimal"] == (r["steps"] / r["optimal_steps"] if r["success"] else None)
    ratios = [r["ratio_to_optimal"] for r in data["results"] if r["success"]]
    assert data["summary"]["ratio_to_optimal"] == pytest.approx(sum(ratios) / len(ratios))
    assert data["summary"]["mean_optimal_steps"] == pytest.approx(sum(best) / 88)
    code, text, _ = _main(capsys, argv)
    assert "optimum 4" in text and f"oracle's optimum {sum(best) / 88:.2f} mean steps" in text


def test_bench_repeats_each_measurement_and_prints_the_spread(capsys):
    argv = ["bench", "--batch-sizes", "2", "--steps", "2", "--numpy-steps", "256", "--repeats", "2"]
    code, out, err = _main(capsys, [*argv, "--json"])
    assert code == 0, err
    d = json.loads(out)
    assert d["repeats"] == 2
    for key in ("env_steps_per_s", "fixed_env_steps_per_s", "fixed_step_only_env_steps_per_s"):
        s = d["spread"][key]["2"]
        assert len(s["runs"]) == 2 and s["min"] <= s["median"] == d[key]["2"] <= s["max"]
    assert len(d["spread"]["numpy_env_steps_per_s"]["runs"]) == 2
    code, text, _ = _main(capsys, argv)
    assert code == 0 and "median of 2 runs" in text and "±" in text
    assert _main(capsys, ["bench", "--repeats", "0"])[0] == 2


@pytest.mark.slow
def test_progress_bar_ends_at_its_total(tmp_path, capsys):
    # batches of 128 frames pass 1000 frames at 1024: the bar must stop at 1000 / 1000, not run past it
    argv = ["train", str(ROOT / "configs" / "dqn_random.yaml"), "--run-dir", str(tmp_path / "run")]
    argv += ["settings.collector.total_frames=1000", "settings.env.num_envs=16"]
    argv += ["settings.collector.frames_per_batch=128", "settings.collector.init_random_frames=256"]
    argv += ["settings.collector.eps_frames=512", "settings.logger.log_every_frames=256"]
    argv += ["settings.logger.val_every_frames=100000", "settings.logger.val_cases=4"]
    argv += ["settings.logger.checkpoint_every_frames=100000", "settings.logger.figure_every_frames=100000"]
    argv += ["settings.model.hidden=[16]", "settings.model.head=8"]
    code, _, err = _main(capsys, argv)
    assert code == 0, err
    counts = [tuple(map(int, m)) for m in re.findall(r"\b(\d+)/(\d+) \[", err)]
    assert counts and counts[-1] == (1000, 1000) and all(done <= total for done, total in counts)
