"""The one off-policy loop (``deepcov.learners.offpolicy.loop``) with a fake learner of a few lines: it validates,
keeps the best weights, writes periodic checkpoints, resumes to the uninterrupted run's result, refuses a
diverged network; and the dqn, dqn3d and team learners are its hooks."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from tiny import TINY_DQN, tiny
from torchrl.data import LazyTensorStorage, RandomSampler, ReplayBuffer

from deepcov.learners import validate_run_config
from deepcov.learners.offpolicy import loop
from deepcov.learners.offpolicy.loop import Collected, OffPolicyLearner, Warmup
from deepcov.learners.offpolicy.steps import gradient_step
from deepcov.runs.checkpoints import Diverged, load_checkpoint
from deepcov.runs.metrics import VALIDATION_KEYS
from deepcov.runs.rundir import RunDir

PER_BATCH = 8


class NoTarget:
    def step(self):
        pass


class Fitter(OffPolicyLearner):
    """Fits y = 3x from noisy random frames drawn from torch's global generator (seeded by the loop); its
    validation's success falls and rises with the weight, so the best-validated weights are not the last."""

    name = "fitter"
    summary_keys = VALIDATION_KEYS
    warmup = Warmup(frames=16, transitions=8)

    def __init__(self, lr: float = 0.05):
        self.net = torch.nn.Linear(1, 1)
        self.optim = torch.optim.SGD(self.net.parameters(), lr=lr)
        self.buffer = ReplayBuffer(storage=LazyTensorStorage(256), sampler=RandomSampler(), batch_size=4)
        self.validated = 0

    def collect(self, frames):
        x = torch.rand(PER_BATCH, 1)
        y = 3 * x + 0.1 * torch.randn(PER_BATCH, 1)
        return Collected(PER_BATCH, [TensorDict({"x": x, "y": y}, [PER_BATCH])], [y[:2, 0]], [torch.ones(2)])

    def update(self, sample, frames):
        loss = (self.net(sample["x"]) - sample["y"]).pow(2).mean()
        gradient_step(loss, self.optim, self.net.parameters(), 10.0, NoTarget())
        return {"mse": loss}

    def validate(self):
        self.validated += 1
        w = self.net.weight.item()
        return dict(
            success_rate=round(abs(torch.sin(torch.tensor(w * 5))).item(), 3),
            mean_steps=1.0,
            ratio_to_optimal=1.0,
            collisions=0.0,
        )

    def weights(self):
        return self.net.state_dict()

    def state_dict(self):
        return dict(model=self.net.state_dict(), optimizer=self.optim.state_dict(), rng=torch.get_rng_state())

    def periodic_state(self):
        return dict(buffer=self.buffer.state_dict())

    def load_state_dict(self, data):
        self.net.load_state_dict(data["model"])
        self.optim.load_state_dict(data["optimizer"])
        self.buffer.load_state_dict(data["buffer"])
        torch.set_rng_state(data["rng"])


def config(frames: int):
    settings = {
        "env": {"num_envs": PER_BATCH},
        "collector": {"total_frames": frames, "frames_per_batch": PER_BATCH},
        "optim": {"updates_per_batch": 2},
        "logger": {"val_every_frames": 16, "checkpoint_every_frames": 16, "log_every_frames": 16},
    }
    return validate_run_config(tiny(TINY_DQN, settings=settings))


def train(frames, run, resume=False, **kw):
    made = []

    def make(config, device, resume):
        made.append(Fitter(**kw))
        return made[-1]

    result = loop.train(config(frames), run, make, resume=resume)
    return result, made[-1]


def test_a_fake_learner_runs_the_loop_end_to_end(tmp_path):
    run = RunDir(tmp_path / "run")
    result, learner = train(64, run)
    final = load_checkpoint(run.final_checkpoint)
    assert result.steps == final["frames"] == 64
    assert [h["frames"] for h in final["history"]] == [16, 32, 48, 64] and learner.validated == 4
    assert sorted(p.name for p in run.checkpoint_dir.glob("step_*.pt")) == [
        f"step_{n:09d}.pt" for n in (16, 32, 48)
    ]  # not at the end: the final checkpoint is
    best = max(final["history"], key=lambda h: h["success_rate"])  # ties: the first (``better`` is strict)
    assert final["selected"] == best and final["validation"] == {k: best[k] for k in VALIDATION_KEYS}
    assert torch.equal(final["model_last"]["weight"], learner.net.weight.detach())
    assert final["learner"] == "dqn" and final["wall_s"] > 0  # the config's header
    assert list(run.root.glob("events.out.tfevents.*"))


def test_a_resumed_run_ends_as_the_uninterrupted_one(tmp_path):
    straight = RunDir(tmp_path / "straight")
    train(64, straight)
    cut = RunDir(tmp_path / "cut")
    train(40, cut)  # stopped after its periodic checkpoint at 32 (and a validation at 40 the resume forgets)
    cut.final_checkpoint.unlink()
    train(64, RunDir(cut.root), resume=True)
    a, b = load_checkpoint(straight.final_checkpoint), load_checkpoint(cut.final_checkpoint)
    for part in ("model", "model_last"):
        for key in a[part]:
            assert torch.equal(a[part][key], b[part][key]), (part, key)

    def timeless(history):
        return [{k: v for k, v in h.items() if k != "wall_s"} for h in history]

    assert timeless(a["history"]) == timeless(b["history"]) and a["frames"] == b["frames"] == 64


def test_a_diverged_network_is_refused_at_its_checkpoint(tmp_path):
    run = RunDir(tmp_path / "run")
    with pytest.raises(Diverged, match="by step 16"):
        train(64, run, lr=float("inf"))
    assert not list(run.checkpoint_dir.glob("step_*.pt"))


def test_the_three_learners_are_hooks_of_the_one_loop():
    import inspect

    from deepcov.learners.dqn import training as dqn
    from deepcov.learners.dqn3d import training as dqn3d
    from deepcov.learners.team import training as team

    for mod, learner in ((dqn, dqn.DQNLearner), (dqn3d, dqn3d.DQN3DLearner), (team, team.TeamLearner)):
        assert issubclass(learner, OffPolicyLearner)
        assert "loop.train(" in inspect.getsource(mod.train)  # their ``train`` hands their learner to the loop
        assert "updates_per_batch" not in inspect.getsource(mod)  # and has no update loop of its own
