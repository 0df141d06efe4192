"""Team learners on held-out bells against the joint optimum and the greedy team (docs/team.md §6).

The cases are those of benchmarks/team_value.py: the first ``--cases`` of the shipped ``deepcov/cases/heldout.json``
(seed ``HELDOUT_BELLS``, which no training run uses), agent 0 at the case's ``start_cell`` and the others drawn by
``deepcov.sim.team.team_starts`` seeded with ``--seed`` + the case's index (31 by default, as team_value.py). Every
checkpoint (a file or a shipped name; its ``world.agents`` must be ``--agents``, unless it reads its nearest
teammates, ``env.teammates: nearest``, and plays every K) plays one greedy episode per
case; so do the greedy team (``TeamGreedy``) and a random team. Prints a markdown table (success rate with its
95 % Wilson interval, mean steps of the successful episodes, their mean ratio to the joint optimum of the same
case with a 95 % bootstrap interval, collisions per episode) and writes ``--out`` as JSON.

    python benchmarks/team_learners.py [--agents 2] [--cases 256] [--checkpoints team2 runs/x/checkpoint.pt ...]
        [--group NAME=CKPT,CKPT,...] [--write-cases deepcov/cases/team_heldout2.json] [--optima docs/team_value.json]
        [--out docs/team_learners.json]

``--group`` scores training seeds together: each checkpoint as above, then one row of their mean over the seeds
with a 95 % bootstrap interval over the seeds (``deepcov stats``' ``aggregate``), with each run's frames and wall
time.

``--write-cases`` writes the team cases file (``"start_cells"``), so that ``deepcov evaluate --checkpoint team2
--cases team_heldout2 --json`` and ``deepcov compare --cases team_heldout2`` score the same cases.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import torch

from deepcov.eval.scoring import evaluation_world
from deepcov.experiments.stats import aggregate
from deepcov.learners import checkpoint_config, policy_for_checkpoint
from deepcov.runs import shipped
from deepcov.runs.checkpoints import load_checkpoint
from deepcov.sim.cases import read_cases
from deepcov.sim.team import TeamGreedy, TeamWorld, run_team, team_cases
from deepcov.sim.team_oracle import joint_optimum
from deepcov.sim.world import World

HELDOUT = Path(__file__).resolve().parents[1] / "deepcov" / "cases" / "heldout.json"


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    p = k / n
    centre, half = p + z * z / (2 * n), z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return (centre - half) / (1 + z * z / n), (centre + half) / (1 + z * z / n)


def bootstrap(values: torch.Tensor, n: int = 2000) -> tuple[float, float]:
    if values.numel() == 0:
        return math.nan, math.nan
    gen = torch.Generator().manual_seed(0)
    means = values[torch.randint(values.numel(), (n, values.numel()), generator=gen)].mean(1)
    return means.quantile(0.025).item(), means.quantile(0.975).item()


def score(world: World, policy, objects, starts, optimum: torch.Tensor) -> dict:
    team = TeamWorld(world, starts.shape[1])
    state = team.reset(shapes=world.as_objects(objects), start_cells=starts)
    with torch.no_grad():
        out = run_team(team, state, policy)
    ok = out["success"]
    ratio = out["steps"][ok].double() / optimum[ok].double()
    n, wins = len(ok), int(ok.sum())
    return dict(
        success_rate=wins / n,
        success_ci=wilson(wins, n),
        mean_steps=out["steps"][ok].double().mean().item() if wins else None,
        ratio_to_optimal=ratio.mean().item() if wins else None,
        ratio_ci=bootstrap(ratio),
        collisions=out["collisions"].double().mean().item(),
        steps=out["steps"].tolist(),
        success=ok.tolist(),
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agents", type=int, default=2)
    parser.add_argument("--cases", type=int, default=256)
    parser.add_argument("--seed", type=int, default=31)
    parser.add_argument("--checkpoints", nargs="*", default=[])
    parser.add_argument("--group", action="append", default=[], metavar="NAME=CKPT,CKPT")
    parser.add_argument("--write-cases", default=None)
    parser.add_argument(
        "--optima", default=None, help="benchmarks/team_value.py's --out (docs/team_value.json): its joint optima"
    )
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    torch.set_num_threads(1)
    world = World()
    cases = read_cases(HELDOUT, world)[: args.cases]
    starts = team_cases(world, cases.objects, cases.start_cells, args.agents, args.seed)
    if args.write_cases:
        rows = [
            dict(a=a, b=b, c=c, start_cells=s)
            for (a, b, c), s in zip(cases.objects.tolist(), starts.tolist(), strict=True)
        ]
        Path(args.write_cases).write_text("[\n" + ",\n".join(json.dumps(r) for r in rows) + "\n]\n")
    t0 = time.perf_counter()
    known = {}
    if args.optima:  # the same cases and starts, solved by team_value.py
        stored = json.loads(Path(args.optima).read_text())["runs"].get(str(args.agents), [])
        known = {r["case"]: r["steps"] for r in stored if r["starts"] == starts[r["case"]].tolist()}

    def solve(i: int) -> int:
        return known[i] if i in known else joint_optimum(world, cases.objects[i], starts[i].tolist()).steps

    optimum = torch.tensor([solve(i) for i in range(len(starts))])
    print(f"{len(starts)} held-out cases, {args.agents} agents; joint optimum in {time.perf_counter() - t0:.0f} s\n")

    def entrant(path: str):
        data = load_checkpoint(shipped.resolve_checkpoint(path))
        config = checkpoint_config(data)
        w = evaluation_world(config.world)
        policy = policy_for_checkpoint(data, w)
        if not policy.plays(args.agents):  # its own K, or any with the nearest-teammates encoding
            raise SystemExit(f"{path}: a team of {config.world.agents}, not {args.agents}")
        label = f"{config.settings.loss.mixer} ({path}, {data['frames']} frames)"
        return label, policy, w, dict(frames=data["frames"], wall_s=data.get("wall_s"))

    entrants = [entrant(path)[:3] for path in args.checkpoints]
    gen = torch.Generator().manual_seed(0)

    def random_team(team, state):
        return torch.randint(0, team.config.n_actions, state.cell.shape, generator=gen)

    entrants += [("greedy team", TeamGreedy(), world), ("random team", random_team, world)]
    rows = []
    print("| policy | success (95 % CI) | mean steps | steps / joint optimum (95 % CI) | collisions |")
    print("|---|---|---|---|---|")
    for label, policy, w in entrants:
        row = dict(policy=label, **score(w, policy, cases.objects, starts, optimum))
        rows.append(row)
        lo, hi = row["success_ci"]
        rlo, rhi = row["ratio_ci"]
        steps = "-" if row["mean_steps"] is None else f"{row['mean_steps']:.2f}"
        ratio = "-" if row["ratio_to_optimal"] is None else f"{row['ratio_to_optimal']:.3f}x ({rlo:.3f}-{rhi:.3f})"
        succ = f"{row['success_rate']:.1%} ({lo:.1%}-{hi:.1%})"
        print(f"| {label} | {succ} | {steps} | {ratio} | {row['collisions']:.2f} |")
    print(f"| joint optimum | 100.0 % | {optimum.double().mean().item():.2f} | 1.000x | 0.00 |")
    groups = {}
    for spec in args.group:
        name, _, paths = spec.partition("=")
        seeds = []
        for path in paths.split(","):
            label, policy, w, run = entrant(path)
            row = dict(policy=label, **run, **score(w, policy, cases.objects, starts, optimum))
            seeds.append({k: v for k, v in row.items() if k not in ("steps", "success")})
        groups[name] = dict(seeds=seeds, **{k: aggregate([r[k] for r in seeds]) for k in GROUP_KEYS})
        print(f"\n{name}, {len(seeds)} seeds: " + _group_line(groups[name]))
        for r in seeds:
            print(f"  {r['policy']}: success {r['success_rate']:.1%}, {r['ratio_to_optimal']:.3f}x, {r['wall_s']} s")
    if args.out:
        summary = [{k: v for k, v in r.items() if k not in ("steps", "success")} for r in rows]
        out = dict(cases=len(starts), agents=args.agents, seed=args.seed, optimum=optimum.tolist(), rows=summary)
        out["groups"] = groups
        out["per_case"] = {r["policy"]: dict(steps=r["steps"], success=r["success"]) for r in rows}
        Path(args.out).write_text(json.dumps(out) + "\n")


GROUP_KEYS = ("success_rate", "mean_steps", "ratio_to_optimal", "collisions")


def _group_line(group: dict) -> str:
    def cell(key, spec):
        g = group[key]
        return "-" if g["mean"] is None else f"{g['mean']:{spec}} [{g['ci'][0]:{spec}}, {g['ci'][1]:{spec}}]"

    return (
        f"success {cell('success_rate', '.3f')}, mean steps {cell('mean_steps', '.2f')}, steps / joint optimum "
        f"{cell('ratio_to_optimal', '.3f')}, collisions {cell('collisions', '.2f')} (mean [95 % CI] over seeds)"
    )


if __name__ == "__main__":
    main()
