"""Learning curves of DQN runs from their checkpoints' validation history.

    .venv/bin/python benchmarks/dqn_curve.py --out docs/dqn_learning_curve.png \
        runs/dqn_random/checkpoint.pt:grid,rich runs/dqn_plain/checkpoint.pt:grid,plain ...

Each argument is CHECKPOINT[:LABEL]. Top: the validation ratio to the oracle's optimum
(``ratio_to_optimal``, docs/metrics.md; checkpoints made before it hold ``steps_over_optimum``,
mean steps / mean optimum) against frames (log scale; 1 is optimal, the dashed line the 1.15
target); bottom: success rate.
"""

from __future__ import annotations

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from deepcov.runs import load_checkpoint  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", help="CHECKPOINT[:LABEL]")
    p.add_argument("--out", default="docs/dqn_learning_curve.png")
    args = p.parse_args()
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for spec in args.runs:
        path, _, label = spec.partition(":")
        history = load_checkpoint(path)["history"]
        frames = [h["frames"] for h in history]
        ratio = "ratio_to_optimal" if "ratio_to_optimal" in history[0] else "steps_over_optimum"
        values = [float("nan") if h[ratio] is None else h[ratio] for h in history]
        top.plot(frames, values, "-o", ms=3, label=label or path)
        bottom.plot(frames, [h["success_rate"] for h in history], "-o", ms=3, label=label or path)
    top.axhline(1.15, ls="--", color="k", lw=0.8)
    top.set_yscale("log")
    top.set_ylabel("validation ratio to optimum")
    bottom.set_ylabel("validation success rate")
    bottom.set_xlabel("environment frames")
    top.legend(fontsize=8)
    for ax in (top, bottom):
        ax.grid(True, lw=0.3)
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
