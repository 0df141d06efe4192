"""Shipped checkpoints from any directory; episodes animated as GIFs."""

import json

import pytest
import torch
from PIL import Image

from deepcov import shipped
from deepcov.cli import main
from deepcov.compare import optimal_steps
from deepcov.config import WorldConfig
from deepcov.evaluation import evaluation_world


def _main(capsys, argv):
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_shipped_checkpoints_exist_beside_the_package():
    for path in (shipped.TABULAR_SINGLE, shipped.TABULAR_RANDOM, shipped.DQN):
        assert path.is_file() and path.is_absolute()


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
        assert frames == 1 + int(optimal_steps(world, torch.tensor([[8.0, 8.0, 2.0]]), torch.tensor([95]))[0])


def test_render_gif_needs_an_episode(tmp_path, capsys):
    code, _, err = _main(capsys, ["render", "--sensor", "--out", str(tmp_path / "s.gif")])
    assert code == 2 and "episode" in err and err.count("\n") == 1
