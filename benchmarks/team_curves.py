"""The team learner's validation curves over training seeds (docs/team2_learning_curve.png): success rate and
steps / joint optimum against frames, one line per checkpoint, from the validation history each checkpoint keeps.

    python benchmarks/team_curves.py runs/team2_s0/checkpoint.pt runs/team2_s1/checkpoint.pt ... \
        [--out docs/team2_learning_curve.png]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from deepcov.runs import shipped
from deepcov.runs.checkpoints import load_checkpoint
from deepcov.util.files import save_figure


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoints", nargs="+")
    parser.add_argument("--out", default="docs/team2_learning_curve.png")
    args = parser.parse_args()
    fig = Figure(figsize=(9.6, 3.6), layout="constrained")
    FigureCanvasAgg(fig)
    success, ratio = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    for path in args.checkpoints:
        data = load_checkpoint(shipped.resolve_checkpoint(path))
        frames = [h["frames"] for h in data["history"]]
        label = f"seed {data['config']['seed']} ({Path(path).parent.name})"
        success.plot(frames, [h["success_rate"] for h in data["history"]], marker="o", ms=3, label=label)
        ratio.plot(frames, [h["ratio_to_optimal"] for h in data["history"]], marker="o", ms=3, label=label)
    ratio.axhline(1.10, color="grey", ls="--", lw=1, label="target 1.10x")
    ratio.axhline(1.0, color="black", lw=1, label="joint optimum")
    success.axhline(0.99, color="grey", ls="--", lw=1, label="target 99 %")
    success.set(xlabel="frames (team steps)", ylabel="validation success rate", ylim=(0.9, 1.005))
    ratio.set(xlabel="frames (team steps)", ylabel="steps / joint optimum (validation)")
    for ax in (success, ratio):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("team of 2 (VDN, the joint optimum as demonstrator): 128 validation cases", fontsize=9)
    save_figure(fig, args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
