"""The probe configs/experiments/probes/qstar_distill.py: its losses, its checkpoint (``deepcov stats`` reads it:
tests/cli/test_analysis_cli.py scores checkpoints over seeds)."""

import sys
from pathlib import Path

import pytest
import torch

from deepcov.learners import checkpoint_config
from deepcov.learners.dqn.training import policy_from_checkpoint
from deepcov.runs.checkpoints import load_checkpoint
from deepcov.sim.world import World

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "configs" / "experiments" / "probes"))  # a probe script, not part of the package

import qstar_distill as qd  # noqa: E402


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
