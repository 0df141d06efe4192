"""The held-out cases of the DQN tables, and every checkpoint scored on them beside the baselines.

    python benchmarks/dqn_heldout.py --checkpoints checkpoints/dqn.pt [more.pt ...] \
        [--tabular checkpoints/tabular_random.pt] [--cases 256] [--seed 20261214] [--json OUT.json]

Cases: (object, start cell) pairs drawn by a world seeded ``--seed`` (training uses seed 0 and
validation 1000003 in configs/dqn_*.yaml), objects with an uncoverable point left out. They are
written to ``benchmarks/heldout_cases.json`` so ``deepcov evaluate --cases`` and ``deepcov compare
--cases`` run on the very same cases. The table is ``deepcov compare``'s (docs/metrics.md): success
rate, mean steps of the successful episodes, the mean over them of steps / the oracle's fewest steps
on the same case, collisions per episode.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch

from deepcov.eval.scoring import run_episodes, summarize
from deepcov.experiments.compare import compare, format_table, load_learned
from deepcov.sim import oracle
from deepcov.sim.config import WorldConfig
from deepcov.sim.world import World

CASES_FILE = Path(__file__).with_name("heldout_cases.json")


def heldout_cases(n: int, seed: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """n cases with every point coverable: shapes [n, 3], start cells [n], oracle optimum [n]."""
    world = World(WorldConfig(), seed=seed)
    state = world.reset(batch_size=2 * n)
    opt = oracle.optimal_steps(world, state.shape).gather(1, state.cell[:, None]).squeeze(1)
    keep = (opt > 0).nonzero().squeeze(1)[:n]
    return state.shape[keep], state.cell[keep], opt[keep]


def score(world: World, policy, shapes, cells, optimum) -> dict:
    """``evaluation.summarize`` of one greedy episode per case, and the episodes' wall time."""
    t = time.perf_counter()
    with torch.no_grad():
        results = run_episodes(world, policy, shapes, cells)
    return dict(**summarize(results, optimum.tolist()), wall_s=time.perf_counter() - t)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--checkpoints", nargs="*", default=["checkpoints/dqn.pt"])
    p.add_argument("--tabular", default="checkpoints/tabular_random.pt")
    p.add_argument("--cases", type=int, default=256)
    p.add_argument("--seed", type=int, default=20261214)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--json", help="write the rows here too")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    shapes, cells, optimum = heldout_cases(args.cases, args.seed)
    pairs = zip(shapes.tolist(), cells.tolist(), strict=True)
    CASES_FILE.write_text(json.dumps([dict(a=a, b=b, c=c, start_cell=s) for (a, b, c), s in pairs]))
    wanted = {"dqn": args.checkpoints or None, "tabular": [args.tabular] if args.tabular else None}
    learned, _ = load_learned(wanted, explicit={"dqn"})
    rows = compare(shapes.double(), cells, learned).rows
    print(f"{len(cells)} held-out cases (seed {args.seed}); oracle mean optimum {optimum.double().mean():.3f} steps")
    print(format_table(rows))
    if args.json:
        Path(args.json).write_text(json.dumps(dict(seed=args.seed, cases=len(cells), rows=rows), indent=1))


if __name__ == "__main__":
    main()
