"""The team learner on tiny configs: VDN and independent DQNs beat a random team, checkpoints round-trip and
resume, K = 1 is the single-agent world's learner, the CLI evaluates and compares a team checkpoint."""

from __future__ import annotations

import json

import pytest
import torch
from tiny import tiny

from deepcov.cli import main
from deepcov.learners import load_run_config, policy_for_checkpoint, team, validate_run_config
from deepcov.learners.team import builders as U
from deepcov.runs.checkpoints import load_checkpoint
from deepcov.runs.rundir import RunDir
from deepcov.sim.observations import get_builder
from deepcov.sim.team import TeamWorld, observe, run_team, team_cases
from deepcov.sim.world import World
from deepcov.util.settings import ConfigError

pytestmark = pytest.mark.xdist_group("test_team_learner")

TINY_TEAM = {
    "learner": "team",
    "seed": 3,
    "world": {"shapes": [[8.0, 8.0, 2.0]], "n_points": 5, "max_steps": 30, "agents": 2},
    "settings": {
        "env": {"observation": "after", "num_envs": 16},
        "collector": {"total_frames": 4096, "frames_per_batch": 64, "init_random_frames": 256, "eps_frames": 2048},
        "buffer": {"buffer_size": 8192, "batch_size": 64},
        "optim": {"updates_per_batch": 4, "lr": 0.001},
        "loss": {"gamma": 0.9},
        "model": {"hidden": [64], "head": 16},
        "logger": {"val_every_frames": 4096, "checkpoint_every_frames": 1024, "log_every_frames": 512},
    },
}


def config(**changes):
    return validate_run_config(tiny(TINY_TEAM, **changes))


@pytest.fixture(scope="module", params=["vdn", "independent"])
def trained(request, tmp_path_factory):
    run = RunDir(tmp_path_factory.mktemp(request.param) / "run")
    team.train(config(settings={"loss": {"mixer": request.param}}), run)
    return run


def _cases(world: World, k: int, n: int = 24):
    """n (object, K starts) cases of the tiny world: its one object, starts drawn as the validation draws them."""
    free = world.fixed_objects["free"][0].nonzero().squeeze(1)
    cells = free[torch.randperm(free.numel(), generator=torch.Generator().manual_seed(7))[:n]]
    objects = world.fixed_inputs[0].cpu().double().expand(n, 3)
    return objects, team_cases(world, objects, cells, k, 11)


def _mean_steps_and_success(world, policy, objects, starts):
    t = TeamWorld(world, starts.shape[1])
    out = run_team(t, t.reset(shapes=world.as_objects(objects), start_cells=starts), policy)
    return out["steps"].double().mean().item(), out["success"].double().mean().item()


@pytest.mark.slow
def test_tiny_team_beats_a_random_team(trained):
    data = load_checkpoint(trained.final_checkpoint)
    cfg = validate_run_config(data["config"])
    assert data["learner"] == "team" and data["frames"] >= 4096 and cfg.world.agents == 2
    world = World(cfg.world, seed=0)
    objects, starts = _cases(world, 2)
    gen = torch.Generator().manual_seed(0)

    def random_team(t, state):
        return torch.randint(0, t.config.n_actions, state.cell.shape, generator=gen)

    learned = _mean_steps_and_success(world, team.policy_from_checkpoint(data, cfg, world), objects, starts)
    chance = _mean_steps_and_success(world, random_team, objects, starts)
    assert learned[0] < 0.6 * chance[0] and learned[1] > chance[1], (learned, chance)
    assert set(data["validation"]) == {"success_rate", "mean_steps", "ratio_to_optimal", "collisions"}
    assert data["history"][-1]["ratio_to_optimal"] is None or data["history"][-1]["ratio_to_optimal"] >= 1.0
    assert len(list(trained.checkpoint_dir.glob("step_*.pt"))) == 3  # every 1024 frames before the end
    assert list(trained.root.glob("events.out.tfevents.*"))


@pytest.mark.slow
def test_checkpoint_round_trip_and_resume(trained, tmp_path):
    data = load_checkpoint(trained.final_checkpoint)
    world = World(validate_run_config(data["config"]).world, seed=0)
    policy = policy_for_checkpoint(trained.final_checkpoint, world)  # through the registry, from the file
    cfg = validate_run_config(data["config"])
    net = U.make_network(world, 2, "after", cfg.settings.model.network, [64], 16)
    net.load_state_dict(data["model"])
    objects, starts = _cases(world, 2, 8)
    t = TeamWorld(world, 2)
    state = t.reset(shapes=world.as_objects(objects), start_cells=starts)
    assert torch.equal(policy(t, state), net(observe(world, state, get_builder("after"))).argmax(-1))
    # resume: a run stopped at 2048 frames continues from its last periodic checkpoint to the end
    run = RunDir(tmp_path / "resumed")
    mixer = cfg.settings.loss.mixer
    team.train(config(settings={"loss": {"mixer": mixer}, "collector": {"total_frames": 2048}}), run)
    assert sorted(p.name for p in run.checkpoint_dir.glob("step_*.pt"))[-1] == "step_000001024.pt"
    longer = config(settings={"loss": {"mixer": mixer}, "collector": {"total_frames": 3072}})
    run.final_checkpoint.unlink()
    team.train(longer, RunDir(run.root), resume=True)
    again = load_checkpoint(run.final_checkpoint)
    # from step 1024 (whose history is empty: the 2048 validation came after it), validated at its end
    assert again["frames"] == 3072 and [h["frames"] for h in again["history"]] == [3072]


@pytest.mark.slow
def test_one_agent_is_the_single_agent_worlds_learner(tmp_path):
    """K = 1: the team env's observation is the 2D DQN's, and the greedy team acts the same on the team world and
    on the single-agent world (evaluate and compare play it there)."""
    from deepcov.envs.torchrl_team import CoverageTeamTorchRLEnv
    from deepcov.eval.scoring import run_episodes
    from deepcov.sim.cases import validation_set

    cfg = config(world={"agents": 1}, settings={"collector": {"total_frames": 256}, "optim": {"updates_per_batch": 1}})
    run = RunDir(tmp_path / "one")
    team.train(cfg, run)
    world = World(cfg.world, seed=5)
    env = CoverageTeamTorchRLEnv(world, n_agents=1, num_envs=4, observation="after")
    td = env.reset()
    single = get_builder("after")(world, env.state.agent(world, 0))
    assert torch.equal(td["agents", "observation"][:, 0], single)
    policy = policy_for_checkpoint(run.final_checkpoint, world)
    cases = validation_set(World(cfg.world, seed=0), 8, 5)
    alone = run_episodes(world, policy, cases)
    t = TeamWorld(world, 1)
    out = run_team(t, t.reset(shapes=world.as_objects(cases.objects), start_cells=cases.start_cells[:, None]), policy)
    assert [r["steps"] for r in alone] == out["steps"].tolist()
    assert [r["success"] for r in alone] == out["success"].tolist()


def test_world_agents_is_for_the_team_learner_and_the_grid():
    with pytest.raises(ConfigError, match="world.agents: learner dqn trains one agent"):
        validate_run_config({"learner": "dqn", "world": {"agents": 2}, "settings": {}})
    with pytest.raises(ConfigError, match="need kinematics: grid"):
        validate_run_config({"learner": "team", "world": {"agents": 2, "kinematics": "continuous"}, "settings": {}})
    with pytest.raises(ConfigError, match="action_in needs per-action features"):
        config(settings={"env": {"observation": "plain"}})
    assert config(settings={"env": {"observation": "plain"}, "model": {"network": "mlp"}}).world.agents == 2


@pytest.mark.parametrize("name", ["team2", "experiments/team2_independent", "experiments/team2_rl"])
def test_team_configs_validate(name):
    from pathlib import Path

    root = Path(__file__).resolve().parents[2] / "configs"
    cfg = load_run_config(root / f"{name}.yaml")
    assert cfg.learner == "team" and cfg.world.agents == 2 and cfg.settings.collector.time_limit_s == 1800


@pytest.mark.slow
def test_qmix_and_mlp_train_a_few_frames(tmp_path):
    cfg = config(
        settings={
            "env": {"observation": "plain"},
            "model": {"network": "mlp"},
            "loss": {"mixer": "qmix", "mixing_embed_dim": 8},
            "collector": {"total_frames": 384, "init_random_frames": 64},
            "optim": {"updates_per_batch": 1},
        }
    )
    out = team.train(cfg, RunDir(tmp_path / "qmix"))
    assert out.steps == 384


@pytest.mark.slow
def test_cli_evaluates_and_compares_a_team_checkpoint(trained, tmp_path, capsys):
    world = World(validate_run_config(load_checkpoint(trained.final_checkpoint)["config"]).world, seed=0)
    objects, starts = _cases(world, 2, 6)
    cases = tmp_path / "team.json"
    cases.write_text(json.dumps([dict(a=8.0, b=8.0, c=2.0, start_cells=s) for s in starts.tolist()]))
    ckpt = str(trained.final_checkpoint)
    assert main(["evaluate", "--checkpoint", ckpt, "--cases", str(cases), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["results"]) == 6 and out["summary"]["agents"] == 2 and out["summary"]["policy"].startswith("team")
    for r in out["results"]:
        assert r["optimal_steps"] >= 1 and (not r["success"] or r["steps"] >= r["optimal_steps"])
    assert main(["compare", "--cases", str(cases), "--team", ckpt, "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["rows"]
    assert [r["learner"] for r in rows][1:] == ["greedy team", "random team", "joint optimum"]
    assert rows[0]["checkpoint"] == ckpt and rows[-1]["ratio_to_optimal"] == 1.0
    out = tmp_path / "team.png"
    assert (
        main(
            ["render", "--checkpoint", ckpt, "--a", "8", "--b", "8", "--c", "2"]
            + ["--start-cells"]
            + [str(c) for c in starts[0].tolist()]
            + ["--out", str(out)]
        )
        == 0
    )
    assert out.stat().st_size > 0
    # a team checkpoint on single-agent cases, or on a team of another size: one-line errors
    assert main(["evaluate", "--checkpoint", ckpt, "--shape", "8", "8", "2", "--start-cell", "3"]) == 2
    assert "team cases file" in capsys.readouterr().err
    three = tmp_path / "three.json"
    cells = world.fixed_objects["free"][0].nonzero().squeeze(1)[-3:].tolist()
    three.write_text(json.dumps([dict(a=8.0, b=8.0, c=2.0, start_cells=cells)]))
    assert main(["evaluate", "--checkpoint", ckpt, "--cases", str(three)]) == 2
    assert "a team of 2" in capsys.readouterr().err


def test_shipped_team2_loads_weights_only_and_matches_its_config():
    from pathlib import Path

    from deepcov.learners import checkpoint_config
    from deepcov.runs import shipped

    data = torch.load(shipped.checkpoint("team2"), map_location="cpu", weights_only=True)
    stored = checkpoint_config(data)
    root = Path(__file__).resolve().parents[2]
    assert stored.model_dump() == load_run_config(root / "configs" / "team2.yaml").model_dump()
    world = World(stored.world.random_objects(), seed=0)
    t = TeamWorld(world)  # K from world.agents
    actions = policy_for_checkpoint(data, world)(t, t.reset(batch_size=4))
    assert t.n_agents == 2 and actions.shape == (4, 2)
