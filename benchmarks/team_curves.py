"""The team learner's validation curves over training seeds (docs/team2_learning_curve.png): success rate and
steps / joint optimum against frames, one line per checkpoint, from the validation history each checkpoint keeps.

    python benchmarks/team_curves.py runs/team2_s0/checkpoint.pt runs/team2_s1/checkpoint.pt ... \
        [--out docs/team2_learning_curve.png]

``--table`` prints the curves as markdown instead, with each team size's own validation beside the mean where the
run validated several (``env.team_sizes``: ``k2/success_rate``, ``k2/ratio_to_optimal``, ...; docs/team.md §6,
"One network for every K").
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
    parser.add_argument("--table", action="store_true", help="print the curves as markdown tables, no figure")
    args = parser.parse_args()
    if args.table:
        for path in args.checkpoints:
            print_table(path)
        return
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


def print_table(path: str) -> None:
    """One checkpoint's validation history as a markdown table: frames, wall time, the mean over the sizes, and
    each size's success rate and steps / joint optimum."""
    data = load_checkpoint(shipped.resolve_checkpoint(path))
    history = data["history"]
    sizes = sorted({key.split("/")[0] for h in history for key in h if key.startswith("k") and "/" in key})

    def num(value, spec):
        return "-" if value is None else f"{value:{spec}}"

    print(f"\n{path} (seed {data['config']['seed']}, {data['frames']} frames)\n")
    print(
        "| frames | wall s | success | steps / joint optimum | "
        + " | ".join(f"{k}: success, ratio" for k in sizes)
        + " |"
    )
    print("|---|---|---|---|" + "---|" * len(sizes))
    for h in history:
        own = [f"{num(h[f'{k}/success_rate'], '.3f')}, {num(h[f'{k}/ratio_to_optimal'], '.3f')}" for k in sizes]
        mean = f"{num(h['success_rate'], '.3f')} | {num(h['ratio_to_optimal'], '.3f')}"
        print(f"| {h['frames']} | {h['wall_s']:.0f} | {mean}" + "".join(f" | {cell}" for cell in own) + " |")


if __name__ == "__main__":
    main()
