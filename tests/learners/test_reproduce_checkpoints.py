"""The shipped single-object tabular checkpoint is what its config trains, bit for bit."""

import sys
from pathlib import Path

import pytest
import torch

from deepcov.cli import main
from deepcov.learners import checkpoint_config
from deepcov.runs import shipped
from deepcov.runs.checkpoints import load_checkpoint

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))

import make_checkpoints  # noqa: E402


@pytest.mark.slow
def test_paper_single_retrains_to_the_shipped_table(tmp_path, capsys):
    config = ROOT / make_checkpoints.CHECKPOINTS["tabular_single"]
    assert main(["train", str(config), "--run-dir", str(tmp_path / "run")]) == 0
    capsys.readouterr()
    ours, theirs = (
        load_checkpoint(tmp_path / "run" / "checkpoint.pt"),
        load_checkpoint(shipped.checkpoint("tabular_single")),
    )
    # The same run config once validated (settings added since the shipped run take their defaults).
    assert checkpoint_config(ours) == checkpoint_config(theirs)
    assert (ours["episode"], ours["env_steps"], ours["epsilon"]) == (
        theirs["episode"],
        theirs["env_steps"],
        theirs["epsilon"],
    )
    a, b = ours["table"], theirs["table"]
    assert (a["n_states"], a["n_actions"]) == (b["n_states"], b["n_actions"])
    assert torch.equal(a["rows"], b["rows"]) and torch.equal(a["values"], b["values"])  # bit for bit


def test_make_checkpoints_knows_every_shipped_checkpoint(capsys):
    shipped_files = {p.stem for p in shipped.CHECKPOINT_DIR.glob("*.pt")}
    assert shipped_files == set(make_checkpoints.CHECKPOINTS)
    for config in make_checkpoints.CHECKPOINTS.values():
        assert (ROOT / config).is_file()
    assert make_checkpoints.main(["--only", "tabular_single,dqn", "--dry-run"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("deepcov train configs/paper_single.yaml --run-dir") and "checkpoints/dqn.pt" in out[1]
