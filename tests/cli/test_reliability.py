"""Hostile and unlucky input: untrusted files run no code, every fault ends in one line, impossible cases
are never scored as covered, Ctrl-C leaves the last checkpoint intact, one process per run directory."""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
import yaml
from tiny import TINY_DQN, TINY_TABULAR, tiny

from deepcov.cli import main
from deepcov.runs import shipped
from deepcov.runs.checkpoints import atomic_save, load_checkpoint
from deepcov.util import jsonio

ROOT = Path(__file__).resolve().parents[2]
TABULAR = str(shipped.checkpoint("tabular_random"))
DQN = str(shipped.checkpoint("dqn"))
TINY_TAB = tiny(TINY_TABULAR, settings={"episodes": 60, "checkpoint_every": 20, "val_every": 0})


def write(path: Path, data) -> str:
    path.write_text(yaml.safe_dump(data) if path.suffix == ".yaml" else json.dumps(data))
    return str(path)


def one_line_error(capsys, argv, code=2) -> str:
    """The command fails with ``code`` and its stderr ends in one error line (after any progress bar)."""
    capsys.readouterr()
    assert main(argv) == code
    err = capsys.readouterr().err.strip()
    last = err.splitlines()[-1] if err else ""
    assert last.startswith("deepcov: error:") and "Traceback" not in err, err
    return last


# ----------------------------------------------------------------- untrusted checkpoints
class _Payload:
    """Unpickling this calls os.system: what a crafted checkpoint could do under weights_only=False."""

    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return os.system, (f"touch {self.marker}",)


@pytest.mark.slow
def test_a_malicious_checkpoint_runs_no_code(tmp_path, capsys):
    marker = tmp_path / "ran"
    evil = tmp_path / "evil.pt"
    data = load_checkpoint(TABULAR)
    torch.save({**data, "payload": _Payload(marker)}, evil)
    cases = write(tmp_path / "cases.json", [{"a": 8, "b": 8, "c": 2, "start_cell": 0}])
    for argv in (
        ["evaluate", "--checkpoint", str(evil), "--cases", cases],
        ["compare", "--cases", cases, "--tabular", str(evil), "--dqn", DQN],
        [
            "render",
            "--checkpoint",
            str(evil),
            "--a",
            "8",
            "--b",
            "8",
            "--c",
            "2",
            "--start-cell",
            "0",
            "--out",
            str(tmp_path / "x.png"),
        ],
    ):
        err = one_line_error(capsys, argv)
        assert "not a valid deepcov checkpoint" in err and "system" in err, err
    # train --resume reads the latest periodic checkpoint
    cfg = write(tmp_path / "t.yaml", TINY_TAB)
    run = tmp_path / "run"
    assert main(["train", cfg, "--run-dir", str(run)]) == 0
    (run / "checkpoint.pt").unlink()
    latest = sorted((run / "checkpoints").glob("step_*.pt"))[-1]
    torch.save({**torch.load(latest, weights_only=True), "payload": _Payload(marker)}, latest)
    assert "not a valid deepcov checkpoint" in one_line_error(capsys, ["train", cfg, "--run-dir", str(run), "--resume"])
    assert not marker.exists()


def test_inconsistent_checkpoints_are_refused_in_one_line(tmp_path, capsys):
    dqn = load_checkpoint(DQN)
    cases = write(tmp_path / "cases.json", [{"a": 8, "b": 8, "c": 2, "start_cell": 0}])
    bad = {
        "mislabelled": {**dqn, "learner": "tabular"},
        "wrong_shapes": {**dqn, "model": {k: v[..., :1] for k, v in dqn["model"].items()}},
        "missing_keys": {**dqn, "model": dict(list(dqn["model"].items())[1:])},
        "bad_config": {**dqn, "config": {**dqn["config"], "seed": "zero"}},
        "no_format": {k: v for k, v in dqn.items() if k != "format"},
    }
    for name, data in bad.items():
        path = tmp_path / f"{name}.pt"
        torch.save(data, path)
        err = one_line_error(capsys, ["evaluate", "--checkpoint", str(path), "--cases", cases])
        assert "not a valid deepcov checkpoint" in err, (name, err)
    err = one_line_error(capsys, ["compare", "--cases", cases, "--tabular", DQN, "--dqn", DQN])
    assert "not a valid deepcov checkpoint" in err and "dqn" in err


# ----------------------------------------------------------------- impossible cases
UNCOVERABLE = {"a": 100000, "b": 10, "c": 4, "start_cell": 0}  # no cell sees any point
WALLED_IN = {"a": 17.01, "b": 13.85, "c": 3.15, "start_cell": 9}  # a free pocket under the base chord


@pytest.mark.slow
@pytest.mark.parametrize("case", [UNCOVERABLE, WALLED_IN], ids=["no-coverable-point", "walled-in"])
def test_impossible_cases_are_refused_or_scored_as_failures(tmp_path, capsys, case):
    cases = write(tmp_path / "cases.json", [{"a": 8, "b": 8, "c": 2, "start_cell": 0}, case])
    err = one_line_error(capsys, ["evaluate", "--checkpoint", TABULAR, "--cases", cases])
    assert "case 1" in err and "cannot all be covered" in err
    err = one_line_error(capsys, ["compare", "--cases", cases, "--json"])
    assert "case 1" in err and "cannot all be covered" in err

    assert main(["evaluate", "--checkpoint", TABULAR, "--cases", cases, "--uncoverable", "score", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["results"][1]["success"] is False and out["summary"]["success_rate"] <= 0.5
    assert main(["compare", "--cases", cases, "--uncoverable", "score", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["rows"]
    for row in rows:  # nobody succeeds on case 1, so at most half, and every ratio is a real ratio
        assert row["success_rate"] <= 0.5, row
        assert row["ratio_to_optimal"] is None or row["ratio_to_optimal"] >= 1.0, row


# ----------------------------------------------------------------- one error path
@pytest.mark.parametrize(
    "argv, words",
    [
        (["evaluate", "--checkpoint", TABULAR, "--shape", "1e39", "8", "2", "--all-starts"], "float32"),
        (["evaluate", "--checkpoint", TABULAR, "--shape", "1e30", "8", "2", "--all-starts"], "cannot all be covered"),
        (["inspect", "--a", "1e308", "--b", "8", "--c", "2", "--json"], "float32"),
        (["bench", "--batch-sizes", "100000000000"], "at most"),
        (
            [
                "render",
                "--optimal",
                "--a",
                "8",
                "--b",
                "8",
                "--c",
                "2",
                "--start-cell",
                "0",
                "--out",
                "x.png",
                "--dpi",
                "100000",
            ],
            "--dpi",
        ),
        (["compare", "--shapes", "4", "--device", "cuda"], "CUDA"),
    ],
)
def test_impossible_requests_are_one_line(tmp_path, capsys, monkeypatch, argv, words):
    if "cuda" in argv and torch.cuda.is_available():
        pytest.skip("a CUDA device is present")
    monkeypatch.chdir(tmp_path)
    assert words in one_line_error(capsys, argv)


@pytest.mark.slow
def test_deeply_nested_input_is_one_line(tmp_path, capsys):
    deep_json = tmp_path / "deep.json"
    deep_json.write_text("[" * 200_000 + "]" * 200_000)
    err = one_line_error(capsys, ["evaluate", "--checkpoint", TABULAR, "--cases", str(deep_json)])
    assert "nested too deeply" in err
    deep_yaml = tmp_path / "deep.yaml"
    deep_yaml.write_text("learner: tabular\nseed: " + "[" * 100_000 + "]" * 100_000 + "\n")
    err = one_line_error(capsys, ["train", str(deep_yaml), "--run-dir", str(tmp_path / "r")])
    assert "nested too deeply" in err and not (tmp_path / "r").exists()


def test_allocation_failures_are_one_line_and_bugs_keep_their_traceback(monkeypatch, capsys):
    import deepcov.worlds.plane_inspect as inspect_command

    def no_memory(*args, **kwargs):
        raise RuntimeError("[enforce fail at alloc_cpu.cpp:119] DefaultCPUAllocator: not enough memory: you tried")

    monkeypatch.setattr(inspect_command, "make_world", no_memory)
    assert "not enough memory" in one_line_error(capsys, ["inspect", "--a", "8", "--b", "8", "--c", "2"])

    def bug(*args, **kwargs):
        raise RuntimeError("a genuine bug")

    monkeypatch.setattr(inspect_command, "make_world", bug)
    with pytest.raises(RuntimeError, match="genuine bug"):
        main(["inspect", "--a", "8", "--b", "8", "--c", "2"])


# ----------------------------------------------------------------- settings: strict types, devices, nothing written
@pytest.mark.parametrize(
    "change, words",
    [
        ({"seed": True}, "seed"),
        ({"settings": {"checkpoint_every": True}}, "checkpoint_every"),
        ({"settings": {"episodes": "1000"}}, "episodes"),
        ({"world": {"w1": "1.0"}}, "w1"),
        ({"world": {"shapes": []}}, "at least one"),
        ({"settings": {"state": "exact"}, "world": {"shapes": None}}, "exact"),
    ],
)
@pytest.mark.slow
def test_bad_settings_are_refused_before_anything_is_written(tmp_path, capsys, change, words):
    data = json.loads(json.dumps(TINY_TAB))
    for key, value in change.items():
        data[key] = {**data[key], **value} if isinstance(value, dict) else value
    cfg = write(tmp_path / "c.yaml", data)
    run = tmp_path / "run"
    assert words in one_line_error(capsys, ["train", cfg, "--run-dir", str(run)])
    assert not run.exists()
    assert main(["train", write(tmp_path / "ok.yaml", TINY_TAB), "--run-dir", str(run)]) == 0  # a retry works


def test_yaml_integers_are_valid_floats(tmp_path):
    from deepcov.learners import load_run_config

    config = load_run_config(write(tmp_path / "c.yaml", {**TINY_TAB, "world": {"w1": 1, "shapes": [[8, 8, 2]]}}))
    assert config.world.w1 == 1.0 and config.world.shapes == [(8.0, 8.0, 2.0)]


@pytest.mark.parametrize("device", ["tpu", "cuda", "cuda:7", "nonsense"])
def test_an_unavailable_settings_device_is_refused_before_anything_is_written(tmp_path, capsys, device):
    if device.startswith("cuda") and torch.cuda.device_count() > 7:
        pytest.skip("so many CUDA devices")
    if device == "cuda" and torch.cuda.is_available():
        pytest.skip("a CUDA device is present")
    cfg = write(tmp_path / "c.yaml", TINY_DQN)
    run = tmp_path / "run"
    assert "settings.env.device" in one_line_error(
        capsys, ["train", cfg, "--run-dir", str(run), f"settings.env.device={device}"]
    )
    assert not run.exists()


def test_empty_run_dir_name_is_refused(tmp_path, capsys):
    cfg = write(tmp_path / "c.yaml", TINY_TAB)
    assert "empty" in one_line_error(capsys, ["train", cfg, "--run-dir", ""])


# ----------------------------------------------------------------- OS errors
def _can_mount() -> bool:
    return os.geteuid() == 0 and sys.platform.startswith("linux")


def _mount_tmpfs(where: Path, options: str) -> bool:
    where.mkdir(parents=True, exist_ok=True)
    ok = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(where)], capture_output=True).returncode
    return ok == 0


def test_a_file_as_run_dir_or_its_parent_is_one_line(tmp_path, capsys):
    cfg = write(tmp_path / "c.yaml", TINY_TAB)
    afile = tmp_path / "afile"
    afile.write_text("x")
    assert "is a file" in one_line_error(capsys, ["train", cfg, "--run-dir", str(afile)])
    assert "Not a directory" in one_line_error(capsys, ["train", cfg, "--run-dir", str(afile / "run")])
    assert "too long" in one_line_error(capsys, ["train", cfg, "--run-dir", str(tmp_path / ("x" * 300))])


def test_a_read_only_directory_is_one_line(tmp_path, capsys):
    cfg = write(tmp_path / "c.yaml", TINY_TAB)
    ro = tmp_path / "ro"
    if _can_mount():  # root ignores file modes: a read-only file system instead
        if not _mount_tmpfs(ro, "ro,size=64k"):
            pytest.skip("cannot mount a read-only tmpfs")
    else:
        ro.mkdir()
        ro.chmod(0o555)
    try:
        err = one_line_error(capsys, ["train", cfg, "--run-dir", str(ro / "run")])
        assert "Read-only file system" in err or "Permission denied" in err
    finally:
        if _can_mount():
            subprocess.run(["umount", str(ro)], check=False)
        else:
            ro.chmod(0o755)


def test_a_full_disk_is_one_line_and_keeps_the_last_checkpoint(tmp_path, capsys, monkeypatch):
    """ENOSPC at the second periodic checkpoint (/dev/full stands for a full disk): the first one survives."""
    import deepcov.runs.checkpoints as runs

    cfg = write(tmp_path / "c.yaml", TINY_TAB)
    run = tmp_path / "run"
    real_fdopen, writes = os.fdopen, []

    def fdopen(fd, mode="r", *args, **kwargs):
        writes.append(fd)
        if len(writes) < 2:
            return real_fdopen(fd, mode, *args, **kwargs)
        os.close(fd)
        return open("/dev/full", mode)  # every write: "No space left on device"

    monkeypatch.setattr(runs.os, "fdopen", fdopen)
    err = one_line_error(capsys, ["train", cfg, "--run-dir", str(run)])
    assert "No space left on device" in err and "step_000000040.pt" in err
    assert load_checkpoint(run / "checkpoints" / "step_000000020.pt")["episode"] == 20
    assert not (run / "checkpoints" / "step_000000040.pt").exists()
    assert not [p.name for p in (run / "checkpoints").iterdir() if p.name.startswith(".")]


@pytest.mark.skipif(not _can_mount(), reason="mounting a tmpfs needs root on Linux")
def test_a_full_tmpfs_keeps_the_previous_file(tmp_path):
    disk = tmp_path / "disk"
    if not _mount_tmpfs(disk, "size=256k"):
        pytest.skip("cannot mount a tmpfs")
    try:
        atomic_save({"x": torch.zeros(10)}, disk / "c.pt")
        with pytest.raises(OSError) as err:
            atomic_save({"x": torch.zeros(1_000_000)}, disk / "c.pt")
        assert err.value.errno == errno.ENOSPC and str(disk / "c.pt") in str(err.value)
        assert torch.equal(torch.load(disk / "c.pt", weights_only=True)["x"], torch.zeros(10))
        assert [p.name for p in disk.iterdir()] == ["c.pt"]
    finally:
        subprocess.run(["umount", str(disk)], check=False)


# ----------------------------------------------------------------- the run directory's lock and temporaries
@pytest.mark.slow
def test_one_process_per_run_dir_and_no_stale_lock(tmp_path, capsys):
    cfg = write(tmp_path / "c.yaml", TINY_TAB)
    run = tmp_path / "run"
    assert main(["train", cfg, "--run-dir", str(run), "settings.episodes=40"]) == 0
    (run / "checkpoint.pt").unlink()
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            f"from deepcov.runs.rundir import RunDir; r = RunDir({str(run)!r}); r.acquire(); "
            "print('held', flush=True); import time; time.sleep(60)",
        ],
        stdout=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        err = one_line_error(capsys, ["train", cfg, "--run-dir", str(run), "--resume", "settings.episodes=40"])
        assert "in use by another deepcov process" in err
    finally:
        holder.kill()  # SIGKILL: no clean-up runs, the kernel drops the lock
        holder.wait()
    assert main(["train", cfg, "--run-dir", str(run), "--resume", "settings.episodes=40"]) == 0


@pytest.mark.slow
def test_temporaries_of_a_killed_write_are_removed_at_the_next_start(tmp_path):
    cfg = write(tmp_path / "c.yaml", TINY_TAB)
    run = tmp_path / "run"
    assert main(["train", cfg, "--run-dir", str(run), "settings.episodes=40"]) == 0
    (run / "checkpoint.pt").unlink()
    stale = [run / ".checkpoint.pt.k1ll3d", run / "checkpoints" / ".step_000000040.pt.x7y8z9"]
    for path in stale:
        path.write_bytes(b"half a checkpoint")
    assert main(["train", cfg, "--run-dir", str(run), "--resume", "settings.episodes=40"]) == 0
    assert not any(p.exists() for p in stale)


# ----------------------------------------------------------------- strict JSON
def test_json_output_is_strict():
    assert (
        jsonio.dumps({"a": float("nan"), "b": [float("inf"), 1.5], "c": None})
        == '{"a": null, "b": [null, 1.5], "c": null}'
    )
    with pytest.raises(ValueError, match="NaN"):
        jsonio.loads('{"a": NaN}')


def test_runs_json_puts_each_row_on_its_own_line_and_parses_back():
    header, runs = {"cases": 2, "table": [{"k": 1}]}, {"1": [{"s": 3}, {"s": 4}], "2": [{"s": 2}]}
    text = jsonio.runs_json(header, runs)
    assert jsonio.loads(text) == {**header, "runs": runs}
    assert '  {"s": 3},' in text.splitlines() and len(text.splitlines()) == 9


def test_command_json_parses_strictly(capsys):
    assert main(["inspect", "--a", "3e38", "--b", "8", "--c", "2", "--json"]) == 0
    jsonio.loads(capsys.readouterr().out)


# ----------------------------------------------------------------- Ctrl-C
def _train_in_background(cfg: str, run: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "deepcov.cli", "train", cfg, "--run-dir", str(run)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )


@pytest.mark.slow
@pytest.mark.parametrize("moment", ["start-up", "learning", "after-checkpoint"])
def test_ctrl_c_during_dqn_training_exits_130_with_the_last_checkpoint_intact(tmp_path, moment):
    cfg = write(tmp_path / "c.yaml", TINY_DQN)
    run = tmp_path / "run"
    proc = _train_in_background(cfg, run)
    try:
        if moment == "start-up":  # the command runs (config.yaml written), the loop has not begun
            deadline = time.time() + 120
            while not (run / "config.yaml").exists() and time.time() < deadline:
                time.sleep(0.01)
        else:
            want = 1 if moment == "learning" else 2
            deadline = time.time() + 120
            while len(list((run / "checkpoints").glob("step_*.pt"))) < want and time.time() < deadline:
                time.sleep(0.02)
            time.sleep(0.15 if moment == "learning" else 0.0)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130, err[-2000:]
    assert "Traceback" not in err and err.strip().splitlines()[-1] == "deepcov: interrupted", err[-2000:]
    if moment != "start-up":
        for path in (run / "checkpoints").glob("step_*.pt"):
            assert load_checkpoint(path)["frames"] > 0
        assert not (run / "checkpoint.pt").exists()
        assert not [p for p in (run / "checkpoints").iterdir() if p.name.startswith(".")]


def _wait_until_mapped(pid: int, library: str, timeout: float = 60.0) -> None:
    """Poll until the process has loaded a shared library whose path holds ``library`` (it is importing it)."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        with open(f"/proc/{pid}/maps") as maps:
            if library in maps.read():
                return
        time.sleep(0.002)
    raise AssertionError(f"{library} never loaded")


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/maps").exists(), reason="needs /proc to see what the process imports")
@pytest.mark.parametrize("importing", ["numpy", "torch"])  # numpy: the package's gymnasium import; torch: the command's
def test_ctrl_c_while_the_command_imports_ends_without_a_traceback(tmp_path, importing):
    """SIGINT while the command imports its libraries, before any config is read. (Python's own start-up,
    before it runs any deepcov code, is out of the package's reach.)"""
    cfg = write(tmp_path / "c.yaml", TINY_DQN)
    proc = _train_in_background(cfg, tmp_path / "run")
    try:
        _wait_until_mapped(proc.pid, {"numpy": "_multiarray_umath", "torch": "libtorch"}[importing])
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130, (proc.returncode, err[-2000:])
    assert "Traceback" not in err and err.strip().splitlines()[-1] == "deepcov: interrupted", err[-2000:]
    assert not (tmp_path / "run").exists()


# ----------------------------------------------------------------- DQN resume
RESUME_DQN = tiny(
    TINY_DQN,
    seed=5,
    world={"shapes": None, "max_steps": 30},
    settings={
        "env": {"observation": "after", "num_envs": 8},
        "collector": {"total_frames": 768, "frames_per_batch": 32, "init_random_frames": 96, "eps_frames": 512},
        "buffer": {"buffer_size": 2048, "batch_size": 32, "checkpoint_buffer": True},
        "optim": {"updates_per_batch": 2},
        "loss": {"n_steps": 3},
        "logger": {
            "val_every_frames": 256,
            "val_cases": 4,
            "figure_every_frames": 100_000,
            "checkpoint_every_frames": 160,
            "log_every_frames": 128,
        },
    },
)


@pytest.mark.slow
@pytest.mark.parametrize("target_update, expert", [("soft", False), ("hard", False), ("soft", True)])
def test_a_killed_dqn_run_resumed_ends_bit_identical_to_an_uninterrupted_one(tmp_path, target_update, expert):
    import shutil

    data = json.loads(json.dumps(RESUME_DQN))
    data["settings"]["loss"].update(target_update=target_update, hard_update_interval=5)
    if expert:  # the oracle's demonstrations, pretraining on them (not again on resume), and the network's own
        # episodes labelled between checkpoints, a few of them dropped by the cap
        data["settings"]["expert"] = {
            "objects": 3,
            "episodes_per_object": 2,
            "dagger_every_frames": 96,
            "pretrain_steps": 5,
            "max_learner_states": 50,
        }
    cfg = write(tmp_path / "c.yaml", data)
    full, cut = tmp_path / "full", tmp_path / "cut"
    assert main(["train", cfg, "--run-dir", str(full)]) == 0
    periodic = sorted((full / "checkpoints").glob("step_*.pt"))
    assert len(periodic) >= 3
    shutil.copytree(full, cut)  # as if killed just after the second periodic checkpoint
    (cut / "checkpoint.pt").unlink()
    for late in sorted((cut / "checkpoints").glob("step_*.pt"))[2:]:
        late.unlink()
    assert main(["train", cfg, "--run-dir", str(cut), "--resume"]) == 0
    a, b = load_checkpoint(full / "checkpoint.pt"), load_checkpoint(cut / "checkpoint.pt")
    assert a["frames"] == b["frames"] == 768
    for part in ("model", "model_last", "loss", "optimizer", "egreedy", "rng"):
        flat_a, flat_b = _flat(a[part]), _flat(b[part])
        assert flat_a.keys() == flat_b.keys(), part
        for key, value in flat_a.items():
            other = flat_b[key]
            same = torch.equal(value, other) if isinstance(value, torch.Tensor) else value == other
            assert same, (part, key)

    def progress(history):  # validations, wall time aside
        return [{k: v for k, v in h.items() if k != "wall_s"} for h in history]

    assert progress(a["history"]) == progress(b["history"])


def _flat(tree, prefix=""):
    """Leaves of nested dicts and lists by dotted path."""
    if isinstance(tree, dict):
        return {k: v for key, sub in tree.items() for k, v in _flat(sub, f"{prefix}{key}.").items()}
    if isinstance(tree, (list, tuple)):
        return {k: v for i, sub in enumerate(tree) for k, v in _flat(sub, f"{prefix}{i}.").items()}
    return {prefix: tree}


def test_a_library_warning_reaches_the_user_as_one_line(monkeypatch, capsys):
    import warnings

    import deepcov.cli.configs as configs_command

    shown = configs_command.run

    def warn_then_run(args):
        warnings.warn("3 cases left out\nthe details", UserWarning, stacklevel=1)
        return shown(args)

    monkeypatch.setattr(configs_command, "run", warn_then_run)
    assert main(["configs"]) == 0
    assert capsys.readouterr().err.strip() == "deepcov: warning: 3 cases left out"
