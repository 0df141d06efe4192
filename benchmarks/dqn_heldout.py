"""Held-out evaluation of DQN checkpoints against the oracle, the greedy heuristic and the tabular reference.

    .venv/bin/python benchmarks/dqn_heldout.py --checkpoints checkpoints/dqn.pt [more.pt ...] \
        [--tabular checkpoints/tabular_random.pt] [--cases 256] [--seed 20261214] [--json OUT.json]

Cases: (object, start cell) pairs drawn by a world seeded ``--seed`` (training uses seed 0 and
validation 1000003 in configs/dqn_*.yaml), objects with an uncoverable point left out. They are
written to ``benchmarks/heldout_cases.json`` so ``deepcov evaluate --cases`` runs on the very same
cases. Every policy runs one greedy episode per case in its checkpoint's world (grid or
continuous kinematics); ``steps / optimum`` divides mean steps (failures count their 100 steps)
by the grid oracle's mean optimum on the same cases (for continuous kinematics a reference only).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch

from deepcov import oracle
from deepcov.config import WorldConfig
from deepcov.evaluation import run_episodes
from deepcov.learners import checkpoint_config, policy_for_checkpoint
from deepcov.policies import GreedyPolicy
from deepcov.runs import load_checkpoint
from deepcov.world import World

CASES_FILE = Path(__file__).with_name("heldout_cases.json")


def heldout_cases(n: int, seed: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """n cases with every point coverable: shapes [n, 3], start cells [n], oracle optimum [n]."""
    world = World(WorldConfig(), seed=seed)
    state = world.reset(batch_size=2 * n)
    opt = oracle.optimal_steps(world, state.shape).gather(1, state.cell[:, None]).squeeze(1)
    keep = (opt > 0).nonzero().squeeze(1)[:n]
    return state.shape[keep], state.cell[keep], opt[keep]


def score(world: World, policy, shapes, cells, optimum) -> dict:
    t = time.perf_counter()
    results = run_episodes(world, policy, shapes, cells)
    wall = time.perf_counter() - t
    steps = torch.tensor([r["steps"] for r in results], dtype=torch.float64)
    success = torch.tensor([r["success"] for r in results])
    opt = optimum.to(torch.float64)
    return dict(
        success_rate=success.double().mean().item(),
        mean_steps=steps.mean().item(),
        steps_over_optimum=(steps.mean() / opt.mean()).item(),
        mean_case_ratio=(steps / opt).mean().item(),
        success_steps_over_optimum=(steps[success].mean() / opt[success].mean()).item() if success.any() else None,
        mean_collisions=sum(r["collisions"] for r in results) / len(results),
        wall_s=wall,
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--checkpoints", nargs="*", default=["checkpoints/dqn.pt"])
    p.add_argument("--tabular", default="checkpoints/tabular_random.pt")
    p.add_argument("--cases", type=int, default=256)
    p.add_argument("--seed", type=int, default=20261214)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--json", help="write the results here too")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    shapes, cells, optimum = heldout_cases(args.cases, args.seed)
    pairs = zip(shapes.tolist(), cells.tolist(), strict=True)
    CASES_FILE.write_text(json.dumps([dict(a=a, b=b, c=c, start_cell=s) for (a, b, c), s in pairs]))
    rows = {"oracle": dict(success_rate=1.0, mean_steps=optimum.double().mean().item(), steps_over_optimum=1.0)}
    grid = World(WorldConfig(), seed=0)
    rows["greedy heuristic"] = score(grid, GreedyPolicy(), shapes, cells, optimum)
    for path in [*args.checkpoints, args.tabular]:
        if not Path(path).is_file():
            print(f"skipped {path}: not there")
            continue
        data = load_checkpoint(path)
        config = checkpoint_config(data)
        world = World(config.world.model_copy(update={"shapes": None}), seed=0)
        settings = config.settings
        observation = settings.env.observation if data["learner"] == "dqn" else ""
        label = f"{data['learner']} {observation} {config.world.kinematics} ({path})"
        rows[label] = score(world, policy_for_checkpoint(data, world), shapes, cells, optimum)
    print(f"{len(cells)} held-out cases (seed {args.seed}); oracle mean optimum {optimum.double().mean():.3f} steps")
    print("| policy | success | mean steps | steps / optimum | successes: steps / optimum | collisions | wall s |")
    print("|-|-|-|-|-|-|-|")
    for name, r in rows.items():
        succ = r.get("success_steps_over_optimum")
        succ = "" if succ is None else f"{succ:.3f}"
        print(
            f"| {name} | {r['success_rate']:.3f} | {r['mean_steps']:.2f} | {r['steps_over_optimum']:.3f} | "
            f"{succ} | {r.get('mean_collisions', 0):.2f} | {r.get('wall_s', 0):.1f} |"
        )
    if args.json:
        Path(args.json).write_text(json.dumps(dict(seed=args.seed, cases=len(cells), rows=rows), indent=1))


if __name__ == "__main__":
    main()
