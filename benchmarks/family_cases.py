"""Held-out cases of every shape family, as cases files for ``deepcov evaluate`` and ``deepcov compare``.

    python benchmarks/family_cases.py [--cases 200] [--seed 2024] [--out-dir benchmarks/family_cases]

For each family of ``deepcov.sim.objects.FAMILIES`` writes ``OUT_DIR/<family>.json``: ``--cases`` (object,
start cell) pairs drawn by a world whose mix is that family alone, seeded ``--seed`` (training uses
seed 0 and validation 1000003 in configs/dqn_objects.yaml), by the learners' validation rule
(``evaluation.validation_set``: every point coverable from a cell the start reaches). Bells are
written as ``{"a", "b", "c", "start_cell"}``, the other families as ``{"points", "start_cell"}``.
Also prints, per family, the share of random objects (as training draws them, 200 with ``--seed``)
that have a point no free cell covers, and their mean number of free cells.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from deepcov.eval.scoring import validation_set
from deepcov.sim.config import WorldConfig
from deepcov.sim.objects import FAMILIES
from deepcov.sim.world import World, coverable_points


def family_cases(name: str, n: int, seed: int) -> list[dict]:
    world = World(WorldConfig(families={name: 1.0}, dtype="float64"), seed=seed)
    objects, cells = validation_set(world, n, seed)
    if objects.ndim == 2:
        pairs = zip(objects.tolist(), cells.tolist(), strict=True)
        return [dict(zip("abc", o, strict=True), start_cell=c) for o, c in pairs]
    rounded = [[[round(x, 6), round(y, 6)] for x, y in o] for o in objects.tolist()]
    return [{"points": o, "start_cell": c} for o, c in zip(rounded, cells.tolist(), strict=True)]


def family_stats(name: str, seed: int, n: int = 200) -> tuple[float, float]:
    """(share of objects with an uncoverable point, mean free cells) of n random objects of a family."""
    world = World(WorldConfig(families={name: 1.0}, dtype="float64"), seed=seed)
    state = world.reset(batch_size=n)
    cover = coverable_points(world.visibility_table(state.points), state.free)
    return float((~cover.all(-1)).double().mean()), float(state.free.double().sum(-1).mean())


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cases", type=int, default=200)
    p.add_argument("--seed", type=int, default=2024)
    p.add_argument("--out-dir", default="benchmarks/family_cases")
    args = p.parse_args()
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for name in FAMILIES:
        path = out / f"{name}.json"
        path.write_text(json.dumps(family_cases(name, args.cases, args.seed)) + "\n")
        share, free = family_stats(name, args.seed)
        print(f"wrote {path}; {name}: {share:.1%} of objects with an uncoverable point, {free:.1f} free cells")


if __name__ == "__main__":
    main()
