"""Checkpoints scored on the same held-out cases, each in its own world (``deepcov curve``, ``deepcov families``).

Where ``deepcov.experiments.compare`` puts every entrant in one world, here each checkpoint acts in
its own evaluation world (``evaluation_world`` of the world it was trained on, its mix of shape
families kept), so the periodic checkpoints of runs over different worlds, or a checkpoint trained on
a mix of families, can all be scored on one cases file. Each checkpoint runs one greedy episode per
case (``run_episodes``) and gets ``compare.row`` of them: success rate, mean steps of the successful
episodes, their mean ratio to the oracle's fewest steps on the same case, collisions per episode
(docs/metrics.md).

The cases are checked (``check_cases``) and the oracle solved (``case_optimal_steps`` on
``reference_world``) once per distinct world, objects aside (the oracle's answer does not depend on
which objects a world would draw): a case whose points cannot all be covered is refused, or with
``uncoverable="score"`` scored as a failure for every checkpoint, as ``compare`` does.
"""

from __future__ import annotations

from pathlib import Path

import torch

from deepcov.eval.scoring import evaluation_world, reference_world, run_episodes
from deepcov.experiments.compare import row
from deepcov.learners import checkpoint_config, policy_for_checkpoint
from deepcov.sim.cases import Cases, check_cases, parse_cases
from deepcov.sim.config import WorldConfig
from deepcov.sim.oracle import case_optimal_steps
from deepcov.sim.world import World


def world_key(config: WorldConfig) -> str:
    """A world, objects aside (fixed objects and the mix of families), as a dictionary key."""
    return config.random_objects().model_copy(update={"families": {"bell": 1.0}}).model_dump_json()


class HeldOut:
    """Checkpoints on the same cases, each in its own world (see the module docstring).

    objects: float64 shapes (a, b, c) [n, 3] or points [n, P, 2]; start_cells: long [n] (as
    ``parse_cases`` gives them); source: the name of the cases in error messages (the cases file);
    uncoverable: ``"refuse"`` or ``"score"`` (``check_cases``).
    """

    def __init__(
        self,
        objects: torch.Tensor,
        start_cells: torch.Tensor,
        source: str = "cases",
        device: str | torch.device = "cpu",
        uncoverable: str = "refuse",
    ):
        if len(objects) != len(start_cells) or not len(start_cells):
            raise ValueError(f"{source}: need as many start cells as objects, at least one ({len(start_cells)})")
        self.objects, self.start_cells = objects, start_cells
        self.source, self.device, self.uncoverable = source, device, uncoverable
        self._worlds: dict[str, World] = {}  # a checkpoint's evaluation world, by its whole config
        self._solved: dict[str, tuple[Cases, torch.Tensor]] = {}  # checked cases and optimum, by world_key

    @classmethod
    def read(
        cls, path: str | Path, device: str | torch.device = "cpu", uncoverable: str = "refuse", limit: int | None = None
    ) -> HeldOut:
        """The cases of a cases file (its first ``limit`` cases when given), checked per world when first used."""
        if limit is not None and limit < 1:
            raise ValueError(f"--limit {limit}: must be at least 1")
        objects, cells = parse_cases(path)
        return cls(objects[:limit], cells[:limit], f"cases file {path}", device, uncoverable)

    def __len__(self) -> int:
        return len(self.start_cells)

    def world(self, config: WorldConfig) -> World:
        """The evaluation world of a checkpoint trained on ``config`` (made once)."""
        key = config.random_objects().model_dump_json()
        if key not in self._worlds:
            self._worlds[key] = evaluation_world(config, self.device)
        return self._worlds[key]

    def solved(self, config: WorldConfig) -> tuple[Cases, torch.Tensor]:
        """The cases checked against ``config``'s world and the oracle's fewest steps of each, long [n]
        (-1 where the points cannot all be covered: such a case is a failure for every policy)."""
        key = world_key(config)
        if key not in self._solved:
            world = self.world(config)
            try:
                cases = check_cases(world, self.objects, self.start_cells, self.uncoverable)
            except ValueError as err:
                raise ValueError(f"{self.source}: {err}") from None
            optimum = case_optimal_steps(reference_world(world), cases.objects, cases.start_cells).cpu()
            coverable = cases.coverable
            optimum[~coverable] = -1  # the oracle covers the coverable points; success needs all P
            if world.config.kinematics == "grid":  # the oracle is exact: -1 is coverable, but not within max_steps
                late = coverable & (optimum < 0)
                if self.uncoverable == "refuse" and bool(late.any()):
                    i = int(late.nonzero()[0])
                    raise ValueError(
                        f"{self.source}: case {i}: its points cannot all be covered within "
                        f"max_steps={world.config.max_steps}"
                    )
                cases = Cases(cases.objects, cases.start_cells, coverable & (optimum >= 0))
            self._solved[key] = (cases, optimum)
        return self._solved[key]

    def episodes(self, data: dict) -> tuple[list[dict], torch.Tensor]:
        """One greedy episode of checkpoint ``data`` per case (``run_episodes``), and the optimum [n]."""
        config = checkpoint_config(data).world
        cases, optimum = self.solved(config)
        world = self.world(config)
        with torch.no_grad():
            return run_episodes(world, policy_for_checkpoint(data, world), cases), optimum

    def score(self, data: dict, checkpoint: str | None = None) -> dict:
        """``compare.row`` of checkpoint ``data`` (loaded) on the cases: ``{"learner", "checkpoint",
        "success_rate", "mean_steps", "ratio_to_optimal", "collisions"}``."""
        episodes, optimum = self.episodes(data)
        return row(data["learner"], episodes, optimum, checkpoint)

    def mean_optimum(self, config: WorldConfig) -> float | None:
        """The oracle's mean fewest steps over the cases it can cover, in ``config``'s world (None: none)."""
        optimum = self.solved(config)[1]
        kept = optimum[optimum >= 0]
        return kept.double().mean().item() if kept.numel() else None
