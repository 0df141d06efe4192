"""Hostile input, round 3: every file deepcov reads is checked before it is trusted (docs/reliability.md).

Tampered checkpoints, malformed point sets, oversized requests, keywords a wrapper probes, the exit status of
every subcommand, files written whole or not at all, and resources flat over many evaluations."""

from __future__ import annotations

import json
import os
import resource
from pathlib import Path

import pytest
import torch
from cli_run import one_line_error, run_cli
from tiny import TINY_TABULAR, tiny

from deepcov.cli import main
from deepcov.cli.parser import COMMANDS
from deepcov.runs import shipped
from deepcov.runs.checkpoints import load_checkpoint

DQN = str(shipped.checkpoint("dqn"))
TABULAR = str(shipped.checkpoint("tabular_single"))
BELL = [{"a": 8, "b": 8, "c": 2, "start_cell": 0}]


def write(path: Path, data) -> str:
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return str(path)


# ----------------------------------------------------------------- checkpoints
def _poison(tree: dict) -> dict:
    """A copy of a state dict with its first floating-point tensor filled with NaN."""
    from deepcov.runs.checkpoints import tensors

    name, t = next((n, t) for n, t in tensors(tree) if t.is_floating_point())
    out, node, keys = dict(tree), None, name.split(".")
    node = out
    for k in keys[:-1]:
        node[k] = dict(node[k])
        node = node[k]
    node[keys[-1]] = torch.full_like(t, float("nan"))
    return out


def _tampered(dqn: dict, tab: dict) -> dict:
    first = next(iter(dqn["model"]))
    nan = {**dqn["model"], first: dqn["model"][first].clone().index_fill_(0, torch.tensor([0]), float("nan"))}
    return {
        "nan_weights": ({**dqn, "model": nan}, f"weight model.{first} has"),
        "nan_table": ({**tab, "table": _poison(tab["table"])}, "non-finite values"),
        "unknown_learner": ({**dqn, "learner": "ppo"}, "labelled learner 'ppo'"),
        "learner_not_a_name": ({**dqn, "learner": 3}, "not a name"),
        "headers_swapped": ({**dqn, "learner": tab["learner"], "config": tab["config"]}, "not a valid"),
        "format_2": ({**dqn, "format": 2}, "this deepcov reads 1"),
        "config_not_a_mapping": ({**dqn, "config": [1, 2]}, "not a mapping"),
    }


def test_tampered_checkpoints_are_refused_naming_the_file_and_the_fault(tmp_path, capsys):
    dqn, tab = load_checkpoint(DQN), load_checkpoint(TABULAR)
    cases = write(tmp_path / "cases.json", BELL)
    for name, (data, words) in _tampered(dqn, tab).items():
        path = tmp_path / f"{name}.pt"
        torch.save(data, path)
        err = one_line_error(capsys, ["evaluate", "--checkpoint", str(path), "--cases", cases], words)
        assert "not a valid deepcov checkpoint" in err, (name, err)
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(Path(DQN).read_bytes()[:5000])
    missing = str(tmp_path / "missing.pt")
    for path, words in ((str(truncated), "cannot be read"), (missing, "does not exist")):
        one_line_error(capsys, ["evaluate", "--checkpoint", path, "--cases", cases], words)
    nan = tmp_path / "nan_weights.pt"
    one_line_error(capsys, ["compare", "--cases", cases, "--dqn", str(nan)], "non-finite values")


def test_a_run_whose_weights_go_nan_stops_at_that_step_keeping_the_last_good_checkpoint(tmp_path, capsys, monkeypatch):
    from deepcov.learners.tabular.qlearning import Trainer

    real, calls = Trainer.checkpoint, []

    def poisoned(self, *args, **kwargs):
        data = real(self, *args, **kwargs)
        calls.append(1)
        if len(calls) >= 2:  # the weights went NaN between the first and the second periodic checkpoint
            data["table"] = _poison(data["table"])
        return data

    monkeypatch.setattr(Trainer, "checkpoint", poisoned)
    cfg = tmp_path / "c.yaml"
    cfg.write_text(json.dumps(tiny(TINY_TABULAR, settings={"episodes": 60, "checkpoint_every": 20, "val_every": 0})))
    run = tmp_path / "run"
    code, _, err = run_cli(capsys, ["train", str(cfg), "--run-dir", str(run)])
    line = err.strip().splitlines()[-1]
    assert code == 1 and "Traceback" not in err, err
    assert line.startswith("deepcov: error: training diverged by step") and "step_000000040.pt was not written" in line
    assert load_checkpoint(run / "checkpoints" / "step_000000020.pt")["episode"] == 20
    assert not (run / "checkpoints" / "step_000000040.pt").exists() and not (run / "checkpoint.pt").exists()


# ----------------------------------------------------------------- point sets and cases files
BOX = [[6, 0], [6, 2], [6, 4], [7, 4], [8, 4], [9, 4], [10, 4], [10, 3], [10, 2], [10, 1], [10, 0]]
BAD_POINTS = {
    "a mapping": ({"a": 1}, "case 0: points: Input should be a valid list"),
    "empty": ([], "case 0: points: List should have at least 3 items"),
    "a string coordinate": ([[0, 0], [1, "x"], [2, 0]], "case 0: points.1.1: Input should be a valid number"),
    "repeated points": ([[1, 0], [2, 3], [1, 0]], "case 0: points: points 0 and 2 coincide"),
    "1e300": ([*BOX[:2], [1e300, 4], *BOX[3:]], "case 0: point 2 (1e+300, 4) lies outside the workspace"),
    "NaN": ([[1, 0], [2, float("nan")], [3, 0]], "case 0: points.1.1: Input should be a finite number"),
    "a triple": ([[1, 0, 5], [2, 3], [3, 0]], "case 0: points.0: Tuple should have at most 2 items"),
    "too few for the world": ([[1, 0], [2, 3], [3, 0]], "case 0: points must be 11 [x, y] pairs"),
    "self-intersecting": ([[5, 0], [6, 4], [7, 0], [5, 4]] + [[7, 4 + k / 10] for k in range(1, 8)], "not simple"),
}


@pytest.mark.parametrize("name", list(BAD_POINTS))
def test_malformed_point_sets_are_one_line_naming_the_case(tmp_path, capsys, name):
    points, words = BAD_POINTS[name]
    text = json.dumps([{"points": points, "start_cell": 0}])  # json writes NaN as NaN: the schema refuses it
    cases = write(tmp_path / "cases.json", text)
    one_line_error(capsys, ["evaluate", "--checkpoint", TABULAR, "--cases", cases], words)


def test_a_points_file_is_checked_by_the_same_schema(tmp_path, capsys):
    for data, words in (({"points": {"a": 1}}, "points: Input should be a valid list"), ({"a": 1}, "one JSON object")):
        path = write(tmp_path / "p.json", data)
        one_line_error(capsys, ["inspect", "--points", path, "--json"], words)


def test_either_orientation_of_a_polygon_is_the_same_object():
    from deepcov.sim import World, WorldConfig

    box = [[6.0, 0.0], [6.0, 2.0], [6.0, 4.0], [7.0, 4.0], [8.0, 4.0], [9.0, 4.0]]
    box += [[10.0, 4.0], [10.0, 3.0], [10.0, 2.0], [10.0, 1.0], [10.0, 0.0]]
    world = World(WorldConfig(dtype="float64"))
    one, other = (world.objects(world.as_objects(torch.tensor([p]))) for p in (box, box[::-1]))
    assert torch.equal(one["free"], other["free"])
    assert torch.equal(world.visibility_table(one["points"]).sum(-1), world.visibility_table(other["points"]).sum(-1))


# ----------------------------------------------------------------- sizes
@pytest.mark.parametrize(
    "argv, words",
    [
        (["compare", "--shapes", "10000000000", "--seed", "3"], "GiB"),
        (["cases", "--shapes", "10000000000", "--seed", "3", "--out", "x.json"], "GiB"),
        (
            [
                "train",
                "dqn_random",
                "--run-dir",
                "r",
                *(f"settings.{k}=1000000000" for k in ("env.num_envs", "collector.frames_per_batch")),
            ],
            "settings.env.num_envs",
        ),
        (["inspect", "--a", "8", "--b", "8", "--c", "2", "world.grid=1000000"], None),
    ],
)
def test_oversized_requests_are_refused_before_they_allocate(tmp_path, capsys, monkeypatch, argv, words):
    monkeypatch.chdir(tmp_path)
    err = one_line_error(capsys, argv, words)
    assert words is None or "--no-size-limit" in err
    assert not (tmp_path / "r").exists() and not (tmp_path / "x.json").exists()


def test_the_size_limit_can_be_lifted(monkeypatch):
    from deepcov.util import limits

    with pytest.raises(limits.SizeLimitError, match="GiB"):
        limits.check_memory(2**80, "a request")
    monkeypatch.setenv(limits.ENV_VAR, "1")
    limits.check_memory(2**80, "a request")
    monkeypatch.delenv(limits.ENV_VAR)
    monkeypatch.setattr(limits, "_lifted", False)
    assert main(["--no-size-limit", "configs", "--json"]) == 0 and limits.lifted()


# ----------------------------------------------------------------- keywords a wrapper probes
def test_unknown_keywords_are_a_type_error_naming_them():
    import gymnasium

    from deepcov.envs.gym_vector import CoverageVectorEnv
    from deepcov.sim.config import WorldConfig

    with pytest.raises(TypeError, match="'frameskip'"):
        gymnasium.make("deepcov/Coverage-v0", frameskip=4)
    with pytest.raises(TypeError, match="CoverageVectorEnv.*'frameskip'"):
        CoverageVectorEnv(2, frameskip=4)
    with pytest.raises(TypeError, match=r"WorldConfig\(\) got an unexpected keyword argument 'grdi'"):
        WorldConfig(grdi=4)


def test_torchrl_gym_env_wraps_the_registered_env():
    pytest.importorskip("torchrl")
    from torchrl.envs import GymEnv
    from torchrl.envs.utils import check_env_specs

    env = GymEnv("deepcov/Coverage-v0", shapes=[(8, 8, 2)])
    check_env_specs(env)
    assert env.rollout(3)["next", "observation"].shape == (3, 21)


# ----------------------------------------------------------------- the exit-status table (docs/cli.md)
NAMES = [m.__name__.rsplit(".", 1)[-1] for m in COMMANDS]


@pytest.mark.parametrize("name", NAMES)
def test_every_subcommand_exits_2_on_bad_input_1_on_failed_work_and_130_on_ctrl_c(capsys, monkeypatch, name):
    argv = [name, *REQUIRED.get(name, [])]
    one_line_error(capsys, [*argv, "--no-such-flag"], "--no-such-flag")
    module = COMMANDS[NAMES.index(name)]

    def interrupted(args):
        raise KeyboardInterrupt

    def failed(args):
        from deepcov.util.errors import WorkFailed

        raise WorkFailed("the work failed")

    monkeypatch.setattr(module, "run", interrupted)
    code, _, err = run_cli(capsys, argv)
    assert code == 130 and err.strip() == "deepcov: interrupted", (name, err)
    monkeypatch.setattr(module, "run", failed)
    code, _, err = run_cli(capsys, argv)
    assert code == 1 and err.strip() == "deepcov: error: the work failed", (name, err)


# the fewest arguments each subcommand parses (its work is replaced by the test)
REQUIRED = {
    "inspect": ["--a", "8", "--b", "8", "--c", "2"],
    "train": ["paper_single", "--run-dir", "r"],
    "evaluate": ["--checkpoint", "dqn", "--cases", "heldout"],
    "compare": ["--cases", "heldout"],
    "stats": ["dqn"],
    "curve": ["r"],
    "families": ["dqn"],
    "cases": ["--shapes", "1", "--seed", "1", "--out", "x.json"],
    "render": ["--sensor", "--out", "x.png"],
    "plan": ["--mesh", "m.obj", "--policy", "greedy", "--out", "p.json"],
    "sweep": ["paper_single", "--out", "s"],
}


@pytest.mark.parametrize("name", NAMES)
def test_every_subcommand_exits_0_on_success(capsys, tmp_path, monkeypatch, name):
    """The cheapest successful call of each (the slow ones, train and sweep, are run by their own tests)."""
    monkeypatch.chdir(tmp_path)
    cheap = {
        "configs": ["configs", "--json"],
        "inspect": ["inspect", "--a", "8", "--b", "8", "--c", "2", "--json"],
        "bench": ["bench", "--batch-sizes", "4", "--steps", "2", "--numpy-steps", "2", "--repeats", "1", "--json"],
        "evaluate": ["evaluate", "--checkpoint", "tabular_single", "--shape", "8", "8", "2", "--start-cell", "0"],
        "compare": ["compare", "--shapes", "2", "--seed", "5", "--json"],
        "stats": ["stats", "tabular_single", "--cases", write(tmp_path / "c.json", BELL), "--json"],
        "curve": ["curve", "--history", "dqn", "--json"],
        "families": ["families", "tabular_random", "--families", "bell", "--limit", "2", "--json"],
        "cases": ["cases", "--shapes", "2", "--seed", "5", "--out", "c2.json"],
        "render": ["render", "--sensor", "--out", "s.png"],
    }
    if name not in cheap:
        pytest.skip(f"{name}'s exit 0 is checked by its own tests (tests/learners, tests/experiments)")
    code, _, err = run_cli(capsys, cheap[name])
    assert code == 0, err


# ----------------------------------------------------------------- whole files or none
def test_an_interrupted_write_leaves_no_partial_file(tmp_path):
    from deepcov.util.files import atomic_path, write_text

    target = tmp_path / "out.png"
    with pytest.raises(KeyboardInterrupt), atomic_path(target) as tmp:
        tmp.write_bytes(b"half an image")
        raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []
    write_text(tmp_path / "a.json", "[]\n")
    assert [p.name for p in tmp_path.iterdir()] == ["a.json"]


def test_ctrl_c_while_a_figure_is_written_leaves_no_file(tmp_path, capsys, monkeypatch):
    import matplotlib.figure

    def interrupted(self, fname, *args, **kwargs):
        Path(fname).write_bytes(b"half an image")
        raise KeyboardInterrupt

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", interrupted)
    code, _, err = run_cli(capsys, ["render", "--sensor", "--out", str(tmp_path / "s.png")])
    assert code == 130 and list(tmp_path.iterdir()) == []


# ----------------------------------------------------------------- resources
def _open_fds() -> int:
    return len(os.listdir("/proc/self/fd"))


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/fd").exists(), reason="needs /proc to count file descriptors")
def test_forty_evaluations_keep_file_descriptors_and_memory_flat(tmp_path, capsys):
    argv = ["evaluate", "--checkpoint", "tabular_single", "--cases", write(tmp_path / "c.json", BELL), "--json"]
    for _ in range(5):  # warm: imports, caches, allocator pools
        assert main(argv) == 0
    fds, rss = _open_fds(), resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    for _ in range(40):
        assert main(argv) == 0
    capsys.readouterr()
    assert _open_fds() <= fds
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - rss < 64 * 1024  # kB: under 64 MB of growth


@pytest.mark.parametrize("suffix", ["png", "xyz"])
def test_a_figure_that_cannot_be_written_is_refused_in_one_line(capsys, tmp_path, suffix):
    # a folder that does not exist (OSError) and a format matplotlib lacks (ValueError): one line naming the file
    out = tmp_path / ("missing/s.png" if suffix == "png" else "s.xyz")
    one_line_error(capsys, ["render", "--sensor", "--out", str(out)], f"cannot write {out}")
    assert not out.exists()
