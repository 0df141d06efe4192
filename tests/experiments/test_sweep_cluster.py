"""``deepcov sweep --address`` on a real two-node Ray cluster (``ray.cluster_utils.Cluster``, one CPU per node).

A node lost while its trial trains costs a retry, not the trial; a driver killed with SIGKILL is resumed
with ``--resume``; a stale ``~/.ray/auth_token`` beside a cluster without tokens does not turn the
driver's token mode on. The cluster is started once for the module (about 15 s here) and the drivers
are ``deepcov sweep`` processes, as a user runs them; the trials are tiny tabular runs of a few seconds.
"""

import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
import yaml
from tiny import TINY_TABULAR, tiny

import deepcov
from deepcov.experiments.sweep import plan as sweep

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("test_sweep_cluster")]

ROOT = Path(deepcov.__file__).resolve().parents[1]  # this checkout: the cluster's workers import it
# Long enough that both nodes are training when the first periodic checkpoints appear (about 3 s a trial).
LONG = tiny(TINY_TABULAR, settings={"episodes": 1200, "checkpoint_every": 100, "val_every": 600})


@pytest.fixture(scope="module")
def cluster():
    """A head and a worker node, one CPU each, without token authentication; yields (cluster, worker node)."""
    pytest.importorskip("ray")
    from ray.cluster_utils import Cluster

    temp = tempfile.mkdtemp(prefix="dcr", dir="/tmp")  # Ray's socket paths must stay short
    env = {
        "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep),
        "RAY_AUTH_MODE": "disabled",  # a cluster without tokens, whatever an earlier local ray.init set here
        "RAY_health_check_period_ms": "1000",  # a lost node is declared dead in seconds
        "RAY_health_check_failure_threshold": "3",
    }
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        from deepcov.experiments.sweep.tune import retry_ray_start

        def start():
            c = Cluster(initialize_head=True, head_node_args=dict(num_cpus=1, include_dashboard=False, temp_dir=temp))
            try:
                return c, c.add_node(num_cpus=1)
            except Exception:
                with contextlib.suppress(Exception):
                    c.shutdown()
                raise

        c, worker = retry_ray_start(start, what="a two-node Ray cluster")
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    yield c, worker
    c.shutdown()
    shutil.rmtree(temp, ignore_errors=True)


def driver_env(home: Path) -> dict:
    """The environment of a ``deepcov sweep`` driver: this checkout, a HOME of its own, no auth mode set."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("RAY_AUTH")}
    env.update(HOME=str(home), PYTHONPATH=str(ROOT))
    return env


def start_sweep(args: list[str], home: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "deepcov.cli", "sweep", *args],
        env=driver_env(home),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def periodic_checkpoints(out: Path) -> list[Path]:
    return sorted(out.glob("trials/*/checkpoints/step_*.pt"))


def wait_for(condition, timeout_s: float, what: str, driver: subprocess.Popen):
    """Poll ``condition`` until it holds; on a timeout, or a driver that ended first, fail with its stderr."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        found = condition()
        if found:
            return found
        if driver.poll() is not None:
            break
        time.sleep(0.2)
    driver.kill()
    _, stderr = driver.communicate()
    raise AssertionError(f"waiting for {what}: driver exit {driver.returncode}: {stderr[-1500:]}")


@pytest.fixture(scope="module")
def lost_node(cluster, tmp_path_factory):
    """4 trials with --address; the worker node is removed once both nodes train (each trial has written a
    periodic checkpoint). The driver's HOME holds a stale ~/.ray/auth_token (this cluster uses none)."""
    c, worker = cluster
    root = tmp_path_factory.mktemp("lost")
    home = root / "home"
    (home / ".ray").mkdir(parents=True)
    (home / ".ray" / "auth_token").write_text("0123456789abcdef0123456789abcdef")  # left by an earlier ray start
    cfg = root / "cfg.yaml"
    cfg.write_text(yaml.safe_dump(LONG))
    out = root / "out"
    started = time.perf_counter()
    driver = start_sweep([str(cfg), "--out", str(out), "--seeds", "4", "--address", c.address, "--json"], home)
    try:
        wait_for(lambda: len({p.parent.parent for p in periodic_checkpoints(out)}) >= 2, 300, "2 trials", driver)
        c.remove_node(worker, allow_graceful=False)
        stdout, stderr = driver.communicate(timeout=400)
    finally:
        driver.kill()
    return out, cfg, driver.returncode, stdout, stderr, time.perf_counter() - started, worker.node_id


def test_a_lost_node_costs_a_retry_not_a_trial(lost_node):
    out, cfg, code, stdout, stderr, seconds, lost_id = lost_node
    assert code == 0, stderr[-2000:]
    summary = json.loads(stdout.strip().splitlines()[-1])
    assert summary == json.loads((out / "summary.json").read_text())
    trials = summary["trials"]
    assert [t["name"] for t in trials] == [f"{i:03d}_seed{i + 1}" for i in range(4)]
    for t in trials:
        assert "error" not in t and 0 <= t["validation"]["success_rate"] <= 1
        assert (out / t["checkpoint"]).is_file() and t["wall_s"] > 0
        assert t["node_id"] and t["node_id"] != lost_id  # every trial ended on the node that stayed
    retried = [t for t in trials if t["retries"]]
    assert retried, trials
    print(f"lost-node sweep: {seconds:.1f} s; retried {[t['name'] for t in retried]}")


def test_a_retried_trial_ends_as_an_uninterrupted_run(lost_node, tmp_path):
    import torch

    from deepcov.experiments.training import run_training
    from deepcov.learners import load_run_config
    from deepcov.learners.tabular.training import dense_table
    from deepcov.runs.checkpoints import load_checkpoint

    out, cfg, *_ = lost_node
    trial = next(t for t in json.loads((out / "summary.json").read_text())["trials"] if t["retries"])
    run_training(load_run_config(cfg, [f"seed={trial['seed']}"]), tmp_path / "run")
    swept, plain = load_checkpoint(out / trial["checkpoint"]), load_checkpoint(tmp_path / "run" / "checkpoint.pt")
    assert torch.equal(dense_table(swept["table"]), dense_table(plain["table"]))
    assert swept["validation"] == plain["validation"]


def test_a_stale_token_beside_a_cluster_without_tokens(lost_node):
    out, _, code, stdout, stderr, *_ = lost_node
    assert code == 0 and "interrupted" not in stderr  # the driver did not turn token mode on from the file


def test_a_forced_mode_that_differs_from_the_clusters_fails_in_one_line(cluster, monkeypatch):
    from deepcov.experiments.sweep.tune import cluster_uses_tokens, match_authentication

    c, _ = cluster
    assert cluster_uses_tokens(c.address) is False
    monkeypatch.setenv("RAY_AUTH_MODE", "token")
    with pytest.raises(sweep.SweepError, match="uses no token authentication but RAY_AUTH_MODE=token") as err:
        match_authentication(c.address)
    assert "\n" not in str(err.value)


def test_a_killed_driver_resumes_only_unfinished_trials(cluster, lost_node, tmp_path):
    c, _ = cluster  # one node left after the lost-node sweep: trials run one after another
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text(yaml.safe_dump(LONG))
    out = tmp_path / "out"
    args = [str(cfg), "--out", str(out), "--seeds", "2", "--address", c.address]
    started = time.perf_counter()
    driver = start_sweep(args, tmp_path)
    try:
        summary_path = out / "summary.json"
        ended = lambda: summary_path.is_file() and json.loads(summary_path.read_text())["trials"]  # noqa: E731
        wait_for(ended, 300, "a trial", driver)
        wait_for(lambda: list(out.glob("trials/001_*/checkpoints/step_*.pt")), 120, "a checkpoint", driver)
        os.kill(driver.pid, signal.SIGKILL)
        driver.wait(timeout=30)
    finally:
        driver.kill()
    before = json.loads(summary_path.read_text())
    assert [t["name"] for t in before["trials"]] == ["000_seed1"]
    first = out / before["trials"][0]["checkpoint"]
    stamp = first.stat().st_mtime_ns
    resumed = subprocess.run(
        [sys.executable, "-m", "deepcov.cli", "sweep", *args, "--resume", "--json"],
        env=driver_env(tmp_path),
        capture_output=True,
        text=True,
        timeout=400,
    )
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    after = json.loads(resumed.stdout.strip().splitlines()[-1])
    assert [t["name"] for t in after["trials"]] == ["000_seed1", "001_seed2"]
    assert after["trials"][0] == before["trials"][0] and first.stat().st_mtime_ns == stamp  # not trained again
    assert after["trials"][1]["validation"] is not None and (out / after["trials"][1]["checkpoint"]).is_file()
    print(f"driver kill and resume: {time.perf_counter() - started:.1f} s")
