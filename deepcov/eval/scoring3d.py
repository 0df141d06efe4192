"""Scoring policies on 3D cases (world3d.md §9): one episode per case, its steps, success and the share of
targets seen, the planners' lower bound beside them, and the time each took.

A policy is ``policy(world, state) -> LongTensor [B]`` (``deepcov.sim3d.planners``, ``random_policy``, or
a learned one); every case of a ``Built`` runs at once, the loop is over time only.
"""

from __future__ import annotations

import time

import torch

from deepcov.sim3d.bound import min_views, step_bound
from deepcov.sim3d.cases import Built
from deepcov.sim3d.planners import PLANNERS, Geometry
from deepcov.sim3d.world import World3D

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
    world, state = built.world, built.start
    n = state.batch_size
    steps = torch.zeros(n, dtype=torch.long)
    collisions = torch.zeros(n, dtype=torch.long)
    done = torch.zeros(n, dtype=torch.bool)
    success = torch.zeros(n, dtype=torch.bool)
    thinking = 0.0
    for _ in range(world.config.max_steps):
        tic = time.perf_counter()
        action = policy(world, state)
        thinking += time.perf_counter() - tic
        out = world.step(state, action)
        live = ~done
        steps += live
        collisions += (out.collided.cpu() & live).long()
        success |= live & out.terminated.cpu()
        done |= out.done.cpu()
        state = out.state
        if bool(done.all()):
            break
    fraction = world.fraction_covered(state).cpu()
    success &= built.coverable
    return [
        {
            "steps": int(s),
            "success": bool(ok),
            "fraction_covered": float(f),
            "collisions": int(c),
            "seconds": thinking / n,
        }
        for s, ok, f, c in zip(steps.tolist(), success.tolist(), fraction.tolist(), collisions.tolist(), strict=True)
    ]


def bounds(built: Built, time_limit: float = 10.0) -> list[dict]:
    """Per case the lower bound on steps: ``{"bound", "views", "views_lower", "gap", "seconds"}``."""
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
