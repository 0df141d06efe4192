"""Checkpoints on the held-out cases of every shape family, against the oracle.

    python benchmarks/family_heldout.py --checkpoints checkpoints/dqn_objects.pt [more.pt ...] \
        [--cases-dir benchmarks/family_cases] [--families bell box ...] [--limit N] [--json OUT.json]

For each family's cases file (``benchmarks/family_cases.py``) the oracle's fewest steps are computed
once; every checkpoint's greedy policy runs one episode per case in its checkpoint's world (random-object
mode, the cases' objects given at reset). Rows: success rate, mean steps of the successful episodes and
the mean over them of steps / the oracle's fewest steps on the same case (``deepcov compare``'s
definitions). Prints a markdown table, one row per family, a column pair per checkpoint.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from deepcov.eval.scoring import evaluation_world, load_cases, run_episodes
from deepcov.experiments.compare import row as summary_row
from deepcov.learners import checkpoint_config, policy_for_checkpoint
from deepcov.runs.checkpoints import load_checkpoint
from deepcov.sim.config import WorldConfig
from deepcov.sim.objects import FAMILIES
from deepcov.sim.oracle import case_optimal_steps


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--checkpoints", nargs="+", required=True)
    p.add_argument("--cases-dir", default="benchmarks/family_cases")
    p.add_argument("--families", nargs="+", default=list(FAMILIES))
    p.add_argument("--limit", type=int, help="only the first N cases of each file")
    p.add_argument("--json", help="also write the rows here")
    args = p.parse_args()
    loaded = {path: load_checkpoint(path) for path in args.checkpoints}
    worlds = {path: evaluation_world(checkpoint_config(data).world) for path, data in loaded.items()}
    oracle_world = evaluation_world(WorldConfig())
    rows = []
    for name in args.families:
        shapes, cells = load_cases(Path(args.cases_dir) / f"{name}.json")
        shapes, cells = shapes[: args.limit], cells[: args.limit]
        optimum = case_optimal_steps(oracle_world, shapes, cells).cpu()
        row = {"family": name, "cases": len(cells), "optimal_mean_steps": optimum.double().mean().item()}
        for path, data in loaded.items():
            world = worlds[path]
            episodes = run_episodes(world, policy_for_checkpoint(data, world), shapes, cells)
            row[path] = summary_row(path, episodes, optimum)
        rows.append(row)
        print(json.dumps(row), flush=True)
    header = "| family | cases | optimum |" + "".join(f" {p}: success | steps | / optimum |" for p in loaded)
    print(header)
    print("|---|---:|---:|" + "---:|---:|---:|" * len(loaded))
    for row in rows:
        cols = [row["family"], str(row["cases"]), f"{row['optimal_mean_steps']:.2f}"]
        for path in loaded:
            r = row[path]
            cols += [f"{r['success_rate']:.3f}", _fmt(r["mean_steps"]), _fmt(r["ratio_to_optimal"], ".3f")]
        print("| " + " | ".join(cols) + " |")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1) + "\n")


def _fmt(value, spec: str = ".2f") -> str:
    return "-" if value is None else format(value, spec)


if __name__ == "__main__":
    main()
