"""Quality against frames (``deepcov curve --out FILE.png``): one line per run, from its curve's points.

A point is a dict with ``frames``, ``success_rate`` and ``ratio_to_optimal`` (None where no episode
succeeded: a gap in the line), as ``deepcov.experiments.curve`` makes them.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.ticker  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402


def quality_figure(curves: dict[str, list[dict]], targets=(), what: str = "held-out") -> Figure:
    """Top: the ratio to the oracle's optimum (``ratio_to_optimal``, log scale; 1 is optimal) against
    environment frames, the ``targets`` as dashed lines; bottom: the success rate. ``curves``: label ->
    points in order of frames; ``what``: the cases, for the axis labels."""
    fig = Figure(figsize=(7, 6), layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True)
    for label, points in curves.items():
        frames = [p["frames"] for p in points]
        ratio = [float("nan") if p["ratio_to_optimal"] is None else p["ratio_to_optimal"] for p in points]
        top.plot(frames, ratio, "-o", ms=3, label=label)
        bottom.plot(frames, [p["success_rate"] for p in points], "-o", ms=3, label=label)
    for target in targets:
        top.axhline(target, ls="--", color="k", lw=0.8)
    top.set_yscale("log")
    top.yaxis.set_major_formatter(matplotlib.ticker.StrMethodFormatter("{x:.2f}"))
    top.yaxis.set_minor_formatter(matplotlib.ticker.StrMethodFormatter("{x:.2f}"))
    top.set_ylabel(f"{what} ratio to optimum")
    bottom.set_ylabel(f"{what} success rate")
    bottom.set_xlabel("environment frames")
    top.legend(fontsize=8)
    for ax in (top, bottom):
        ax.grid(True, lw=0.3)
    return fig
