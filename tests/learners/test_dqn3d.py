"""The 3D DQN end to end on a tiny world: train, checkpoint, evaluate and compare through the commands."""

from __future__ import annotations

import pytest
import yaml

pytest.importorskip("manifold3d")

from cli_run import one_line_error, run_json  # noqa: E402
from tiny import tiny_3d  # noqa: E402

from deepcov.learners.registry import load_run_config  # noqa: E402
from deepcov.sim3d.cases import Case3D, write_cases  # noqa: E402
from deepcov.util.settings import ConfigError  # noqa: E402

pytestmark = pytest.mark.xdist_group("test_dqn3d")

WORLD = tiny_3d().model_dump(mode="json", exclude_defaults=True)


def tiny_config(**settings) -> dict:
    base = {
        "env": {"num_envs": 16},
        "scenes": {"families": ["block", "tower"], "per_family": 1},
        "collector": {"total_frames": 1536, "frames_per_batch": 32, "init_random_frames": 256, "eps_frames": 512},
        "buffer": {"buffer_size": 4096, "batch_size": 32},
        "model": {"hidden": [16], "head": 16},
        "logger": {"val_every_frames": 768, "val_cases": 4, "checkpoint_every_frames": 768, "log_every_frames": 256},
    }
    for group, values in settings.items():
        base[group] = {**base.get(group, {}), **values}
    return {"learner": "dqn3d", "seed": 2, "world3d": WORLD, "settings": base}


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A tiny 3D DQN run, its cases file and checkpoint (the scene cache in the run's own folder)."""
    where = tmp_path_factory.mktemp("dqn3d")
    mp = pytest.MonkeyPatch()
    mp.setenv("DEEPCOV_CACHE", str(where / "cache"))
    config = where / "dqn3d.yaml"
    config.write_text(yaml.safe_dump(tiny_config()))
    from deepcov.cli import main

    assert main(["train", str(config), "--run-dir", str(where / "run")]) == 0
    write_cases([Case3D(family="house", seed=5), Case3D(family="tower", seed=6)], where / "cases.json", tiny_3d())
    yield where
    mp.undo()


@pytest.mark.slow
def test_training_writes_a_checkpoint_with_its_validation(trained):
    import torch

    data = torch.load(trained / "run" / "checkpoint.pt", weights_only=False)
    assert data["learner"] == "dqn3d" and data["frames"] >= 1536
    assert [h["frames"] for h in data["history"]] == [768, 1536]
    assert set(data["validation"]) == {
        "success_rate",
        "mean_fraction_covered",
        "mean_steps",
        "ratio_to_greedy",
        "collisions",
    }
    assert (trained / "run" / "checkpoints").is_dir()


@pytest.mark.slow
def test_evaluate_runs_the_checkpoint_on_3d_cases(capsys, trained):
    out = run_json(
        capsys,
        ["evaluate", "--checkpoint", str(trained / "run" / "checkpoint.pt"), "--cases", str(trained / "cases.json")],
    )
    assert len(out["results"]) == 2
    for r in out["results"]:
        assert {"success", "steps", "fraction_covered", "bound", "case"} <= set(r)
        assert 0.0 <= r["fraction_covered"] <= 1.0 and 1 <= r["steps"] <= tiny_3d().max_steps


@pytest.mark.slow
def test_compare_puts_the_checkpoint_beside_the_planners_and_the_bound(capsys, trained):
    ckpt = str(trained / "run" / "checkpoint.pt")
    out = run_json(capsys, ["compare", "--cases", str(trained / "cases.json"), "--checkpoint", ckpt])
    rows = {r["policy"]: r for r in out["rows"]}
    assert list(rows) == [ckpt, "greedy", "cover-then-tour", "random", "bound"]
    for r in rows.values():
        assert {
            "success_rate",
            "mean_fraction_covered",
            "mean_steps",
            "ratio_to_best_planner",
            "ratio_to_bound",
            "seconds_per_case",
        } <= set(r)


@pytest.mark.slow
def test_a_3d_checkpoint_and_2d_cases_do_not_mix(capsys, trained, tmp_path):
    ckpt = str(trained / "run" / "checkpoint.pt")
    one_line_error(
        capsys, ["evaluate", "--checkpoint", ckpt, "--shape", "8", "8", "2", "--start-cell", "0"], match="3D"
    )
    one_line_error(capsys, ["evaluate", "--checkpoint", "dqn", "--cases", str(trained / "cases.json")])
    one_line_error(capsys, ["compare", "--cases", "heldout", "--checkpoint", ckpt], match="3D")


@pytest.mark.slow
def test_a_resumed_run_continues_from_its_last_periodic_checkpoint(trained, tmp_path):
    import shutil

    import torch

    from deepcov.cli import main

    run = tmp_path / "run"
    shutil.copytree(trained / "run", run)
    (run / "checkpoint.pt").unlink()  # as if stopped after the periodic checkpoint at 768 frames
    assert main(["train", str(trained / "dqn3d.yaml"), "--run-dir", str(run), "--resume"]) == 0
    data = torch.load(run / "checkpoint.pt", weights_only=False)
    assert [h["frames"] for h in data["history"]] == [768, 1536]
    first = torch.load(trained / "run" / "checkpoint.pt", weights_only=False)
    assert data["history"][0] == first["history"][0]  # the validation before the stop is kept as it was


@pytest.mark.parametrize(
    "settings, match",
    [
        ({"scenes": {"families": ["block", "castle"]}}, "castle"),
        ({"collector": {"frames_per_batch": 24}}, "multiple"),
        ({"model": {"heads": 3}}, "head"),
    ],
)
def test_bad_settings_are_refused_in_one_line(capsys, tmp_path, settings, match):
    config = tmp_path / "bad.yaml"
    config.write_text(yaml.safe_dump(tiny_config(**settings)))
    message = one_line_error(capsys, ["train", str(config), "--run-dir", str(tmp_path / "run")])
    assert match in message


def test_the_shipped_config_reads_and_names_its_world():
    config = load_run_config("configs/dqn3d.yaml")
    assert config.learner == "dqn3d" and config.world3d is None  # the documented default world
    with pytest.raises(ConfigError, match="world3d.cell"):
        from deepcov.learners.registry import validate_run_config

        validate_run_config({**tiny_config(), "world3d": {"cell": -1}})


def test_greedy_demonstrations_label_greedys_own_action_among_its_ties():
    import warnings

    import torch

    from deepcov.learners.dqn3d.expert import Demonstrations3D
    from deepcov.sim3d.cases import build_cases, draw_cases
    from deepcov.sim3d.planners import GreedyNBV

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        world = build_cases(draw_cases(2, 7), tiny_3d(), "score").world
    demos = Demonstrations3D(world, GreedyNBV(), 4, 0.0, 10, torch.Generator().manual_seed(0))
    assert len(demos) > 4
    chosen = GreedyNBV()(world, demos.states)
    assert demos.labels[torch.arange(len(demos)), chosen].all()  # eps 0: every state is on greedy's path
