"""Time and frames to a held-out quality, over the seeds of a sweep (or any run directories).

    python benchmarks/time_to_ratio.py runs/sweep_after            # every trial of a deepcov sweep
    python benchmarks/time_to_ratio.py runs/a runs/b --json out.json
    python benchmarks/time_to_ratio.py runs/points_s0 --targets 1.15 1.10   # other ratios to reach

Every periodic checkpoint of each run is scored on the 256 held-out cases (``benchmarks/heldout_cases.json``,
``benchmarks/dqn_speed.py``'s ``checkpoint_curve``); for each run, the training time and frames of the first
checkpoint with at least 99 % success and at most 1.15x (then 1.05x; ``--targets``) the optimum
(``ratio_to_optimal``), and over the runs the mean with its 95 % bootstrap interval (``deepcov.experiments.stats``; a run
that never reaches it is counted apart, not averaged). Checkpoints are as frequent as the runs'
``logger.checkpoint_every_frames``, so times are upper bounds at that resolution.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from dqn_speed import checkpoint_curve, first_reaching  # noqa: E402

from deepcov.experiments.stats import aggregate  # noqa: E402

TARGETS = (1.15, 1.05)


def run_dirs(paths: list[str]) -> list[Path]:
    """Run directories: a sweep directory stands for its trials (``trials/*``)."""
    out = []
    for p in map(Path, paths):
        out += sorted(q for q in (p / "trials").iterdir() if q.is_dir()) if (p / "trials").is_dir() else [p]
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", help="run directories or deepcov sweep directories")
    p.add_argument("--json", help="also write the per-run curves and the aggregates here")
    p.add_argument("--targets", nargs="+", type=float, default=TARGETS, help="ratios to the optimum to reach")
    args = p.parse_args()
    targets = tuple(args.targets)
    runs = {}
    for run in run_dirs(args.runs):
        curve = checkpoint_curve(run)
        final = curve.pop()
        runs[str(run)] = dict(final=final, curve=curve, **{str(t): first_reaching(curve, t) for t in targets})
        reach = [runs[str(run)][str(t)] for t in targets]
        cells = [
            f"to {t}x " + (f"{r['wall_s']:.0f} s ({r['frames']:,} frames)" if r else "not reached")
            for t, r in zip(targets, reach, strict=True)
        ]
        print(
            f"{run.name}: {'; '.join(cells)}; final {final['frames']:,} frames, success "
            f"{final['success_rate']:.3f}, ratio {final['ratio_to_optimal']:.3f}",
            flush=True,
        )
    summary = {}
    for t in targets:
        reached = [r[str(t)] for r in runs.values() if r[str(t)]]
        summary[str(t)] = dict(
            reached=len(reached),
            runs=len(runs),
            wall_s=aggregate([r["wall_s"] for r in reached]),
            frames=aggregate([r["frames"] for r in reached]),
        )
        w = summary[str(t)]["wall_s"]
        ci = f"{w['mean']:.0f} s [{w['ci'][0]:.0f}, {w['ci'][1]:.0f}]" if reached else "-"
        print(f"to {t}x: reached by {len(reached)} of {len(runs)} runs; time {ci}")
    finals = [r["final"] for r in runs.values()]
    for key in ("success_rate", "ratio_to_optimal"):
        a = aggregate([f[key] for f in finals])
        summary[f"final_{key}"] = a
        print(f"final {key}: {a['mean']:.3f} [{a['ci'][0]:.3f}, {a['ci'][1]:.3f}]")
    if args.json:
        Path(args.json).write_text(json.dumps(dict(runs=runs, summary=summary), indent=1))


if __name__ == "__main__":
    main()
