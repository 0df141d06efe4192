"""Environment steps per second of the continuous 3D world against the lattice world (docs/continuous3d.md §4).

One torch thread; a batch of ``--batch`` episodes on the first ``--batch`` held-out meshes (one mesh each, as a
training batch spreads over its library), each from its case's start. The lattice world steps random lattice
actions (a table lookup); the continuous world random points of its box (every step traced), and the same random
lattice actions (traced as well: the same poses as the lattice world's). Finished episodes are reset to their start.
Each figure is the median of ``--repeats`` runs of ``--steps`` steps after a warm-up.

    python benchmarks/continuous3d_speed.py [--batch 32] [--steps 30] [--repeats 3] [--json]
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

from deepcov.runs import shipped
from deepcov.sim.interface import replace_rows
from deepcov.sim3d.cases import build_cases, read_cases
from deepcov.util import jsonio
from deepcov.worlds.space import continuous_cases


def steps_per_second(world, start, draw, steps: int) -> float:
    state = start
    t0 = time.perf_counter()
    for _ in range(steps):
        out = world.step(state, draw())
        state = out.state
        done = out.done.nonzero().squeeze(1)
        if done.numel():
            state = replace_rows(state, done, start.index(done))
    return steps * start.batch_size / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=32)
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    config, cases = read_cases(shipped.resolve_cases("world3d/heldout"))
    lattice = build_cases(cases[: args.batch], config, "score", cache=True)
    continuous = continuous_cases(lattice)
    gen = torch.Generator().manual_seed(0)
    b, a = args.batch, config.n_actions
    runs = {
        "lattice world, lattice actions": (lattice, lambda: torch.randint(a, (b,), generator=gen)),
        "continuous world, points of the box": (
            continuous,
            lambda: continuous.world.from_unit(torch.rand(b, 6, generator=gen) * 2 - 1),
        ),
        "continuous world, lattice actions": (continuous, lambda: torch.randint(a, (b,), generator=gen)),
    }
    rows = {}
    for name, (built, draw) in runs.items():
        steps_per_second(built.world, built.start, draw, 2)  # warm-up
        rates = [steps_per_second(built.world, built.start, draw, args.steps) for _ in range(args.repeats)]
        rows[name] = {"steps_per_s": statistics.median(rates), "min": min(rates), "max": max(rates)}
    if args.json:
        print(jsonio.dumps({"batch": b, "threads": 1, "rows": rows}))
        return
    print(f"batch {b}, one thread, the first {b} held-out meshes; median of {args.repeats} runs of {args.steps} steps")
    for name, r in rows.items():
        print(f"{name:40s} {r['steps_per_s']:12,.0f} steps/s  ({r['min']:,.0f} to {r['max']:,.0f})")


if __name__ == "__main__":
    main()
