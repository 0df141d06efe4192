"""Learning curves of DQN runs from their checkpoints' validation history.

    .venv/bin/python benchmarks/dqn_curve.py --out docs/dqn_learning_curve.png \
        runs/dqn_random/checkpoint.pt:grid,rich runs/dqn_plain/checkpoint.pt:grid,plain ...

Each argument is CHECKPOINT[:LABEL]. Top: the validation ratio to the oracle's optimum
(``ratio_to_optimal``, docs/metrics.md; checkpoints made before it hold ``steps_over_optimum``,
mean steps / mean optimum) against frames (log scale; 1 is optimal, the dashed lines the targets,
``--targets``, 1.15 unless given); bottom: success rate.

    python benchmarks/dqn_curve.py --out docs/dqn_shipped_curves.png --targets 1.15 1.10 1.03 -- \
        checkpoints/dqn_plain.pt:plain checkpoints/dqn_points.pt:points checkpoints/dqn.pt:after
"""

from __future__ import annotations

import argparse

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from deepcov.runs.checkpoints import load_checkpoint


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", help="CHECKPOINT[:LABEL]")
    p.add_argument("--out", default="docs/dqn_learning_curve.png")
    p.add_argument("--targets", nargs="+", type=float, default=[1.15], help="ratios drawn as dashed lines")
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
    for target in args.targets:
        top.axhline(target, ls="--", color="k", lw=0.8)
    top.set_yscale("log")
    top.yaxis.set_major_formatter(matplotlib.ticker.StrMethodFormatter("{x:.2f}"))
    top.yaxis.set_minor_formatter(matplotlib.ticker.StrMethodFormatter("{x:.2f}"))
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
