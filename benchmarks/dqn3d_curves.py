"""The 3D DQN's learning curve over training seeds: validation success and steps / greedy next-best-view's, against
frames and against wall time, the mean over the seeds with its 95 % bootstrap interval (``deepcov.experiments.stats``),
and other runs (e.g. the rewards-only learner) drawn beside it as single lines.

Each run's validation history is read from its checkpoint (a final ``checkpoint.pt`` or a periodic one); the
seeds are aligned on their validation frames (every run of one config validates at the same frames; a seed that
stopped earlier leaves the later points to the others).

    python benchmarks/dqn3d_curves.py --seeds runs/dqn3d_s0/checkpoint.pt runs/dqn3d_s1/checkpoint.pt ... \
        [--other "rewards only=runs/dqn3d_rewards/checkpoints/step_000200064.pt"] [--out docs/dqn3d_learning_curve.png]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import torch  # noqa: E402

from deepcov.experiments.stats import aggregate  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
METRICS = (("success_rate", "validation success"), ("ratio_to_greedy", "steps / greedy next-best-view"))


def history(path: str) -> list[dict]:
    return torch.load(path, map_location="cpu", weights_only=False)["history"]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", nargs="+", required=True, help="checkpoints of one config over training seeds")
    p.add_argument("--other", action="append", default=[], metavar="LABEL=CKPT", help="another run, one line")
    p.add_argument("--out", type=Path, default=ROOT / "docs" / "dqn3d_learning_curve.png")
    args = p.parse_args()

    runs = [history(path) for path in args.seeds]
    frames = sorted({h["frames"] for run in runs for h in run})
    fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), sharey="row")
    for row, (key, label) in enumerate(METRICS):
        for col, x_key in enumerate(("frames", "wall_s")):
            ax = axes[row, col]
            xs, means, lows, highs = [], [], [], []
            for f in frames:
                points = [h for run in runs for h in run if h["frames"] == f]
                stats = aggregate([h[key] for h in points])
                if stats["mean"] is None:
                    continue
                xs.append(sum(h[x_key] for h in points) / len(points))
                means.append(stats["mean"])
                lows.append(stats["ci"][0])
                highs.append(stats["ci"][1])
            ax.plot(xs, means, color="C0", label=f"dqn3d, mean of {len(runs)} seeds")
            ax.fill_between(xs, lows, highs, color="C0", alpha=0.25, label="95 % interval")
            for i, spec in enumerate(args.other):
                name, path = spec.split("=", 1)
                run = [h for h in history(path) if h[key] is not None]
                ax.plot([h[x_key] for h in run], [h[key] for h in run], color=f"C{i + 1}", marker=".", label=name)
            if key == "ratio_to_greedy":
                ax.axhline(1.0, color="grey", lw=0.8, ls="--")
            ax.set_xlabel("environment frames" if x_key == "frames" else "wall time, s (set-up included)")
            if col == 0:
                ax.set_ylabel(label)
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("The 3D DQN on 64 validation meshes (greedy next-best-view as demonstrator)")
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(args.out)


if __name__ == "__main__":
    main()
