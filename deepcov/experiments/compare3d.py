"""Evaluate and compare policies on 3D cases (world3d.md §9): the rows of ``deepcov compare`` and the
results of ``deepcov evaluate`` when the cases are 3D.

Every policy runs the same cases (``deepcov.eval.scoring3d``); the classical planners (greedy next-best-view
and cover-then-tour) set the bar, and the set-cover step bound sits under everything. Row fields:

- ``success_rate``: episodes that saw every target within max_steps / episodes;
- ``mean_fraction_covered``: the mean share of the targets seen at the end of an episode;
- ``mean_steps``: mean steps of the successful episodes (null when none succeeded);
- ``ratio_to_best_planner``: mean over the cases this policy solved, and some classical planner solved, of
  its steps / the fewest steps a classical planner took on that case (1.0 = as good as the best of them);
- ``ratio_to_bound``: mean over the cases this policy solved of its steps / the case's lower bound;
- ``seconds_per_case``: decision time per case (the bound's row: its solve time);
- the ``bound`` row: ``mean_steps`` the mean bound, ``mean_gap`` the set cover's mean relative gap;
- with ``exact`` (small cases only: ``deepcov.sim3d.oracle``), an ``optimal`` row and every row's
  ``ratio_to_optimal``: mean over its solved cases of steps / the fewest steps.
"""

from __future__ import annotations

from deepcov.eval import scoring3d
from deepcov.experiments.stats import mean_or_none
from deepcov.sim3d.cases import Built

PLANNER_NAMES = ("greedy", "cover-then-tour")


def evaluate(built: Built, policy, bound: bool = True) -> dict:
    """``{"results": [...], "summary": {...}}``: one result per case, with its lower bound when ``bound``."""
    results = scoring3d.run_episodes(built, policy)
    if bound:
        for r, b in zip(results, scoring3d.bounds(built), strict=True):
            r["bound"] = b["bound"]
            r["ratio_to_bound"] = r["steps"] / b["bound"] if r["success"] and b["bound"] > 0 else None
    for r, name in zip(results, built.names, strict=True):
        r["case"] = name
    return {"results": results, "summary": scoring3d.summarize(results)}


def compare(built: Built, policies: dict, seed: int = 0, exact: bool = False) -> list[dict]:
    """One row per policy (``policies``: name -> policy; the classical ones are added), then the bound's
    (and the optimum's, with ``exact``)."""
    named = dict(policies)
    classical = [name for name in (*PLANNER_NAMES, "random") if name not in named]
    for name in classical:
        named[name] = scoring3d.make_policy(name, seed)
    lattice = scoring3d.on_lattice(built)  # the planners' episodes are the same there, and cost lookups, not rays
    runs = {
        name: scoring3d.run_episodes(lattice if name in classical else built, policy) for name, policy in named.items()
    }
    bounds = scoring3d.bounds(built)
    best = [
        min((runs[p][i]["steps"] for p in PLANNER_NAMES if runs[p][i]["success"]), default=None)
        for i in range(len(built))
    ]
    rows = []
    for name, results in runs.items():
        row = {"policy": name, **scoring3d.summarize(results)}
        row["ratio_to_best_planner"] = mean_or_none(
            r["steps"] / b for r, b in zip(results, best, strict=True) if r["success"] and b
        )
        row["ratio_to_bound"] = mean_or_none(
            r["steps"] / x["bound"] for r, x in zip(results, bounds, strict=True) if r["success"] and x["bound"] > 0
        )
        rows.append(row)
    if exact:
        optimum, seconds = optimal_steps(lattice, best)  # the lattice's optimum (a reference for continuous plans)
        for row, results in zip(rows, runs.values(), strict=True):
            row["ratio_to_optimal"] = mean_or_none(
                r["steps"] / o for r, o in zip(results, optimum, strict=True) if r["success"] and o
            )
        rows.append(
            {
                "policy": "optimal",
                "episodes": len(built),
                "success_rate": mean_or_none(o is not None for o in optimum),
                "mean_fraction_covered": None,
                "mean_steps": mean_or_none(o for o in optimum if o is not None),
                "collisions": 0.0,
                "seconds_per_case": mean_or_none(seconds),
                "ratio_to_best_planner": mean_or_none(o / b for o, b in zip(optimum, best, strict=True) if o and b),
                "ratio_to_bound": mean_or_none(o / x["bound"] for o, x in zip(optimum, bounds, strict=True) if o),
                "ratio_to_optimal": 1.0,
            }
        )
    rows.append(
        {
            "policy": "bound",
            "episodes": len(built),
            "success_rate": None,
            "mean_fraction_covered": None,
            "mean_steps": mean_or_none(b["bound"] for b in bounds),
            "collisions": None,
            "seconds_per_case": mean_or_none(b["seconds"] for b in bounds),
            "ratio_to_best_planner": mean_or_none(x["bound"] / b for x, b in zip(bounds, best, strict=True) if b),
            "ratio_to_bound": 1.0,
            "mean_gap": mean_or_none(b["gap"] for b in bounds),
        }
    )
    return rows


def optimal_steps(built: Built, upper: list[int | None]) -> tuple[list[int | None], list[float]]:
    """The exact fewest steps of every case (None where no plan within ``upper`` exists or search gave up),
    and the seconds each search took."""
    import time

    import torch

    from deepcov.sim3d.oracle import fewest_steps

    out, seconds = [], []
    for i, u in enumerate(upper):
        start = built.start.index(torch.tensor([i], device=built.world.device))
        tic = time.perf_counter()
        out.append(fewest_steps(built.world, start, u or built.world.config.max_steps))
        seconds.append(time.perf_counter() - tic)
    return out, seconds
