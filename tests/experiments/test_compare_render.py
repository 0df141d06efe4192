"""``deepcov compare`` and ``deepcov render``: row semantics against the oracle, PNGs, one-line errors.

Tiny tabular and DQN checkpoints are trained once per module (a few seconds) by the learners'
own ``train``; their policies are poor, which is fine: the tests check what the rows mean,
not how well the learners do.
"""

from __future__ import annotations

import json

import pytest
import torch

from deepcov.cli import main
from deepcov.eval.scoring import evaluation_world, run_episodes
from deepcov.experiments import compare
from deepcov.experiments.training import run_training
from deepcov.figures import render
from deepcov.learners import load_run_config
from deepcov.sim import episodes, oracle
from deepcov.sim.cases import check_cases
from deepcov.sim.config import WorldConfig
from deepcov.sim.policies import GreedyPolicy

# one xdist worker runs this module, so its module-scoped fixtures are built once (--dist loadgroup)
pytestmark = pytest.mark.xdist_group("test_compare_render")

CASES = [
    {"a": 8.0, "b": 8.0, "c": 2.0, "start_cell": 0},
    {"a": 10.0, "b": 10.0, "c": 2.5, "start_cell": 95},
    {"a": 5.0, "b": 6.0, "c": 1.4, "start_cell": 90},
    {"a": 14.0, "b": 15.0, "c": 1.0, "start_cell": 9},
    {"a": 8.0, "b": 8.0, "c": 2.0, "start_cell": 99},
]
PNG = b"\x89PNG\r\n\x1a\n"


def _train(config_path: str, run_dir, overrides: list[str]) -> str:
    return run_training(load_run_config(config_path, overrides), run_dir, device="cpu")["checkpoint"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Tiny tabular (random objects, paper state) and DQN runs: {"tabular": ckpt, "dqn": ckpt, "dqn_dir": dir}."""
    torch.set_num_threads(1)
    root = tmp_path_factory.mktemp("runs")
    tabular = _train(
        "configs/paper_random.yaml",
        root / "tabular",
        ["settings.episodes=32", "settings.n_envs=16", "settings.val_cases=4", "settings.val_every=0"],
    )
    dqn = _train(
        "configs/dqn_random.yaml",
        root / "dqn",
        [
            "settings.collector.total_frames=256",
            "settings.collector.init_random_frames=128",
            "settings.collector.frames_per_batch=128",
            "settings.env.num_envs=16",
            "settings.logger.val_cases=4",
            "settings.model.hidden=[16]",
            "settings.optim.updates_per_batch=1",
            "settings.logger.log_every_frames=128",
            "settings.logger.val_every_frames=128",
        ],
    )
    return {"tabular": tabular, "dqn": dqn, "dqn_dir": root / "dqn"}


@pytest.fixture(scope="module")
def cases_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("cases") / "cases.json"
    path.write_text(json.dumps(CASES))
    return path


def _main(capsys, argv):
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def _shapes_cells():
    shapes = torch.tensor([[c["a"], c["b"], c["c"]] for c in CASES], dtype=torch.float64)
    return shapes, torch.tensor([c["start_cell"] for c in CASES])


def _cases():
    return check_cases(evaluation_world(WorldConfig()), *_shapes_cells())


@pytest.fixture(scope="module")
def result(runs):
    """compare() on CASES with both tiny checkpoints."""
    learned, skipped = compare.load_learned({"tabular": runs["tabular"], "dqn": runs["dqn"]}, {"tabular", "dqn"})
    assert not skipped
    return compare.compare(_cases(), learned, progress=False)


# --------------------------------------------------------------------------- compare
def test_compare_json_shape(runs, cases_file, capsys):
    code, out, _ = _main(
        capsys, ["compare", "--cases", str(cases_file), "--json", "--tabular", runs["tabular"], "--dqn", runs["dqn"]]
    )
    assert code == 0
    data = json.loads(out)
    assert list(data) == ["rows"]
    assert [r["learner"] for r in data["rows"]] == ["tabular", "dqn", "greedy", "random", "optimal"]
    for r in data["rows"]:
        assert list(r) == list(compare.ROW_KEYS)
        assert isinstance(r["success_rate"], float) and 0 <= r["success_rate"] <= 1
        assert r["mean_steps"] is None or isinstance(r["mean_steps"], float)
        assert r["ratio_to_optimal"] is None or r["ratio_to_optimal"] >= 1.0
        assert isinstance(r["collisions"], float) and r["collisions"] >= 0


def test_rows_follow_the_definitions(result):
    optimum = result.optimum.tolist()
    assert all(s > 0 for s in optimum)  # every case can be fully covered
    for row in result.rows:
        eps = result.episodes[row["learner"]]
        wins = [(e["steps"], o) for e, o in zip(eps, optimum, strict=True) if e["success"]]
        assert row["success_rate"] == pytest.approx(len(wins) / len(CASES))
        assert row["collisions"] == pytest.approx(sum(e["collisions"] for e in eps) / len(eps))
        for steps, best in wins:  # the oracle is a lower bound on every successful episode
            assert steps >= best
        if wins:
            assert row["mean_steps"] == pytest.approx(sum(s for s, _ in wins) / len(wins))
            assert row["ratio_to_optimal"] == pytest.approx(sum(s / o for s, o in wins) / len(wins))
        else:
            assert row["mean_steps"] is None and row["ratio_to_optimal"] is None
    best = result.rows[-1]
    assert best["learner"] == "optimal" and best["success_rate"] == 1.0 and best["collisions"] == 0
    assert best["mean_steps"] == pytest.approx(sum(optimum) / len(optimum))
    assert best["ratio_to_optimal"] == 1.0


def test_optimal_row_matches_the_oracle_and_spec(result):
    world = evaluation_world(WorldConfig())
    shapes, cells = _shapes_cells()
    per_cell = oracle.optimal_steps(world, shapes)  # targets: the coverable points (all 11 here)
    assert result.optimum.tolist() == per_cell[torch.arange(len(CASES)), cells].tolist()
    # world.md §9: (8, 8, 2) from all 88 free starts: mean 5.42, min 4, max 8.
    steps = oracle.case_optimal_steps(world, torch.tensor([[8.0, 8.0, 2.0]]).expand(100, 3), torch.arange(100))
    free = world.objects(torch.tensor([[8.0, 8.0, 2.0]]))["free"][0]
    ok = steps[free]
    assert ok.numel() == 88 and int(ok.min()) == 4 and int(ok.max()) == 8
    assert float(ok.double().mean()) == pytest.approx(5.42, abs=0.005)


def test_greedy_and_random_rows(result):
    world = evaluation_world(WorldConfig())
    assert result.episodes["greedy"] == run_episodes(world, GreedyPolicy(), _cases())
    again = compare.compare(_cases(), {}, progress=False)  # no checkpoints: greedy, random, optimal
    assert [r["learner"] for r in again.rows] == ["greedy", "random", "optimal"]
    assert again.episodes["random"] == result.episodes["random"]  # the random policy is seeded
    other = compare.compare(_cases(), {}, seed=1, progress=False)
    assert other.episodes["random"] != result.episodes["random"]


def test_missing_default_checkpoints_are_skipped(tmp_path, monkeypatch, capsys, cases_file):
    missing = {k: tmp_path / "nowhere" / f"{k}.pt" for k in ("tabular", "dqn")}
    monkeypatch.setattr(compare, "DEFAULT_CHECKPOINTS", missing)
    code, out, err = _main(capsys, ["compare", "--shapes", "2", "--seed", "3", "--json"])
    assert code == 0
    rows = json.loads(out)["rows"]
    assert [r["learner"] for r in rows] == ["greedy", "random", "optimal"]
    assert rows[-1]["success_rate"] == 1.0  # drawn cases can all be covered
    assert "tabular" in err and "dqn" in err and "skipped" in err
    code, again, _ = _main(capsys, ["compare", "--shapes", "2", "--seed", "3", "--json"])
    assert again == out  # --shapes N --seed S is reproducible
    code, text, _ = _main(capsys, ["compare", "--cases", str(cases_file)])
    assert code == 0 and "| greedy |" in text and "| optimal |" in text
    assert "skipped (no checkpoint): tabular, dqn" in text


def test_checkpoints_of_different_worlds_are_refused():
    base = WorldConfig()
    assert compare.common_world({"tabular": base.model_copy(update={"shapes": [(8.0, 8.0, 2.0)]}), "dqn": base}) == base
    with pytest.raises(ValueError, match="different worlds .*max_steps"):
        compare.common_world({"tabular": base, "dqn": base.model_copy(update={"max_steps": 50})})


@pytest.mark.parametrize(
    "argv",
    [
        ["--cases", "nowhere.json"],
        ["--shapes", "0"],
        ["--cases", "CASES", "--shapes", "2"],
        ["--cases", "CASES", "--dqn", "missing.pt"],
        ["--cases", "CASES", "--tabular", "missing.pt"],
        ["--cases", "CASES", "--dqn", "TABULAR"],  # a checkpoint of the wrong learner
        ["--cases", "BADCELL"],
    ],
)
def test_compare_bad_input_exits_2_with_one_line(argv, runs, cases_file, tmp_path, monkeypatch, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps([{"a": 8.0, "b": 8.0, "c": 2.0, "start_cell": 4}]))  # cell 4 (9, 1) collides
    swap = {"CASES": str(cases_file), "TABULAR": runs["tabular"], "BADCELL": str(bad)}
    monkeypatch.chdir(tmp_path)
    code, out, err = _main(capsys, ["compare", *[swap.get(a, a) for a in argv]])
    lines = [line for line in err.splitlines() if not line.startswith("deepcov: warning")]
    assert code == 2 and out == ""
    assert len(lines) == 1 and lines[0].startswith("deepcov: error:")


# --------------------------------------------------------------------------- render
@pytest.mark.slow
@pytest.mark.parametrize("source", ["tabular", "dqn", "optimal", "greedy"])
def test_render_writes_png(source, runs, tmp_path, capsys):
    out = tmp_path / f"{source}.png"
    what = {"optimal": ["--optimal"], "greedy": ["--greedy"]}.get(source, ["--checkpoint", runs.get(source, "")])
    code, _, err = _main(
        capsys,
        [
            "render",
            *what,
            "--a",
            "10",
            "--b",
            "10",
            "--c",
            "2.5",
            "--start-cell",
            "95",
            "--out",
            str(out),
            "--dpi",
            "40",
        ],
    )
    assert code == 0, err
    assert out.read_bytes()[:8] == PNG


@pytest.mark.slow
def test_render_sensor_and_curves(runs, tmp_path, capsys):
    sensor, curves = tmp_path / "sensor.png", tmp_path / "curves.png"
    assert _main(capsys, ["render", "--sensor", "--out", str(sensor), "--dpi", "40"])[0] == 0
    assert sensor.read_bytes()[:8] == PNG
    assert _main(capsys, ["render", "--curves", str(runs["dqn_dir"]), "--out", str(curves), "--dpi", "40"])[0] == 0
    assert curves.read_bytes()[:8] == PNG


@pytest.mark.parametrize(
    "argv",
    [
        ["--optimal", "--a", "8", "--b", "8", "--c", "2", "--start-cell", "4"],  # colliding start
        ["--optimal", "--a", "8", "--b", "8", "--c", "2", "--start-cell", "100"],
        ["--optimal", "--a", "8", "--b", "8", "--start-cell", "0"],
        ["--optimal", "--a", "8", "--b", "8", "--c", "2"],
        ["--optimal", "--a", "-1", "--b", "8", "--c", "2", "--start-cell", "0"],
        ["--checkpoint", "missing.pt", "--a", "8", "--b", "8", "--c", "2", "--start-cell", "0"],
        ["--a", "8", "--b", "8", "--c", "2", "--start-cell", "0"],  # nothing to draw
        ["--optimal", "--sensor", "--a", "8", "--b", "8", "--c", "2", "--start-cell", "0"],
        ["--sensor", "--start-cell", "3"],
        ["--curves", "EMPTY"],
    ],
)
def test_render_bad_input_exits_2_with_one_line(argv, tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    argv = [str(tmp_path / "empty") if a == "EMPTY" else a for a in argv]
    code, out, err = _main(capsys, ["render", *argv, "--out", str(tmp_path / "x.png")])
    assert code == 2 and out == ""
    assert len(err.splitlines()) == 1 and err.startswith("deepcov: error:")
    assert not (tmp_path / "x.png").exists()


def test_render_unwritable_out(tmp_path, capsys):
    code, _, err = _main(capsys, ["render", "--sensor", "--out", str(tmp_path / "no" / "dir" / "x.png")])
    assert code == 2 and len(err.splitlines()) == 1


def test_optimal_episode_covers_everything_in_the_optimum():
    world = evaluation_world(WorldConfig())
    episode = episodes.record(world, (10.0, 10.0, 2.5), 95)
    best = int(oracle.case_optimal_steps(world, torch.tensor([[10.0, 10.0, 2.5]]), torch.tensor([95]))[0])
    assert len(episode.cameras) == best
    assert (episode.first_covered > 0).all() and not episode.collided.any()


def test_grid_states_put_the_agent_in_every_cell():
    world = evaluation_world(WorldConfig())
    mask = torch.zeros(11, dtype=torch.bool)
    mask[:3] = True
    state = render.grid_states(world, (8.0, 8.0, 2.0), mask, camera=2, t=5)
    assert state.batch_size == 100
    assert torch.equal(state.position, world.cell_centres) and torch.equal(state.cell, torch.arange(100))
    assert bool((state.covered == mask).all()) and bool((state.camera == 2).all()) and bool((state.t == 5).all())
    # a step from there is the world's own: staying with the 0° camera covers what the table says
    table = world.visibility_table(state.points[:1])[0]  # [C, K, P]
    out = world.step(state, torch.full((100,), 2))
    assert torch.equal(out.state.covered, table[:, 2] | mask)


def test_read_scalars(runs):
    scalars = render.read_scalars(runs["dqn_dir"])
    steps, values = scalars["validation/success_rate"]
    assert len(steps) == len(values) >= 1 and (0 <= values).all() and (values <= 1).all()


def test_a_start_walled_in_under_the_base_chord_is_unsolvable():
    # (17.01, 13.85, 3.15) reaches x = 20 at height 2.5: the bottom-row cells 5..9 lie under the base
    # chord, outside the hull (free) but enclosed by it and the workspace edge.
    world = evaluation_world(WorldConfig())
    shape = torch.tensor([[17.0126, 13.8461, 3.1541]], dtype=torch.float64)
    free = world.objects(shape.float())["free"][0]
    assert free[5:10].all() and not free[15:20].any()
    steps = oracle.case_optimal_steps(world, shape.expand(3, 3), torch.tensor([9, 5, 0]))
    assert steps[:2].tolist() == [-1, -1] and int(steps[2]) > 0
