"""Greedy evaluation of any learner's checkpoint on given cases (objects and start cells).

A case is an object, a bell (a, b, c) or its boundary points, and a start cell. ``run_episodes`` runs one greedy episode
per case, batched over the cases (the loop is over time only); ``summarize`` is the one
summary of such episodes (success rate, mean steps, ratio to the optimum, collisions) and
``Validation`` runs and summarizes a policy on fixed cases, as every learner validates.
Learned policies are run on a world in random-object mode with the cases' shapes given at
reset (``evaluation_world``), so any object can be evaluated; the targets are then the
object's coverable points (world.md §7). A checkpoint's policy comes from
``deepcov.learners.policy_for_checkpoint``.
"""

from __future__ import annotations

import torch

from deepcov.sim.cases import CASE_CHUNK, Cases
from deepcov.sim.config import WorldConfig
from deepcov.sim.policies import rollout
from deepcov.sim.world import World

RESULT_KEYS = ("steps", "success", "collisions", "covered")


def evaluation_world(config: WorldConfig, device: str | torch.device = "cpu") -> World:
    """The checkpoint's world in random-object mode, so any object can be given at reset."""
    return World(config.random_objects(), device=device, seed=0)


def run_episodes(world: World, policy, cases: Cases) -> list[dict]:
    """One episode of ``policy`` per case.

    Batched over up to ``CASE_CHUNK`` cases at a time (the loop runs over time only), so any
    number of cases runs in bounded memory. Returns, in case order, ``{"steps": int,
    "success": bool, "collisions": int, "covered": int}`` (covered: target points covered at
    the end). A case whose points cannot all be covered (``cases.coverable``) is never a success.
    """
    shapes = world.as_objects(cases.objects)
    start_cells = cases.start_cells
    cols: dict[str, list] = {k: [] for k in RESULT_KEYS}
    for s in range(0, shapes.shape[0], CASE_CHUNK):
        state = world.reset(
            shapes=shapes[s : s + CASE_CHUNK], start_cell=start_cells[s : s + CASE_CHUNK].to(world.device)
        )
        out = rollout(world, policy, state)
        for k in RESULT_KEYS:
            cols[k] += out[k].tolist()
    cols["success"] = [ok and can for ok, can in zip(cols["success"], cases.coverable.tolist(), strict=True)]
    rows = zip(*(cols[k] for k in RESULT_KEYS), strict=True)
    return [{"steps": int(s), "success": bool(ok), "collisions": int(c), "covered": int(v)} for s, ok, c, v in rows]


SUMMARY_KEYS = ("success_rate", "mean_steps", "ratio_to_optimal", "collisions")


def summarize(results: list[dict], optimum=None) -> dict:
    """The one summary of greedy episodes, used by validation, checkpoint selection, ``evaluate`` and ``compare``.

    results: one ``{"steps", "success", "collisions", "covered"}`` per case (``run_episodes``);
    optimum: per case, the oracle's fewest steps (None, or a value <= 0, where unknown), or None.
    Returns (docs/metrics.md):

    - ``episodes``: the number of cases;
    - ``success_rate``: successful episodes / episodes (success: every target covered within max_steps);
    - ``mean_steps``: mean steps of the successful episodes; None when none succeeded;
    - ``ratio_to_optimal``: mean over the successful episodes of steps / the oracle's fewest steps
      on the same case (1.0 is optimal; cases without a known optimum left out); None when no
      successful episode has one;
    - ``collisions``: mean moves into the object per episode;
    - ``covered``: mean target points covered at the end of an episode.
    """
    n = len(results)
    optimum = [None] * n if optimum is None else [None if o is None else int(o) for o in optimum]
    if len(optimum) != n:
        raise ValueError(f"{n} episodes but {len(optimum)} optima")
    wins = [(r["steps"], o) for r, o in zip(results, optimum, strict=True) if r["success"]]

    def mean(values):
        return sum(values) / len(values) if values else None

    return {
        "episodes": n,
        "success_rate": len(wins) / n if n else None,
        "mean_steps": mean([s for s, _ in wins]),
        "ratio_to_optimal": mean([s / o for s, o in wins if o is not None and o > 0]),
        "collisions": mean([r["collisions"] for r in results]),
        "covered": mean([r["covered"] for r in results]),
    }


def better(a: dict, b: dict | None, ratio: str = "ratio_to_optimal") -> bool:
    """Summary ``a`` beats ``b`` (best-checkpoint selection): higher success rate first, then a lower
    ``ratio`` (to the optimum; the 3D DQN's is to greedy next-best-view; an unknown ratio is the worst).
    Anything beats None."""
    if b is None:
        return True

    def key(s):
        r = s[ratio]
        return (s["success_rate"] or 0.0, -(r if r is not None else float("inf")))

    return key(a) > key(b)


def reference_world(world: World) -> World:
    """The world the oracle solves for ``world``'s cases: itself on the grid, its grid twin for continuous
    kinematics (where the grid optimum is a reference, not a bound)."""
    if world.config.kinematics == "grid":
        return world
    return World(world.config.model_copy(update={"kinematics": "grid"}), device=world.device, seed=0)


class Validation:
    """Greedy episodes of a policy on fixed cases, summarized (``summarize``) against the oracle.

    world: the world the episodes run on; cases: the cases (e.g. ``validation_set``'s). The oracle's
    fewest steps of a case is solved the first time some policy succeeds on it and then kept (about
    40 ms per object: a poor policy's cases mostly never need it). ``optimum`` holds them: long [n],
    -1 where full coverage is impossible, -2 where not solved yet.
    """

    def __init__(self, world: World, cases: Cases):
        self.world = world
        self.cases = cases
        self.optimum = torch.full((len(cases),), -2, dtype=torch.long)

    def __len__(self) -> int:
        return len(self.cases)

    def solve(self, idx: torch.Tensor) -> None:
        """Solve the oracle for the cases ``idx`` [m] not solved yet."""
        from deepcov.sim.oracle import case_optimal_steps

        idx = idx[self.optimum[idx] == -2]
        if idx.numel():
            self.optimum[idx] = case_optimal_steps(
                reference_world(self.world), self.cases.objects[idx], self.cases.start_cells[idx]
            ).cpu()

    def run(self, policy) -> tuple[list[dict], dict]:
        """One greedy episode of ``policy`` per case: (``run_episodes``'s results, their ``summarize``)."""
        with torch.no_grad():
            results = run_episodes(self.world, policy, self.cases)
        self.solve(torch.tensor([i for i, r in enumerate(results) if r["success"]], dtype=torch.long))
        return results, summarize(results, self.optimum.tolist())

    def __call__(self, policy) -> dict:
        """``summarize`` of one greedy episode of ``policy`` per case."""
        return self.run(policy)[1]
