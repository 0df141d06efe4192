"""Checkpoints of one method over training seeds, scored on the held-out cases: mean and 95 % CI over the seeds.

    python benchmarks/seed_ci.py runs/distill/plain_s0.pt runs/distill/plain_s1.pt runs/distill/plain_s2.pt

Each checkpoint runs one greedy episode per case of ``--cases`` (default ``benchmarks/heldout_cases.json``) as
``deepcov compare`` runs it (all in one comparison, so in one world); the table gives each one's success rate and
mean ratio to the oracle's fewest steps (over its successful episodes), then their mean with the 95 % bootstrap
interval over the checkpoints (``deepcov.experiments.stats.aggregate``), for a method whose runs are not a ``deepcov sweep`` (a
benchmark's, say).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from deepcov.eval.scoring import load_cases
from deepcov.experiments.compare import compare, load_learned
from deepcov.experiments.stats import aggregate

CASES_FILE = Path(__file__).with_name("heldout_cases.json")


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("checkpoints", nargs="+", help="DQN checkpoints, one per training seed")
    p.add_argument("--cases", default=str(CASES_FILE))
    args = p.parse_args(argv)
    shapes, cells = load_cases(args.cases)
    learned, _ = load_learned({"dqn": args.checkpoints}, {"dqn"})  # one world, one oracle solve for all
    rows = [r for r in compare(shapes, cells, learned, progress=False).rows if r["checkpoint"] is not None]
    for r in rows:
        ratio = r["ratio_to_optimal"]
        print(f"{r['checkpoint']}: success {r['success_rate']:.3f}, ratio {'-' if ratio is None else f'{ratio:.3f}'}")
    for key in ("success_rate", "ratio_to_optimal"):
        agg = aggregate([r[key] for r in rows])
        lo, hi = agg["ci"]
        print(f"{key} over {len(rows)} checkpoints: {agg['mean']:.3f} [{lo:.3f}, {hi:.3f}]")


if __name__ == "__main__":
    main()
