"""One network for teams of every size: a tiny run with the nearest-teammates encoding, the split demonstrator of
two sizes and a validation of both; its checkpoint evaluated at two team sizes and at one camera by the CLI; the
settings that cannot mix sizes and a fixed-size checkpoint given another size refused in one line."""

from __future__ import annotations

import json

import pytest
import torch
from test_team_learner import _cases, config

from deepcov.cli import main
from deepcov.learners import team
from deepcov.learners.team.sizes import SizedDemonstrations
from deepcov.runs.checkpoints import load_checkpoint
from deepcov.runs.rundir import RunDir
from deepcov.sim.world import World
from deepcov.util.settings import ConfigError

pytestmark = pytest.mark.xdist_group("test_team_learner")

MIXED = {
    "world": {"agents": 3},
    "settings": {
        "env": {"teammates": "nearest", "team_sizes": [2, 3]},
        "collector": {"total_frames": 384, "init_random_frames": 128},
        "optim": {"updates_per_batch": 1},
        "logger": {"val_every_frames": 384, "val_cases": 8},
        "expert": {
            "labeller": "split",
            "objects": 1,
            "episodes_per_object": 4,
            "pretrain_steps": 10,
            "batch_size": 16,
            "dagger_every_frames": 128,
        },
    },
}


@pytest.fixture(scope="module")
def mixed(tmp_path_factory):
    run = RunDir(tmp_path_factory.mktemp("sizes") / "run")
    team.train(config(**MIXED), run)
    return run


def test_a_tiny_run_learns_from_two_team_sizes_and_validates_both(mixed):
    data = load_checkpoint(mixed.final_checkpoint)
    assert data["frames"] == 384
    last = data["history"][-1]
    for k in (2, 3):
        assert 0 <= last[f"k{k}/success_rate"] <= 1  # each size's own validation beside the mean
    assert last["success_rate"] == pytest.approx((last["k2/success_rate"] + last["k3/success_rate"]) / 2)
    demos = data["demonstrations"]
    assert demos["turn"] == 3 and len(demos["parts"]) == 2  # DAgger at 128, 256, 384 frames, the sizes in turn
    assert [p["learner_plays"] for p in demos["parts"]] == [2, 1]


def test_the_sizes_share_one_pool_of_solved_objects():
    world = World(config(**MIXED).world, seed=0)
    demos = SizedDemonstrations(world, [1, 2, 4], "after", 1, torch.Generator().manual_seed(0))
    assert all(part.tables is demos.parts[0].tables for part in demos.parts)
    assert [part.team.n_agents for part in demos.parts] == [1, 2, 4]
    assert demos.demonstrate(2, 0.0, 30) == sum(len(part.states()[0]) for part in demos.parts) > 0


def test_one_checkpoint_evaluates_teams_of_two_sizes_and_one_camera(mixed, tmp_path, capsys):
    world = World(config(**MIXED).world, seed=0)
    ckpt = str(mixed.final_checkpoint)
    objects, starts = _cases(world, 4, 5)
    for k in (2, 4):  # 4: a size it never trained on
        cases = tmp_path / f"team{k}.json"
        cases.write_text(json.dumps([dict(a=8.0, b=8.0, c=2.0, start_cells=s[:k]) for s in starts.tolist()]))
        assert main(["evaluate", "--checkpoint", ckpt, "--cases", str(cases), "--json"]) == 0
        summary = json.loads(capsys.readouterr().out)["summary"]
        assert summary["agents"] == k and summary["episodes"] == 5 and "any size" in summary["policy"]
    cell = str(starts[0, 0].item())
    assert main(["evaluate", "--checkpoint", ckpt, "--shape", "8", "8", "2", "--start-cell", cell, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["summary"]["episodes"] == 1
    cases = tmp_path / "team2.json"
    assert main(["evaluate", "--checkpoint", ckpt, "--cases", str(cases), "--search", "beam:2", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["summary"]["search"] == "beam:2"


def test_a_fixed_size_checkpoint_refuses_another_size_in_one_line(capsys):
    assert main(["evaluate", "--checkpoint", "team2", "--cases", "team_heldout3"]) == 2
    err = capsys.readouterr().err.strip()
    assert "a team of 2, the cases give 3" in err and len(err.splitlines()) == 1


def test_settings_that_cannot_mix_sizes_are_refused():
    with pytest.raises(ConfigError, match="env.teammates nearest"):
        config(settings={"env": {"team_sizes": [2, 3]}})
    with pytest.raises(ConfigError, match="distinct sizes"):
        config(settings={"env": {"teammates": "nearest", "team_sizes": [2, 2]}})
    joint = config(settings={"env": {"teammates": "nearest", "team_sizes": [2]}, "expert": {"objects": 1}})
    with pytest.raises(ValueError, match="labelled by expert.labeller split"):
        team.check_run(joint)


def test_the_shipped_teams_loads_weights_only_and_plays_every_size():
    from deepcov.learners import checkpoint_config, policy_for_checkpoint
    from deepcov.runs import shipped

    data = torch.load(shipped.checkpoint("teams"), map_location="cpu", weights_only=True)
    config = checkpoint_config(data)
    assert config.settings.env.teammates == "nearest" and config.settings.env.team_sizes == [2, 3, 4]
    policy = policy_for_checkpoint(data, World(config.world, seed=0))
    assert all(policy.plays(k) for k in (1, 2, 3, 4))
