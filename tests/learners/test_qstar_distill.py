"""benchmarks/qstar_distill.py (its losses, its checkpoint) and seed_ci.py."""

import json
import sys
from pathlib import Path

import pytest
import torch

from deepcov.learners import checkpoint_config
from deepcov.learners.dqn.training import policy_from_checkpoint
from deepcov.runs import shipped
from deepcov.runs.checkpoints import load_checkpoint
from deepcov.sim.world import World

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))

import qstar_distill as qd  # noqa: E402
import seed_ci  # noqa: E402


def test_fit_losses():
    q_star = torch.tensor([[-3.0, -2.0, -2.0, -102.0]])  # two optimal actions, one collision
    uniform = torch.zeros(1, 4)
    favour = torch.tensor([[0.0, 5.0, 5.0, -5.0]])
    # cross-entropy onto the optimal actions: log 2 at best, lower when the logits favour them
    assert qd.fit_loss("policy", favour, q_star, 0.1) < qd.fit_loss("policy", uniform, q_star, 0.1)
    assert qd.fit_loss("policy", torch.tensor([[0.0, 50.0, 50.0, 0.0]]), q_star, 0.1).item() == pytest.approx(
        0.6931, abs=1e-4
    )
    assert qd.fit_loss("q", q_star * 0.1, q_star, 0.1).item() == 0.0  # Q-values on the reward scale


def test_distilled_checkpoint_acts_like_a_dqn_checkpoint(tmp_path, capsys):
    out = tmp_path / "distilled.pt"
    qd.main(
        ["--minutes", "0", "--objects", "2", "--episodes", "4", "--steps", "2", "--val-cases", "4", "--out", str(out)]
    )
    assert "round 1" in capsys.readouterr().out  # one round always runs
    data = load_checkpoint(out)
    config = checkpoint_config(data)
    assert config.settings.env.observation == "plain"
    assert data["distilled"]["target"] == "policy" and data["distilled"]["rounds"] == 1
    assert data["distilled"]["states"] >= 4  # every episode's first state at least
    world = World(config.world, seed=0)
    state = world.reset(batch_size=3)
    actions = policy_from_checkpoint(data, config, world)(world, state)
    assert actions.shape == (3,) and ((actions >= 0) & (actions < world.config.n_actions)).all()


def test_seed_ci_scores_each_checkpoint_and_their_interval(tmp_path, capsys):
    cases = json.loads((ROOT / "deepcov" / "cases" / "heldout.json").read_text())[:3]
    (tmp_path / "cases.json").write_text(json.dumps(cases))
    paths = [str(shipped.CHECKPOINT_DIR / "dqn_plain.pt"), str(shipped.CHECKPOINT_DIR / "dqn_points.pt")]
    seed_ci.main([*paths, "--cases", str(tmp_path / "cases.json")])
    lines = capsys.readouterr().out.splitlines()
    assert [line.split(":")[0] for line in lines[:2]] == paths
    assert lines[2].startswith("success_rate over 2 checkpoints: ") and "[" in lines[2]
    assert lines[3].startswith("ratio_to_optimal over 2 checkpoints: ")
