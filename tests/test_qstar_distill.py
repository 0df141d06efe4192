"""benchmarks/qstar_distill.py (its Q* labels are the oracle's, its oracle episodes optimal) and seed_ci.py."""

import json
import sys
from pathlib import Path

import pytest
import torch

from deepcov import shipped
from deepcov.config import WorldConfig
from deepcov.learners import checkpoint_config
from deepcov.learners.dqn import policy_from_checkpoint
from deepcov.oracle import case_optimal_steps, optimal_q_values
from deepcov.runs import load_checkpoint
from deepcov.world import World

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

import qstar_distill as qd  # noqa: E402
import seed_ci  # noqa: E402


def test_state_q_values_match_the_oracle_q_star():
    world = World(WorldConfig(), seed=3)
    shapes = world.sample_shapes(2)
    tables = qd.OracleTables(world, shapes)
    for i in range(2):
        ref = optimal_q_values(world, shapes[i], gamma=1.0)  # [C, M, A]
        cells, masks, _ = ref.shape
        cell = torch.arange(cells).repeat_interleave(masks)
        mask = torch.arange(masks).repeat(cells)
        q = qd.state_q_values(world, tables, torch.full((cells * masks,), i), cell, mask).double()
        goal = (torch.arange(masks) & tables.targets[i]) == tables.targets[i]  # terminal: optimal_q_values says 0
        keep = torch.isfinite(ref) & ~goal[None, :, None]
        assert keep.sum() > 1_000_000
        torch.testing.assert_close(q.reshape(ref.shape)[keep], ref[keep], rtol=0, atol=0)


def test_oracle_episodes_take_the_fewest_steps():
    """Greedy on the labels (net None, no random actions) covers each case in exactly the oracle's fewest steps."""
    world, twin = World(WorldConfig(), seed=5), World(WorldConfig(), seed=5)
    tables = qd.OracleTables(world, world.sample_shapes(3))
    assert torch.equal(twin.sample_shapes(3), tables.shapes)  # the twin's generator where play starts drawing
    obs, q = qd.play(world, tables, None, "plain", 16, 0.0, 100, torch.Generator().manual_seed(0))
    obj = torch.randint(0, 3, (16,), generator=torch.Generator().manual_seed(0))  # play's draws, replayed
    start = twin.reset(shapes=tables.shapes[obj]).cell
    fewest = case_optimal_steps(twin, tables.shapes[obj], start)
    assert (fewest > 0).sum() >= 12
    steps = torch.where(fewest > 0, fewest, 100)  # a start walled in a pocket plays until the time limit
    assert len(obs) == len(q) == int(steps.sum())  # one labelled state per step taken
    assert obs.shape[1] == 2 + world.config.n_cameras + world.config.n_points + 3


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
    cases = json.loads((ROOT / "benchmarks" / "heldout_cases.json").read_text())[:3]
    (tmp_path / "cases.json").write_text(json.dumps(cases))
    paths = [str(shipped.CHECKPOINT_DIR / "dqn_plain.pt"), str(shipped.CHECKPOINT_DIR / "dqn_points.pt")]
    seed_ci.main([*paths, "--cases", str(tmp_path / "cases.json")])
    lines = capsys.readouterr().out.splitlines()
    assert [line.split(":")[0] for line in lines[:2]] == paths
    assert lines[2].startswith("success_rate over 2 checkpoints: ") and "[" in lines[2]
    assert lines[3].startswith("ratio_to_optimal over 2 checkpoints: ")
