"""One network for teams of several sizes (team.md §6, "One network for every K"): the split demonstrator's
labels of every size in one margin loss, DAgger plays of the sizes in turn, and a validation over every size.

The network reads its teammates through the "nearest" encoding (``deepcov.sim.team.observe``), whose length does
not depend on K, so the labelled states of teams of 2, 3 and 4 train the same weights.
"""

from __future__ import annotations

import torch

from deepcov.learners.team.builders import TeamValidation
from deepcov.learners.team.split import SplitDemonstrations
from deepcov.sim.world import World


class SizedDemonstrations:
    """One ``SplitDemonstrations`` per team size ``sizes`` on one pool of ``objects`` objects (their oracle tables
    solved once), with the interface of one: ``demonstrate`` labels the demonstrator's episodes of every size,
    ``play_learner`` plays the next size in turn (one size per DAgger play, so a play costs what one size's
    does), ``loss`` is the mean of the sizes' margin losses, each on an equal share of the batch."""

    def __init__(
        self,
        world: World,
        sizes: list[int],
        observation: str,
        objects: int,
        gen: torch.Generator,
        teammates: str = "nearest",
        **kw,
    ):
        first = SplitDemonstrations(world, sizes[0], observation, objects, gen, teammates, **kw)
        kw.pop("progress", None)
        rest = [
            SplitDemonstrations(world, n, observation, 0, gen, teammates, tables=first.tables, **kw) for n in sizes[1:]
        ]
        self.sizes, self.parts, self.turn = list(sizes), [first, *rest], 0

    def demonstrate(self, episodes_per_object: int, eps: float, horizon: int) -> int:
        return sum(part.demonstrate(episodes_per_object, eps, horizon) for part in self.parts)

    def play_learner(self, net, episodes_per_object: int, eps: float, horizon: int) -> int:
        part = self.parts[self.turn % len(self.parts)]
        self.turn += 1
        return part.play_learner(net, episodes_per_object, eps, horizon)

    def loss(self, net, batch_size: int, margin: float, gen: torch.Generator | None = None) -> torch.Tensor:
        share = max(1, batch_size // len(self.parts))
        return sum(part.loss(net, share, margin, gen) for part in self.parts) / len(self.parts)

    def state_dict(self, states: bool = True) -> dict:
        return dict(turn=self.turn, parts=[part.state_dict(states) for part in self.parts])

    def load_state_dict(self, state: dict) -> None:
        self.turn = int(state["turn"])
        for part, own in zip(self.parts, state["parts"], strict=True):
            part.load_state_dict(own)


class SizedValidation:
    """``TeamValidation`` on the same cases for every team size (``starts`` [n, max K]: each size K the first K
    cells, so a team of K + 1 adds one camera to the team of K), summarized over all of them together (the sizes
    weigh the same: the mean over the sizes picks the kept weights), with each size's own success rate, ratio
    to the joint optimum and collisions beside (``k3/success_rate``, ...; in the run's validation history)."""

    def __init__(self, world: World, objects: torch.Tensor, starts: torch.Tensor, sizes: list[int]):
        self.sizes = list(sizes)
        self.parts = [TeamValidation(world, objects, starts[:, :k]) for k in self.sizes]

    def __len__(self) -> int:
        return sum(len(part) for part in self.parts)

    def __call__(self, policy) -> dict:
        from deepcov.eval.scoring import summarize

        results, optimum, own = [], [], {}
        for k, part in zip(self.sizes, self.parts, strict=True):
            got, summary = part.run(policy)
            results += got
            optimum += part.optimum.tolist()
            own.update({f"k{k}/{key}": summary[key] for key in ("success_rate", "ratio_to_optimal", "collisions")})
        return dict(summarize(results, optimum), **own)
