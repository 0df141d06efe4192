"""``deepcov train`` and ``deepcov evaluate`` end to end on tiny configs (seconds each)."""

import json
import shutil

import numpy as np
import pytest
import torch
import yaml
from cli_run import one_line_error
from tiny import TINY_TABULAR, tiny

from deepcov.cli import main
from deepcov.learners.tabular.training import dense_table
from deepcov.runs.checkpoints import load_checkpoint

# one xdist worker runs this module, so its module-scoped fixtures are built once (--dist loadgroup)
pytestmark = pytest.mark.xdist_group("test_train_evaluate_cli")

TINY_FIXED = TINY_TABULAR
TINY_RANDOM = tiny(
    TINY_TABULAR,
    seed=2,
    world={"shapes": None},
    settings={
        "episodes": 48,
        "mode": "batched",
        "n_envs": 8,
        "checkpoint_every": 16,
        "val_every": 16,
        "val_cases": 8,
        "log_every": 4,
    },
)


def write_config(tmp_path, data, name="cfg.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return str(path)


@pytest.fixture(scope="module")
def fixed_run(tmp_path_factory):
    """A finished tiny fixed-object run (sequential, tabulated dynamics)."""
    root = tmp_path_factory.mktemp("fixed")
    cfg = write_config(root, TINY_FIXED)
    assert main(["train", cfg, "--run-dir", str(root / "run")]) == 0
    return root, cfg


def test_train_writes_the_run_directory(fixed_run):
    root, _ = fixed_run
    run = root / "run"
    for name in ("config.yaml", "checkpoint.pt", "episodes.npz", "fig5a_reward.png", "fig5b_coverage_time.png"):
        assert (run / name).is_file(), name
    assert list(run.glob("events.out.tfevents.*"))
    assert sorted(p.name for p in (run / "checkpoints").glob("step_*.pt")) == ["step_000000050.pt", "step_000000100.pt"]
    episodes = np.load(run / "episodes.npz")
    assert len(episodes["steps"]) == 150 and set(episodes) >= {"reward", "discounted", "success", "epsilon"}
    final = load_checkpoint(run / "checkpoint.pt")
    assert final["learner"] == "tabular" and final["episode"] == 150 and "training" not in final
    assert yaml.safe_load((run / "config.yaml").read_text())["settings"]["episodes"] == 150


def test_tensorboard_has_the_per_episode_and_interval_scalars(fixed_run):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    run = fixed_run[0] / "run"
    acc = EventAccumulator(str(run), size_guidance={"scalars": 0})
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    assert {
        "charts/episodic_return",
        "charts/episodic_length",
        "charts/epsilon",
        "charts/SPS",
        "validation/success_rate",
        "validation/mean_steps",
        "validation/ratio_to_optimal",
        "validation/collisions",
    } <= tags
    ends = np.load(run / "episodes.npz")["env_step"]  # environment steps when each episode ended
    assert [e.step for e in acc.Scalars("charts/episodic_return")] == ends.tolist()  # one point per episode
    assert [e.step for e in acc.Scalars("validation/mean_steps")] == ends[[49, 99, 149]].tolist()
    assert "hyperparameters/text_summary" in acc.Tags()["tensors"]


@pytest.mark.slow
def test_resume_gives_the_same_table_as_an_uninterrupted_run(fixed_run, tmp_path):
    root, cfg = fixed_run
    run = tmp_path / "run"
    shutil.copytree(root / "run", run)
    (run / "checkpoint.pt").unlink()  # as if interrupted after episode 50
    (run / "checkpoints" / "step_000000100.pt").unlink()
    assert main(["train", cfg, "--run-dir", str(run), "--resume"]) == 0
    full, resumed = load_checkpoint(root / "run" / "checkpoint.pt"), load_checkpoint(run / "checkpoint.pt")
    assert torch.equal(dense_table(full["table"]), dense_table(resumed["table"]))
    assert full["epsilon"] == resumed["epsilon"] and full["env_steps"] == resumed["env_steps"]
    a, b = np.load(root / "run" / "episodes.npz"), np.load(run / "episodes.npz")
    assert all(np.array_equal(a[k], b[k]) for k in a)


@pytest.mark.slow
def test_batched_random_objects_resume_equals_uninterrupted(tmp_path):
    cfg = write_config(tmp_path, TINY_RANDOM)
    assert main(["train", cfg, "--run-dir", str(tmp_path / "full")]) == 0
    assert (tmp_path / "full" / "fig5c_reward.png").is_file()
    run = tmp_path / "cut"
    shutil.copytree(tmp_path / "full", run)
    (run / "checkpoint.pt").unlink()
    for late in sorted((run / "checkpoints").glob("step_*.pt"))[1:]:
        late.unlink()
    assert main(["train", cfg, "--run-dir", str(run), "--resume"]) == 0
    full, resumed = load_checkpoint(tmp_path / "full" / "checkpoint.pt"), load_checkpoint(run / "checkpoint.pt")
    assert torch.equal(dense_table(full["table"]), dense_table(resumed["table"]))
    a, b = np.load(tmp_path / "full" / "episodes.npz"), np.load(run / "episodes.npz")
    assert len(a["steps"]) == 48 and all(np.array_equal(a[k], b[k]) for k in a)


@pytest.mark.slow
def test_overrides_after_the_options_and_refusals(fixed_run, tmp_path, capsys):
    _, cfg = fixed_run
    run = tmp_path / "short"
    assert main(["train", cfg, "--run-dir", str(run), "settings.episodes=20", "settings.val_every=0"]) == 0
    assert load_checkpoint(run / "checkpoint.pt")["episode"] == 20
    err = one_line_error(capsys, ["train", cfg, "--run-dir", str(run), "settings.episodes=20", "settings.val_every=0"])
    assert "already holds a run" in err
    err = one_line_error(capsys, ["train", cfg, "--run-dir", str(run), "--resume"])
    assert "differs" in err


@pytest.mark.parametrize(
    "data, overrides, words",
    [
        ({**TINY_FIXED, "settings": {"alpha": 1.5}}, [], "alpha"),
        ({**TINY_FIXED, "extra": 1}, [], "extra"),
        ({**TINY_FIXED, "learner": "nope"}, [], "unknown learner"),
        (TINY_FIXED, ["settings.mode=fast"], "mode"),
        (TINY_FIXED, ["settings.episodes"], "key=value"),
        ({**TINY_FIXED, "world": {"shapes": None}, "settings": {"state": "exact"}}, [], "exact"),
    ],
)
def test_config_errors_are_one_line(tmp_path, capsys, data, overrides, words):
    cfg = write_config(tmp_path, data)
    err = one_line_error(capsys, ["train", cfg, "--run-dir", str(tmp_path / "r"), *overrides])
    assert words in err


def test_evaluate_cases_json_format_and_order(fixed_run, tmp_path, capsys):
    ckpt = str(fixed_run[0] / "run" / "checkpoint.pt")
    cases = [
        {"a": 8, "b": 8, "c": 2, "start_cell": 0},
        {"a": 8.0, "b": 8.0, "c": 2.0, "start_cell": 99},
        {"a": 8, "b": 8, "c": 2, "start_cell": 9},
    ]
    path = tmp_path / "cases.json"
    path.write_text(json.dumps(cases))
    capsys.readouterr()
    assert main(["evaluate", "--checkpoint", ckpt, "--cases", str(path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["results"]) == 3 and "summary" in out
    for r in out["results"]:
        assert set(r) == {"steps", "success", "collisions", "covered", "optimal_steps", "ratio_to_optimal"}
        assert type(r["steps"]) is int and type(r["success"]) is bool
        assert type(r["collisions"]) is int and type(r["covered"]) is int
        assert 1 <= r["steps"] <= 100 and 0 <= r["covered"] <= 5
    # In case order: each case alone gives the same result.
    single = tmp_path / "one.json"
    single.write_text(json.dumps(cases[1:2]))
    main(["evaluate", "--checkpoint", ckpt, "--cases", str(single), "--json"])
    assert json.loads(capsys.readouterr().out)["results"][0] == out["results"][1]


def test_evaluate_all_starts(fixed_run, capsys):
    ckpt = str(fixed_run[0] / "run" / "checkpoint.pt")
    capsys.readouterr()
    assert main(["evaluate", "--checkpoint", ckpt, "--shape", "8", "8", "2", "--all-starts", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["results"]) == 88  # the free cells of (8, 8, 2)
    assert out["summary"]["episodes"] == 88 and out["summary"]["learner"] == "tabular"


@pytest.mark.parametrize(
    "content, words",
    [
        ('[{"a": 8, "b": 8, "c": 2, "start_cell": 13}]', "collides"),
        ('[{"a": 8, "b": 8, "c": 2, "start_cell": 100}]', "out of range"),
        ('[{"a": 8, "b": 8, "c": 2, "start_cell": -1}]', "out of range"),
        ('[{"a": 8, "b": 8, "c": 2}]', "case 0: start_cell: Field required"),
        ('[{"a": "x", "b": 8, "c": 2, "start_cell": 0}]', "case 0: a: Input should be a valid number"),
        ('[{"a": -1, "b": 8, "c": 2, "start_cell": 0}]', "positive"),
        ('[{"a": 8, "b": 8, "c": 2, "start_cell": 1.5}]', "integer"),
        ('{"a": 8}', "list"),
        ("[1, 2", "not valid JSON"),
        ("[]", "non-empty"),
    ],
)
def test_evaluate_bad_cases_are_one_line(fixed_run, tmp_path, capsys, content, words):
    path = tmp_path / "cases.json"
    path.write_text(content)
    ckpt = str(fixed_run[0] / "run" / "checkpoint.pt")
    assert words in one_line_error(capsys, ["evaluate", "--checkpoint", ckpt, "--cases", str(path), "--json"])


def test_evaluate_bad_checkpoints_and_shapes_are_one_line(fixed_run, tmp_path, capsys):
    ckpt = str(fixed_run[0] / "run" / "checkpoint.pt")
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(b"not a checkpoint")
    base = ["evaluate", "--shape", "8", "8", "2", "--all-starts"]
    assert "does not exist" in one_line_error(capsys, [*base, "--checkpoint", str(tmp_path / "missing.pt")])
    assert "cannot be read" in one_line_error(capsys, [*base, "--checkpoint", str(corrupt)])
    assert "positive" in one_line_error(
        capsys, ["evaluate", "--checkpoint", ckpt, "--shape", "8", "8", "0", "--all-starts"]
    )
    assert "misses" in one_line_error(
        capsys, ["evaluate", "--checkpoint", ckpt, "--shape", "8", "40", "1", "--all-starts"]
    )
    assert "--all-starts" in one_line_error(capsys, ["evaluate", "--checkpoint", ckpt, "--shape", "8", "8", "2"])
    assert "collides" in one_line_error(
        capsys, ["evaluate", "--checkpoint", ckpt, "--shape", "8", "8", "2", "--start-cell", "13"]
    )


@pytest.mark.slow
def test_exact_state_checkpoint_refuses_other_objects(tmp_path, capsys):
    data = {**TINY_FIXED, "settings": {"episodes": 20, "state": "exact", "val_every": 0}}
    cfg = write_config(tmp_path, data)
    assert main(["train", cfg, "--run-dir", str(tmp_path / "run")]) == 0
    ckpt = str(tmp_path / "run" / "checkpoint.pt")
    capsys.readouterr()
    assert main(["evaluate", "--checkpoint", ckpt, "--shape", "8", "8", "2", "--all-starts", "--json"]) == 0
    assert len(json.loads(capsys.readouterr().out)["results"]) == 88
    err = one_line_error(capsys, ["evaluate", "--checkpoint", ckpt, "--shape", "10", "10", "2.5", "--all-starts"])
    assert "only knows" in err


@pytest.mark.skipif(torch.cuda.is_available(), reason="a GPU is present")
def test_cuda_without_a_gpu_is_a_one_line_error(fixed_run, tmp_path, capsys):
    _, cfg = fixed_run
    assert "CUDA" in one_line_error(capsys, ["train", cfg, "--run-dir", str(tmp_path / "r"), "--device", "cuda"])
