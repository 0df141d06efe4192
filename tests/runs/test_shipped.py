"""What ships: live configs headed by what they make, nameable checkpoints, configs and cases, and a
wheel that carries them and works from another directory."""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
import venv
from pathlib import Path

import pytest
import yaml

import deepcov
from deepcov.runs import shipped

ROOT = Path(__file__).resolve().parents[2]


def _make_checkpoints():
    spec = importlib.util.spec_from_file_location("make_checkpoints", ROOT / "benchmarks" / "make_checkpoints.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _header(path: Path) -> dict[str, str]:
    """The ``# Key: value`` lines a config starts with."""
    out = {}
    for line in path.read_text().splitlines():
        if not line.startswith("#"):
            break
        key, sep, value = line[1:].strip().partition(": ")
        if sep and key in ("Makes", "Train"):
            out[key] = value
    return out


def test_every_live_config_says_what_it_makes_as_make_checkpoints_does():
    made = {Path(config).stem: name for name, config in _make_checkpoints().CHECKPOINTS.items()}
    live = sorted(p.stem for p in (ROOT / "configs").glob("*.yaml"))
    assert live == sorted(made), "configs/ holds the live configs only (past ones: configs/experiments/)"
    for stem, name in made.items():
        header = _header(ROOT / "configs" / f"{stem}.yaml")
        assert header.get("Makes", "").startswith(f"deepcov/checkpoints/{name}.pt "), stem
        assert f"--only {name})" in header["Makes"], stem
        assert header.get("Train", "").startswith(f"deepcov train configs/{stem}.yaml --run-dir runs/{name}"), stem
        assert yaml.safe_load((ROOT / "configs" / f"{stem}.yaml").read_text())["learner"] in (
            "tabular",
            "tabular3d",
            "dqn",
            "dqn3d",
            "team",
            "td3",
        )


def test_names_resolve_to_the_shipped_files_from_any_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert shipped.resolve_checkpoint("dqn") == shipped.CHECKPOINT_DIR / "dqn.pt"
    assert shipped.resolve_checkpoint("checkpoints/dqn.pt") == shipped.CHECKPOINT_DIR / "dqn.pt"  # the old spelling
    assert shipped.resolve_config("paper_single") == shipped.CONFIG_DIR / "paper_single.yaml"
    assert shipped.resolve_cases("families/star") == shipped.CASES_DIR / "families" / "star.json"
    assert shipped.resolve_checkpoint("nothing") == Path("nothing")  # not shipped: used as given, reported later
    (tmp_path / "dqn").write_text("mine")
    assert shipped.resolve_checkpoint("dqn") == Path("dqn")  # a file that exists wins over a shipped name
    assert set(shipped.checkpoint_names()) == set(_make_checkpoints().CHECKPOINTS)
    assert {"heldout", "bell_8_8_2", "families/star"} <= set(shipped.case_names())


def test_load_policy_plays_the_shipped_dqn():
    from deepcov.sim.policies import rollout

    policy = deepcov.load_policy("dqn")
    out = rollout(policy.world, policy, policy.world.reset(batch_size=8))
    assert out["success"].all() and policy.config.learner == "dqn"


def test_earlier_module_paths_import_with_a_warning():
    sys.modules.pop("deepcov.world", None)
    with pytest.warns(DeprecationWarning, match="deepcov.world moved to deepcov.sim.world"):
        from deepcov.world import World
    from deepcov.sim.world import World as Now

    assert World is Now


@pytest.mark.slow
def test_the_wheel_carries_its_weights_and_runs_from_another_directory(tmp_path):
    """Build the wheel from a copy of the source, install it alone into a fresh virtual environment (its
    dependencies lent by this one's site-packages), then use it from an empty directory."""
    src = tmp_path / "src"
    patterns = shutil.ignore_patterns("__pycache__", "*.egg-info")
    top = {".venv", ".git", "runs", "build", "dist", "site"}  # at the top only: deepcov/runs is the package's

    def ignore(folder, names):
        return set(patterns(folder, names)) | (top & set(names) if Path(folder) == ROOT else set())

    shutil.copytree(ROOT, src, symlinks=True, ignore=ignore)
    wheels = tmp_path / "wheels"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(wheels), str(src)],
        check=True,
    )
    (wheel,) = wheels.glob("deepcov-*.whl")
    assert wheel.stat().st_size < 25 * 2**20, f"the wheel is {wheel.stat().st_size / 2**20:.1f} MB"
    env = tmp_path / "env"
    venv.create(env, with_pip=True)
    python = env / "bin" / "python"
    site = subprocess.run(
        [str(python), "-c", "import site; print(site.getsitepackages()[0])"], capture_output=True, text=True, check=True
    ).stdout.strip()
    here = next(p for p in map(Path, sys.path) if (p / "torch").is_dir())  # this environment's dependencies
    (Path(site) / "deps.pth").write_text(str(here) + "\n")  # a path in a .pth: its own .pth files are not run
    subprocess.run([str(python), "-m", "pip", "install", "-q", "--no-deps", "--no-index", str(wheel)], check=True)
    work = tmp_path / "elsewhere"
    work.mkdir()
    run_env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}

    def run(*args):
        return subprocess.run(args, cwd=work, env=run_env, capture_output=True, text=True, timeout=300)

    where = run(str(python), "-c", "import deepcov, sys; print(deepcov.__file__)")
    assert where.returncode == 0 and str(env) in where.stdout, where.stderr
    out = run(
        str(env / "bin" / "deepcov"),
        "evaluate",
        "--checkpoint",
        "dqn",
        "--shape",
        "8",
        "8",
        "2",
        "--start-cell",
        "95",
        "--json",
    )
    assert out.returncode == 0, out.stderr
    assert '"success": true' in out.stdout
    gym = run(
        str(python),
        "-c",
        "import gymnasium, deepcov; e = gymnasium.make('deepcov/Coverage-v0', "
        "observation='points'); o, _ = e.reset(seed=0); print(o.shape)",
    )
    assert gym.returncode == 0 and gym.stdout.strip() == "(43,)", gym.stderr
    listed = run(str(python), "-c", "from deepcov.runs import shipped; print(shipped.config_names())")
    assert "paper_single" in listed.stdout, listed.stderr
