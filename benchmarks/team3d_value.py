"""The value of a team in 3D: the greedy team of K = 1..4 cameras on held-out 3D cases.

On the first ``--cases`` cases of the shipped ``deepcov/cases/world3d/heldout.json`` (the seven families in turn,
the default world: 500 cells, 128 targets): camera 0 starts at the case's start pose; cameras 1..K-1 at cells
drawn by ``deepcov.sim3d.team.team_starts``: a permutation, seeded with ``--seed`` + the case's index, of the free
cells the case's start reaches, first cells first (so the K-camera starts are the (K-1)-camera starts and one
more), each at a pan drawn from that generator, the level tilt and zoom 0. Every team plays greedy next-best-view
per camera on the shared coverage (``TeamGreedy3D``), all cases in one batch. Prints a markdown table (success
rate, mean steps over the cases solved, the mean speed-up over K = 1 per case on the cases both solve, mean
collisions, seconds per case) and writes ``--out`` as JSON (the table and every case's steps).

    python benchmarks/team3d_value.py [--cases 28] [--agents 1 2 3 4] [--seed 31] [--out docs/team3d_value.json]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch

from deepcov.sim3d.cases import build_cases, read_cases
from deepcov.sim3d.team import TeamGreedy3D, TeamWorld3D, run_team3d, team_starts
from deepcov.util import jsonio

HELDOUT = Path(__file__).resolve().parents[1] / "deepcov" / "cases" / "world3d" / "heldout.json"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=28)
    parser.add_argument("--agents", type=int, nargs="+", default=[1, 2, 3, 4])
    parser.add_argument("--seed", type=int, default=31)
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    torch.set_num_threads(1)
    config, cases = read_cases(HELDOUT)
    t0 = time.perf_counter()
    built = build_cases(cases[: args.cases], config, "score", cache=True)
    print(f"{len(built)} held-out 3D cases, scenes ready in {time.perf_counter() - t0:.0f} s\n", flush=True)
    results = {}
    for k in args.agents:
        team = TeamWorld3D(built.world, k)
        starts = team_starts(built.world, built.start, k, args.seed)
        t0 = time.perf_counter()
        out = run_team3d(team, team.reset(built.start.scene, starts), TeamGreedy3D())
        out["success"] &= built.coverable
        results[k] = dict(out, seconds=(time.perf_counter() - t0) / len(built), cells=starts.cell.tolist())
    base = results.get(1)
    print("| K | success | mean steps (solved) | speed-up over K = 1 | collisions | s per case |")
    print("|---|---|---|---|---|---|")
    rows = []
    for k, res in results.items():
        ok, steps = res["success"], res["steps"].double()
        row = dict(agents=k, success=ok.double().mean().item(), mean_steps=steps[ok].mean().item())
        if base is not None:
            both = ok & base["success"]
            row["speedup"] = (base["steps"].double()[both] / steps[both]).mean().item()
        row.update(collisions=res["collisions"].double().mean().item(), seconds=res["seconds"])
        rows.append(row)
        speed = f"{row['speedup']:.2f}x" if "speedup" in row else "-"
        cols = f"{row['success']:.1%} | {row['mean_steps']:.2f} | {speed} | {row['collisions']:.2f}"
        print(f"| {k} | {cols} | {row['seconds']:.2f} |")
    if args.out:
        runs = {
            str(k): [
                dict(case=name, starts=cells, steps=int(s), success=bool(ok), fraction_covered=round(float(f), 4))
                for name, cells, s, ok, f in zip(
                    built.names, res["cells"], res["steps"], res["success"], res["fraction_covered"], strict=True
                )
            ]
            for k, res in results.items()
        }
        header = dict(cases=len(built), seed=args.seed, table=rows)
        Path(args.out).write_text(jsonio.runs_json(header, runs))


if __name__ == "__main__":
    main()
