"""The DQN learner on tiny configs: learning, checkpoints, resume, evaluation, config errors."""

import json

import pytest
import torch
from tiny import TINY_DQN, tiny

from deepcov.cli import main
from deepcov.eval.scoring import run_episodes, summarize
from deepcov.figures.render import read_scalars
from deepcov.learners import dqn, load_run_config, validate_run_config
from deepcov.runs.checkpoints import load_checkpoint
from deepcov.runs.rundir import RunDir
from deepcov.sim.cases import validation_set
from deepcov.sim.policies import random_policy
from deepcov.sim.world import World, WorldConfig
from deepcov.util.settings import ConfigError

# one xdist worker runs this module, so its module-scoped fixtures are built once (--dist loadgroup)
pytestmark = pytest.mark.xdist_group("test_dqn")

TINY = tiny(
    TINY_DQN,
    drop=("settings.model.head",),
    settings={
        "collector": {"total_frames": 8192, "init_random_frames": 512, "eps_frames": 2048},
        "buffer": {"batch_size": 64, "checkpoint_buffer": True},
        "optim": {"updates_per_batch": 4, "lr": 0.001},
        "loss": {"gamma": 0.9},
        "model": {"hidden": [64]},
        "logger": {
            "val_every_frames": 8192,
            "val_cases": 16,
            "figure_every_frames": 8192,
            "checkpoint_every_frames": 1024,
            "log_every_frames": 512,
        },
    },
)


def tiny(**groups):
    """TINY with some settings changed: ``tiny(collector={"total_frames": 1024})``."""
    data = json.loads(json.dumps(TINY))
    for group, values in groups.items():
        data["settings"].setdefault(group, {}).update(values)
    return validate_run_config(data)


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    run = RunDir(tmp_path_factory.mktemp("dqn") / "run")
    dqn.train(tiny(), run)
    return run


@pytest.mark.slow
def test_tiny_training_improves_on_random(trained):
    data = load_checkpoint(trained.final_checkpoint)
    assert data["learner"] == "dqn" and data["frames"] >= 8192
    config = validate_run_config(data["config"])
    world = World(config.world, seed=0)
    cases = validation_set(world, 32, 99)

    def steps_and_success(policy):
        results = run_episodes(world, policy, cases)
        return sum(r["steps"] for r in results) / len(results), summarize(results)["success_rate"]

    learned = steps_and_success(dqn.policy_from_checkpoint(data, config, world))
    chance = steps_and_success(random_policy(torch.Generator().manual_seed(0)))
    assert learned[0] < 0.6 * chance[0]  # mean steps over all episodes, failures counted at max_steps
    assert learned[1] > chance[1]
    assert data["history"] and "ratio_to_optimal" in data["history"][-1]
    assert set(data["validation"]) == {"success_rate", "mean_steps", "ratio_to_optimal", "collisions"}
    assert list(trained.root.glob("events.out.tfevents.*"))
    assert len(list(trained.checkpoint_dir.glob("step_*.pt"))) == 7  # every 1024 frames before the end


@pytest.mark.slow
def test_same_seed_same_run(tmp_path):
    runs = []
    for name in ("a", "b"):
        run = RunDir(tmp_path / name)
        config = tiny(
            collector={"total_frames": 1024, "init_random_frames": 256}, logger={"checkpoint_every_frames": 10_000}
        )
        dqn.train(config, run)
        runs.append(load_checkpoint(run.final_checkpoint)["model"])
    for key in runs[0]:
        assert torch.equal(runs[0][key], runs[1][key]), key


@pytest.mark.slow
def test_resume_continues_from_latest_checkpoint(trained, tmp_path):
    run = RunDir(tmp_path / "run")
    config = tiny(collector={"total_frames": 2048})
    # stands for a run cut short: its periodic checkpoint at 1024...
    dqn.train(tiny(collector={"total_frames": 1536}), run)
    latest = load_checkpoint(run.latest_checkpoint())
    assert latest["frames"] == 1024 and "buffer" in latest
    run.final_checkpoint.unlink()
    dqn.train(config, run, resume=True)  # ...resumed from there up to 2048
    final = load_checkpoint(run.final_checkpoint)
    assert final["frames"] == 2048
    assert final["egreedy"]["eps"] < latest["egreedy"]["eps"]
    assert [h["frames"] for h in final["history"]][-1] == 2048


@pytest.mark.parametrize(
    "override, message",
    [
        ("settings.collector.frames_per_batch=100", "not a multiple of env.num_envs"),
        ("settings.env.observation=pixels", "observation"),
        ("settings.loss.gamma=1.5", "gamma"),
        ("settings.no_such_key=1", "no_such_key"),
        ("settings.collector.eps_end=2", "eps_end"),
        ("settings.env.observation=plain", "action_in needs per-action features"),
        ("settings.lr=0.1", "settings.lr: moved to settings.optim.lr"),  # an old ungrouped key
        ("settings.optim.gamma=0.9", "settings.optim.gamma: moved to settings.loss.gamma"),  # the wrong group
        ("settings.prioritized=true", "unknown key settings.prioritized"),  # gone: it could only raise here
    ],
)
def test_config_errors_are_one_line(tmp_path, override, message):
    path = tmp_path / "c.yaml"
    path.write_text(json.dumps(TINY))
    with pytest.raises(ConfigError, match=message) as err:
        load_run_config(path, [override])
    assert "\n" not in str(err.value)


@pytest.mark.slow
def test_evaluate_command_runs_a_dqn_checkpoint(trained, tmp_path, capsys):
    cases = tmp_path / "cases.json"
    cases.write_text(json.dumps([{"a": 8, "b": 8, "c": 2, "start_cell": c} for c in (0, 9, 90, 99)]))
    assert main(["evaluate", "--checkpoint", str(trained.final_checkpoint), "--cases", str(cases), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["summary"]["learner"] == "dqn" and len(out["results"]) == 4
    assert set(out["results"][0]) == {"steps", "success", "collisions", "covered", "optimal_steps", "ratio_to_optimal"}


def test_dqn_config_file_validates():
    config = load_run_config("configs/dqn_random.yaml")
    assert config.learner == "dqn" and config.world.shapes is None
    assert isinstance(config.settings, dqn.DQNSettings)


@pytest.mark.slow
def test_training_writes_its_learning_curve_png(trained):
    png = trained.root / "learning_curve.png"
    assert png.is_file() and png.stat().st_size > 10_000


@pytest.mark.slow
def test_plain_dqn_target_and_compact_buffer_train(tmp_path):
    run = RunDir(tmp_path / "single")
    config = tiny(
        loss={"double_dqn": False},
        collector={"total_frames": 1024, "init_random_frames": 256},
        logger={"checkpoint_every_frames": 512},
    )
    dqn.train(config, run)
    data = load_checkpoint(run.final_checkpoint)
    assert data["frames"] == 1024 and data["wall_s"] > 0
    stored = load_checkpoint(run.latest_checkpoint())["buffer"]

    def keys(d):
        return [k for key, v in d.items() for k in [key, *(keys(v) if isinstance(v, dict) else [])]]

    assert "observation_bits" in keys(stored) and "observation" not in keys(stored)


@pytest.mark.parametrize(
    "observation, network",
    [
        ("plain", "dueling"),
        ("points", "mlp"),
        ("after_points", "action_in"),
        ("plain", "point_set"),
        ("points", "point_set"),
    ],
)
@pytest.mark.slow
def test_every_observation_kind_trains_through_the_compact_buffer(tmp_path, observation, network):
    """Learning updates run for each kind (plain stores no counts: an empty part of the compact buffer)."""
    run = RunDir(tmp_path / "run")
    config = tiny(
        env={"observation": observation, "num_envs": 8},
        model={"hidden": [32], "network": network},
        collector={"total_frames": 512, "init_random_frames": 128},
        logger={"val_every_frames": 512, "val_cases": 4, "checkpoint_every_frames": 512},
    )
    dqn.train(config, run)
    data = load_checkpoint(run.final_checkpoint)
    assert data["frames"] == 512 and data["config"]["settings"]["env"]["observation"] == observation


@pytest.mark.slow
@pytest.mark.parametrize("frames", [0, 2560, 12800, 25000, 60000])
def test_epsilon_in_closed_form_matches_torchrl_steps(frames):
    """``_anneal`` sets the epsilon that ``EGreedyModule.step`` reaches one frame at a time (float32 drift aside)."""
    from torchrl.data import Categorical
    from torchrl.modules import EGreedyModule

    from deepcov.learners.dqn.training import _anneal

    stepped, closed = (EGreedyModule(Categorical(45), 1.0, 0.02, 25000) for _ in range(2))
    stepped.step(frames)
    _anneal(closed, frames)
    expected = max(0.02, 1.0 - 0.98 * frames / 25000)
    assert closed.eps.item() == pytest.approx(expected, abs=1e-6)
    assert stepped.eps.item() == pytest.approx(expected, abs=1e-3)


@pytest.mark.slow
def test_oracle_demonstrations_teach_the_optimal_actions(tmp_path):
    """With the large-margin loss alone mattering (a large weight), its logged value falls as training goes on."""
    run = RunDir(tmp_path / "run")
    config = tiny(
        env={"observation": "plain", "num_envs": 16},
        model={"hidden": [64], "network": "dueling", "normalize": True},
        collector={"total_frames": 4096, "init_random_frames": 256},
        expert={"objects": 2, "episodes_per_object": 8, "weight": 10.0, "batch_size": 64},
        logger={"val_every_frames": 4096, "val_cases": 4, "checkpoint_every_frames": 4096, "log_every_frames": 512},
    )
    dqn.train(config, run)
    steps, values = read_scalars(run.root)["losses/expert_margin_loss"]
    assert len(steps) >= 6 and values[-1] < 0.5 * values[0]


def test_pretraining_ranks_the_oracles_actions_first():
    """DQfD's pretraining on the large-margin loss alone: the greedy action becomes an optimal one on most of the
    demonstrated states (an untrained network picks one on few), and the margin loss falls."""
    from deepcov.learners.dqn.expert import Demonstrations, margin_loss, pretrain
    from deepcov.learners.dqn.settings import ExpertSettings

    torch.manual_seed(0)
    demos = Demonstrations(World(WorldConfig(), seed=3), "plain", 4, torch.Generator().manual_seed(0))
    demos.demonstrate(8, 0.2, 40)
    obs, optimal = demos.states()
    net = torch.nn.Sequential(torch.nn.Linear(21, 128), torch.nn.ReLU(), torch.nn.Linear(128, 45))

    def scores():
        with torch.no_grad():
            q = net(obs)
        hit = optimal.gather(1, q.argmax(1, keepdim=True)).float().mean().item()
        return hit, margin_loss(q, optimal, 0.1).item()

    (hit0, loss0), seconds = scores(), pretrain(net, demos, ExpertSettings(pretrain_steps=300, batch_size=64), 1e-3, 0)
    hit, loss = scores()
    assert seconds > 0 and hit0 < 0.5 < 0.8 < hit and loss < 0.5 * loss0


@pytest.mark.parametrize(
    "world, message",
    [
        ({"kinematics": "continuous", "shapes": None}, "needs world.kinematics grid"),
        ({"shapes": None, "families": {"bell": 1, "box": 1}}, "needs bells or fixed objects"),
    ],
)
def test_demonstrations_need_the_oracle_and_bells(world, message):
    data = json.loads(json.dumps(TINY))
    data["world"].update(world)
    data["settings"]["expert"] = {"objects": 4}
    with pytest.raises(ValueError, match=message):
        dqn.check_run(validate_run_config(data))
