"""TD3 and SAC in the continuous 3D world end to end on a tiny world: train, checkpoint, evaluate, refusals."""

from __future__ import annotations

import pytest
import yaml

pytest.importorskip("manifold3d")

from cli_run import one_line_error, run_json  # noqa: E402
from tiny import tiny_3d  # noqa: E402

from deepcov.sim3d.cases import Case3D, write_cases  # noqa: E402

pytestmark = pytest.mark.xdist_group("test_continuous3d_learner")

WORLD = tiny_3d().model_dump(mode="json", exclude_defaults=True)


def tiny_config(learner: str = "td3_3d", **settings) -> dict:
    base = {
        "env": {"num_envs": 8},
        "scenes": {"families": ["block", "tower"], "per_family": 1},
        "collector": {"total_frames": 256, "frames_per_batch": 32, "init_random_frames": 64},
        "buffer": {"buffer_size": 1024, "batch_size": 32},
        "optim": {"updates_per_batch": 2},
        "model": {"actor": "anchored", "hidden": [16], "scorer_hidden": [16], "scorer_head": 8},
        "logger": {"val_every_frames": 128, "val_cases": 2, "checkpoint_every_frames": 128, "log_every_frames": 64},
    }
    for group, values in settings.items():
        base[group] = {**base.get(group, {}), **values}
    return {"learner": learner, "seed": 1, "world3d": WORLD, "settings": base}


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """Tiny td3_3d (with greedy's demonstrations) and sac_3d runs and a cases file (the scene cache in the folder)."""
    where = tmp_path_factory.mktemp("continuous3d")
    mp = pytest.MonkeyPatch()
    mp.setenv("DEEPCOV_CACHE", str(where / "cache"))
    from deepcov.cli import main

    expert = {"episodes": 4, "horizon": 10, "pretrain_steps": 4, "batch_size": 16}
    for learner, extra in (("td3_3d", {"expert": expert}), ("sac_3d", {})):
        config = where / f"{learner}.yaml"
        config.write_text(yaml.safe_dump(tiny_config(learner, **extra)))
        assert main(["train", str(config), "--run-dir", str(where / learner)]) == 0
    write_cases([Case3D(family="house", seed=5), Case3D(family="tower", seed=6)], where / "cases.json", tiny_3d())
    yield where
    mp.undo()


@pytest.mark.slow
@pytest.mark.parametrize("learner", ["td3_3d", "sac_3d"])
def test_training_and_evaluate_run_in_the_continuous_3d_world(capsys, trained, learner):
    import torch

    data = torch.load(trained / learner / "checkpoint.pt", weights_only=False)
    assert data["learner"] == learner and data["frames"] >= 256
    assert {"success_rate", "mean_steps", "ratio_to_greedy"} <= set(data["validation"])
    ckpt = str(trained / learner / "checkpoint.pt")
    out = run_json(capsys, ["evaluate", "--checkpoint", ckpt, "--cases", str(trained / "cases.json")])
    assert len(out["results"]) == 2
    for r in out["results"]:
        assert 0.0 <= r["fraction_covered"] <= 1.0 and 1 <= r["steps"] <= tiny_3d().max_steps


@pytest.mark.slow
def test_a_scorer_from_a_dqn3d_of_another_lattice_is_refused_in_one_line(capsys, tmp_path):
    config = tmp_path / "bad.yaml"
    config.write_text(yaml.safe_dump(tiny_config(model={"init_from": "dqn3d"})))
    message = one_line_error(capsys, ["train", str(config), "--run-dir", str(tmp_path / "run")])
    assert "another 3D lattice or camera" in message


def test_uneven_tilt_levels_are_refused_in_one_line(capsys, tmp_path):
    config = tmp_path / "bad.yaml"
    data = tiny_config()
    data["world3d"] = {**WORLD, "tilts_deg": [-60.0, 0.0, 30.0]}
    config.write_text(yaml.safe_dump(data))
    assert "evenly spaced" in one_line_error(capsys, ["train", str(config), "--run-dir", str(tmp_path / "run")])
