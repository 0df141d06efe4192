"""The value of a team: the joint optimum of K = 1..4 agents against the single-agent optimum on held-out bells.

On the first ``--cases`` cases of the shipped ``deepcov/cases/heldout.json`` (default 64): agent 0 starts at the
case's ``start_cell``; agents 1..K-1 start at cells drawn by ``team_starts``: a permutation, seeded with
``--seed`` + the case's index, of the free cells that the case's start reaches (so no start is walled in a
pocket), first cells first, so the K-agent starts are the (K-1)-agent starts and one more. Prints a markdown
table (mean fewest steps, mean and minimum ratio single / joint, how often the witness stage sufficed, seconds
per case; the greedy team's success rate and mean steps / joint optimum on its successful cases) and writes
``--out`` as JSON.

    python benchmarks/team_value.py [--cases 64] [--agents 1 2 3 4] [--seed 31] [--out docs/team_value.json]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch

from deepcov.sim.cases import read_cases
from deepcov.sim.team import TeamGreedy, TeamWorld, run_team, team_starts
from deepcov.sim.team_oracle import joint_optimum
from deepcov.sim.world import World
from deepcov.util import jsonio

HELDOUT = Path(__file__).resolve().parents[1] / "deepcov" / "cases" / "heldout.json"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=64)
    parser.add_argument("--agents", type=int, nargs="+", default=[1, 2, 3, 4])
    parser.add_argument("--seed", type=int, default=31)
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    torch.set_num_threads(1)
    world = World()
    cases = read_cases(HELDOUT, world)[: args.cases]
    rows, per_k = [], {k: [] for k in args.agents}
    for i in range(len(cases)):
        shape, start = cases.objects[i], int(cases.start_cells[i])
        for k in args.agents:
            starts = team_starts(world, shape, start, k, args.seed + i)
            t0 = time.perf_counter()
            plan = joint_optimum(world, shape, starts)
            seconds = time.perf_counter() - t0
            per_k[k].append(dict(case=i, starts=starts, steps=plan.steps, method=plan.method, seconds=seconds))
    greedy = {}
    for k, runs in per_k.items():  # the greedy team (TeamGreedy) on the same cases and starts, all in one batch
        team = TeamWorld(world, k)
        starts = torch.tensor([r["starts"] for r in runs])
        state = team.reset(shapes=world.as_objects(cases.objects), start_cells=starts)
        greedy[k] = run_team(team, state, TeamGreedy())
    single = torch.tensor([r["steps"] for r in per_k[1]], dtype=torch.float64) if 1 in per_k else None
    print(f"{len(cases)} held-out cases\n")
    head = "| K | mean fewest steps | single / joint (mean) | (min) | witness enough | s per case |"
    print(head + " greedy team: success, steps / joint optimum |")
    print("|---|---|---|---|---|---|---|")
    for k, runs in per_k.items():
        steps = torch.tensor([r["steps"] for r in runs], dtype=torch.float64)
        ratio = single / steps if single is not None else torch.full_like(steps, float("nan"))
        witness = sum(r["method"] == "witness" for r in runs) / len(runs)
        secs = sum(r["seconds"] for r in runs) / len(runs)
        row = dict(agents=k, mean_steps=steps.mean().item(), ratio_mean=ratio.mean().item())
        row.update(ratio_min=ratio.min().item(), witness=witness, seconds=secs)
        ok = greedy[k]["success"]
        row.update(greedy_success=ok.double().mean().item())
        row.update(greedy_ratio=(greedy[k]["steps"][ok].double() / steps[ok]).mean().item())
        rows.append(row)
        cols = f"{row['mean_steps']:.2f} | {row['ratio_mean']:.2f}x | {row['ratio_min']:.2f}x | {witness:.0%}"
        print(f"| {k} | {cols} | {secs:.2f} | {row['greedy_success']:.1%}, {row['greedy_ratio']:.2f}x |")
    if args.out:
        header = dict(cases=len(cases), seed=args.seed, table=rows)
        Path(args.out).write_text(jsonio.runs_json(header, {str(k): v for k, v in per_k.items()}))


if __name__ == "__main__":
    main()
