"""The off-policy loop's hooks that the DQN and the team learner share: an ε-greedy Q-network acting through a
TorchRL Collector, ε annealed in closed form, DAgger plays of the demonstrator, greedy validation."""

from __future__ import annotations

from torchrl.envs import ExplorationType, set_exploration_type
from torchrl.modules import EGreedyModule

from deepcov.learners.offpolicy import loop
from deepcov.learners.offpolicy.loop import OffPolicyLearner
from deepcov.learners.offpolicy.steps import collector
from deepcov.runs.metrics import VALIDATION_KEYS


class EGreedyCollectorLearner(OffPolicyLearner):
    """A subclass builds ``s`` (its settings), ``world``, ``env``, ``net``, ``policy`` (the Q-actor then
    ``egreedy``), ``demos`` (or None), ``validation`` and ``greedy`` (what it validates)."""

    summary_keys = VALIDATION_KEYS

    def start(self, frames: int, end: int) -> None:
        self.collector = collector(self.env, self.policy, self.s.collector, frames, end, self.world.device)
        self.batches = iter(self.collector)
        self.next_dagger = loop.after(frames, self.s.expert.dagger_every_frames or 1)

    def on_frames(self, frames: int) -> None:
        e = self.s.expert
        anneal(self.egreedy, frames)
        if self.demos is not None and e.dagger_every_frames and frames >= self.next_dagger:
            self.next_dagger = loop.after(frames, e.dagger_every_frames)
            self.demos.play_learner(self.net, e.episodes_per_object, e.eps, e.horizon)
        self.collector.update_policy_weights_()

    def exploration(self) -> float:
        return self.egreedy.eps.item()

    def validate(self) -> dict:
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            return self.validation(self.greedy)

    def weights(self) -> dict:
        return self.net.state_dict()

    def stop(self) -> None:
        self.collector.shutdown()


def anneal(egreedy: EGreedyModule, frames: int) -> None:
    """epsilon after ``frames`` steps, in closed form: the value ``EGreedyModule.step(frames)`` reaches
    through ``frames`` tensor updates (2-3 ms per 256-frame batch)."""
    done = min(frames / egreedy.annealing_num_steps, 1.0)
    egreedy.eps.fill_(
        max(egreedy.eps_end.item(), egreedy.eps_init.item() - (egreedy.eps_init - egreedy.eps_end).item() * done)
    )
