"""One metrics vocabulary for every learner: a tiny run of each, read back from its event files."""

from __future__ import annotations

import numpy as np
import pytest
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
from tensorboard.plugins.hparams import plugin_data_pb2

from deepcov.eval.scoring import better, summarize
from deepcov.experiments.training import run_training, summary_line
from deepcov.learners import load_run_config
from deepcov.runs import metrics

# one xdist worker runs this module, so its module-scoped fixtures are built once (--dist loadgroup)
pytestmark = pytest.mark.xdist_group("test_metrics")

VOCABULARY = {metrics.EPISODIC_RETURN, metrics.EPISODIC_LENGTH, metrics.SPS, metrics.EPSILON, *metrics.VALIDATION}
TINY = {
    "tabular": (
        "configs/paper_single.yaml",
        ["settings.episodes=60", "settings.val_every=20", "settings.checkpoint_every=1000", "world.n_points=5"],
    ),
    "dqn": (
        "configs/dqn_random.yaml",
        [
            "settings.collector.total_frames=512",
            "settings.collector.init_random_frames=128",
            "settings.collector.frames_per_batch=128",
            "settings.env.num_envs=16",
            "settings.logger.val_cases=4",
            "settings.model.hidden=[16]",
            "settings.model.head=8",
            "settings.optim.updates_per_batch=1",
            "settings.buffer.batch_size=32",
            "settings.logger.log_every_frames=128",
            "settings.logger.val_every_frames=256",
            "world.max_steps=10",
        ],
    ),
}


@pytest.fixture(scope="module", params=sorted(TINY))
def run(request, tmp_path_factory):
    path, overrides = TINY[request.param]
    run_dir = tmp_path_factory.mktemp(request.param) / "run"
    result = run_training(load_run_config(path, overrides), run_dir)
    acc = EventAccumulator(str(run_dir), size_guidance={"scalars": 0, "tensors": 0})
    acc.Reload()
    return request.param, run_dir, result, acc


def test_the_vocabulary_is_logged_against_environment_steps(run):
    learner, run_dir, result, acc = run
    tags = set(acc.Tags()["scalars"])
    assert VOCABULARY <= tags, VOCABULARY - tags
    if learner == "dqn":
        assert {"losses/td_loss", "losses/q_values"} <= tags
    # every point lies on the environment-step axis of the run, the last validation at its end
    for tag in VOCABULARY:
        steps = [e.step for e in acc.Scalars(tag)]
        assert steps == sorted(steps) and 0 < steps[0] and steps[-1] <= result["steps"], tag
    assert acc.Scalars("validation/success_rate")[-1].step == result["steps"]
    if learner == "tabular":  # episodes end on the steps episodes.npz records
        ends = set(np.load(run_dir / "episodes.npz")["env_step"].tolist())
        assert {e.step for e in acc.Scalars(metrics.EPISODIC_RETURN)} <= ends
        assert result["steps"] in ends
    else:  # one point per collector batch of 128 frames
        assert all(e.step % 128 == 0 for e in acc.Scalars(metrics.SPS))
    # the event files lie in the run directory itself
    assert list(run_dir.glob("events.out.tfevents.*"))
    assert not [p for p in run_dir.rglob("events.out.tfevents.*") if p.parent != run_dir]


def test_hparams_hold_the_settings_and_the_final_validation(run):
    learner, _, result, acc = run
    content = acc.PluginTagToContent("hparams")
    assert set(content) == {"_hparams_/experiment", "_hparams_/session_start_info", "_hparams_/session_end_info"}
    experiment = plugin_data_pb2.HParamsPluginData.FromString(content["_hparams_/experiment"]).experiment
    assert {m.name.tag for m in experiment.metric_infos} == set(metrics.FINAL)
    start = plugin_data_pb2.HParamsPluginData.FromString(content["_hparams_/session_start_info"]).session_start_info
    assert start.hparams["learner"].string_value == learner
    assert start.hparams["seed"].number_value == 0 and "world.max_steps" in start.hparams
    assert ("settings.alpha" if learner == "tabular" else "settings.optim.lr") in start.hparams
    final = acc.Scalars("final/success_rate")
    assert len(final) == 1 and final[0].step == result["steps"]
    assert final[0].value == pytest.approx(result["validation"]["success_rate"])


def test_the_summary_line_is_the_same_for_every_learner(run):
    learner, run_dir, result, _ = run
    assert set(result) == {"learner", "steps", "wall_s", "checkpoint", "validation"}
    assert set(result["validation"]) == {"success_rate", "mean_steps", "ratio_to_optimal", "collisions"}
    assert result["learner"] == learner and result["checkpoint"] == str(run_dir / "checkpoint.pt")
    line = summary_line(result)
    assert line.startswith(f"{learner}: {result['steps']} env steps in ")
    for words in ("validation success", "mean steps", "ratio to optimum", "checkpoint"):
        assert words in line


def test_summarize_defines_the_ratio_over_successful_episodes():
    results = [
        {"steps": 10, "success": True, "collisions": 1, "covered": 11},
        {"steps": 100, "success": False, "collisions": 3, "covered": 7},
        {"steps": 6, "success": True, "collisions": 0, "covered": 11},
        {"steps": 9, "success": True, "collisions": 0, "covered": 11},
    ]
    s = summarize(results, [5, 4, 6, None])  # the last case's optimum is unknown
    assert s["success_rate"] == 0.75 and s["mean_steps"] == pytest.approx(25 / 3)
    assert s["ratio_to_optimal"] == pytest.approx((10 / 5 + 6 / 6) / 2)
    assert s["collisions"] == 1.0 and s["covered"] == 10.0
    none = summarize(results[1:2], [4])
    assert none["mean_steps"] is None and none["ratio_to_optimal"] is None and none["success_rate"] == 0.0
    # selection: success first, then the lower ratio; an unknown ratio loses
    assert better({"success_rate": 1.0, "ratio_to_optimal": 1.5}, {"success_rate": 0.9, "ratio_to_optimal": 1.0})
    assert better({"success_rate": 1.0, "ratio_to_optimal": 1.1}, {"success_rate": 1.0, "ratio_to_optimal": 1.2})
    assert better({"success_rate": 0.0, "ratio_to_optimal": 2.0}, {"success_rate": 0.0, "ratio_to_optimal": None})
    assert better({"success_rate": 0.0, "ratio_to_optimal": None}, None)


@pytest.mark.slow
@pytest.mark.parametrize("learner", sorted(TINY))
def test_both_budgets_stop_every_learner(learner, tmp_path):
    path, overrides = TINY[learner]
    config = load_run_config(path, overrides)
    unit = 100 if learner == "tabular" else 128  # an episode (max_steps), a collector batch
    result = run_training(config, tmp_path / "frames", frames=150)
    assert 150 <= result["steps"] < 150 + unit
    assert (tmp_path / "frames" / "checkpoint.pt").is_file()
    result = run_training(config, tmp_path / "time", time_limit_s=1e-3)
    assert result["steps"] < 150 and (tmp_path / "time" / "checkpoint.pt").is_file()
    assert set(result["validation"]) == set(metrics.VALIDATION_KEYS)
