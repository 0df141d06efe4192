"""3D teams against their lower bound: the greedy team, team cover-then-tour and the team bound, K = 2, 3, 4.

The cases and starts of ``benchmarks/team3d_value.py``: the first ``--cases`` shipped held-out 3D cases
(``deepcov/cases/world3d/heldout.json``, the default world), camera 0 at the case's start, cameras 1..K-1 by
``deepcov.sim3d.team.team_starts`` seeded with ``--seed`` + the case's index. Per K: the greedy team
(``TeamGreedy3D``, all cases in one batch), team cover-then-tour (``deepcov.sim3d.team_planner``) and the team
lower bound (``deepcov.sim3d.team_bound``, HiGHS within ``--bound-seconds`` per case, its proven bound). Prints a
markdown table (success, mean steps over the cases solved, steps / bound per case with a 95 % bootstrap interval
over the cases, seconds per case) and writes ``--out`` as JSON (the table and every case's steps and bound).

    python benchmarks/team3d_planners.py [--cases 28] [--agents 2 3 4] [--seed 31] [--out docs/team3d_planners.json]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from deepcov.sim3d.cases import build_cases, read_cases
from deepcov.sim3d.planners import Geometry
from deepcov.sim3d.team import TeamGreedy3D, TeamWorld3D, run_team3d, team_starts
from deepcov.sim3d.team_bound import team_bound
from deepcov.sim3d.team_planner import TeamCoverThenTour, row_of
from deepcov.util import jsonio

HELDOUT = Path(__file__).resolve().parents[1] / "deepcov" / "cases" / "world3d" / "heldout.json"


def bootstrap(values: np.ndarray, n: int = 5000) -> tuple[float, float]:
    """95 % percentile bootstrap interval of the mean (seeded: the same values give the same interval)."""
    if len(values) == 0:
        return float("nan"), float("nan")
    means = values[np.random.default_rng(0).integers(len(values), size=(n, len(values)))].mean(1)
    return float(np.quantile(means, 0.025)), float(np.quantile(means, 0.975))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=28)
    parser.add_argument("--agents", type=int, nargs="+", default=[2, 3, 4])
    parser.add_argument("--seed", type=int, default=31)
    parser.add_argument("--bound-seconds", type=float, default=10.0)
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    torch.set_num_threads(1)
    config, cases = read_cases(HELDOUT)
    t0 = time.perf_counter()
    built = build_cases(cases[: args.cases], config, "score", cache=True)
    print(f"{len(built)} held-out 3D cases, scenes ready in {time.perf_counter() - t0:.0f} s\n", flush=True)
    world, geometry, n = built.world, Geometry(built.world), len(built)
    rows, runs = [], {}
    for k in args.agents:
        team = TeamWorld3D(world, k)
        start = team.reset(built.start.scene, team_starts(world, built.start, k, args.seed))
        t0 = time.perf_counter()
        bounds = [team_bound(world, row_of(start, i), geometry, time_limit=args.bound_seconds) for i in range(n)]
        bound_s = (time.perf_counter() - t0) / n
        bound = np.array([b.steps for b in bounds], dtype=np.float64)
        runs[str(k)] = [
            dict(case=name, starts=cells, bound=b.steps, program=b.program, optimal=b.optimal)
            for name, cells, b in zip(built.names, start.cell.tolist(), bounds, strict=True)
        ]
        planner = TeamCoverThenTour()
        for name, policy in (("greedy team", TeamGreedy3D()), ("team cover-then-tour", planner)):
            t0 = time.perf_counter()
            out = run_team3d(team, start, policy)
            seconds = (time.perf_counter() - t0) / n
            ok = (out["success"] & built.coverable).numpy()
            steps = out["steps"].double().numpy()
            ratio = steps[ok] / bound[ok]
            rows.append(
                dict(
                    agents=k,
                    policy=name,
                    success=float(ok.mean()),
                    mean_steps=float(steps[ok].mean()),
                    ratio=float(ratio.mean()),
                    ratio_ci=bootstrap(ratio),
                    collisions=float(out["collisions"].double().mean()),
                    seconds=seconds,
                )
            )
            for run, s, good in zip(runs[str(k)], steps.tolist(), ok.tolist(), strict=True):
                run[name] = dict(steps=int(s), success=bool(good))
            if policy is planner:
                for run, i in zip(runs[str(k)], range(n), strict=True):
                    run["kept"] = planner.chosen[i]
        rows.append(
            dict(agents=k, policy="team bound", mean_steps=float(bound.mean()), seconds=bound_s,
                 optimal=float(np.mean([b.optimal for b in bounds])))
        )  # fmt: skip
        print(f"K = {k} done", flush=True)
    print("\n| K | policy | success | mean steps (solved) | steps / bound (95 % CI) | collisions | s per case |")
    print("|---|---|---|---|---|---|---|")
    for row in rows:
        if row["policy"] == "team bound":
            cols = f"- | {row['mean_steps']:.2f} | 1 (solved to optimality: {row['optimal']:.0%}) | -"
        else:
            lo, hi = row["ratio_ci"]
            cols = (
                f"{row['success']:.1%} | {row['mean_steps']:.2f} | {row['ratio']:.2f}x ({lo:.2f}-{hi:.2f}) | "
                f"{row['collisions']:.2f}"
            )
        print(f"| {row['agents']} | {row['policy']} | {cols} | {row['seconds']:.2f} |")
    if args.out:
        header = dict(cases=n, seed=args.seed, bound_seconds=args.bound_seconds, table=rows)
        Path(args.out).write_text(jsonio.runs_json(header, runs))


if __name__ == "__main__":
    main()
