"""Scoring policies on 3D cases (world3d.md §9): one episode per case, its steps, success and the share of
targets seen, the planners' lower bound beside them, and the time each took.

A policy is ``policy(world, state) -> LongTensor [B]`` (``deepcov.sim3d.planners``, ``random_policy``, or
a learned one); every case of a ``Built`` runs at once, the loop is over time only.
"""

from __future__ import annotations

import time

import torch

from deepcov.sim.play import play
from deepcov.sim3d.bound import min_views, step_bound
from deepcov.sim3d.cases import Built
from deepcov.sim3d.planners import PLANNERS, Geometry
from deepcov.sim3d.world import STATE_FIELDS, State3D, World3D

POLICIES = ("greedy", "cover-then-tour", "random")


def random_policy(seed: int = 0):
    """Uniformly random actions from a generator seeded ``seed``."""
    generator = torch.Generator().manual_seed(seed)

    def policy(world: World3D, state) -> torch.Tensor:
        return torch.randint(world.config.n_actions, (state.batch_size,), generator=generator).to(world.device)

    policy.name = "random"
    return policy


def make_policy(name: str, seed: int = 0):
    """A classical policy by name: ``greedy``, ``cover-then-tour`` or ``random``."""
    if name == "random":
        return random_policy(seed)
    if name not in PLANNERS:
        raise ValueError(f"unknown 3D policy {name!r} (known: {', '.join(POLICIES)})")
    return PLANNERS[name]()


def run_episodes(built: Built, policy) -> list[dict]:
    """One episode of ``policy`` per case: ``{"steps", "success", "fraction_covered", "collisions", "seconds"}``.

    ``seconds`` is the case's share of the policy's decision time (the batch's time over its cases); a case
    whose start cannot reach every target (``built.coverable`` False) is never a success.
    """
    played = play(built.world, policy, built.start)
    fraction = built.world.fraction_covered(played.state).cpu()
    success = played.success.cpu() & built.coverable
    per_case = played.seconds / built.start.batch_size
    return [
        {
            "steps": int(s),
            "success": bool(ok),
            "fraction_covered": float(f),
            "collisions": int(c),
            "seconds": per_case,
        }
        for s, ok, f, c in zip(
            played.steps.tolist(), success.tolist(), fraction.tolist(), played.collisions.tolist(), strict=True
        )
    ]


def on_lattice(built: Built) -> Built:
    """``built``'s cases in the lattice ``World3D`` of the same scenes and starts (``built`` itself when it is one).

    The planners and the bound read the lattice's tables; in the continuous-action world (continuous3d.md) the
    same calls would trace every pose they try, and a lattice plan's episode is the same in both worlds."""
    world = built.world
    if type(world) is World3D:
        return built
    start = State3D(*(getattr(built.start, name) for name in STATE_FIELDS))
    return Built(World3D(world.config, world.scenes, world.device), start, built.coverable, built.names)


def bounds(built: Built, time_limit: float = 10.0) -> list[dict]:
    """Per case the lower bound on steps: ``{"bound", "views", "views_lower", "gap", "seconds"}`` (the lattice
    world's bound, ``on_lattice``: for continuous-action plans a reference, not a proven bound)."""
    built = on_lattice(built)
    world = built.world
    geometry = Geometry(world)
    out = []
    for i in range(len(built)):
        tic = time.perf_counter()
        start = built.start.index(torch.tensor([i], device=world.device))
        cover = min_views(world, int(start.scene[0]), time_limit)
        bound = step_bound(world, start, cover, geometry)
        out.append(
            {
                "bound": bound,
                "views": len(cover.views),
                "views_lower": cover.lower,
                "gap": cover.gap,
                "seconds": time.perf_counter() - tic,
            }
        )
    return out


def summarize(results: list[dict]) -> dict:
    """success_rate, mean_fraction_covered, mean_steps (of the successful episodes), collisions, seconds_per_case."""
    n = len(results)
    won = [r["steps"] for r in results if r["success"]]
    return {
        "episodes": n,
        "success_rate": len(won) / n if n else None,
        "mean_fraction_covered": sum(r["fraction_covered"] for r in results) / n if n else None,
        "mean_steps": sum(won) / len(won) if won else None,
        "collisions": sum(r["collisions"] for r in results) / n if n else None,
        "seconds_per_case": sum(r["seconds"] for r in results) / n if n else None,
    }
