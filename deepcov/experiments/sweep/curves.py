"""Validation curves of a sweep (``deepcov render --curves SWEEP_DIR``): one line per group.

Every finished trial's run directory holds TensorBoard scalars ``validation/*`` against
environment steps (read with ``deepcov.figures.render.read_scalars``). Per group (grid point) the
seeds' curves are put on common steps — their own when every seed validated at the same steps,
otherwise ``POINTS`` steps evenly spread over the range every seed covers, by linear
interpolation — and drawn as the mean over seeds with its 95 % bootstrap interval as a band
(``deepcov.experiments.stats.mean_ci``). All groups share the axes.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from deepcov.experiments.sweep.plan import group_label, read_summary

PANELS = (
    ("validation/success_rate", "validation success rate"),
    ("validation/ratio_to_optimal", "validation steps / optimum (successful episodes)"),
)
POINTS = 100


def common_steps(series: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """(steps [T], values [n_seeds, T]) of several seeds' (steps, values) on shared steps.

    Non-finite values (a ratio with no successful episode) are dropped before interpolating.
    """
    clean = []
    for x, y in series:
        x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
        keep = np.isfinite(y)
        clean.append((x[keep], y[keep]))
    clean = [(x, y) for x, y in clean if x.size]
    if not clean:
        return np.zeros(0), np.zeros((0, 0))
    first = clean[0][0]
    if all(x.shape == first.shape and np.array_equal(x, first) for x, _ in clean):
        return first, np.stack([y for _, y in clean])
    lo, hi = max(x[0] for x, _ in clean), min(x[-1] for x, _ in clean)
    if lo > hi:  # the seeds' curves do not overlap: nothing is common
        return np.zeros(0), np.zeros((0, 0))
    steps = np.linspace(lo, hi, POINTS) if hi > lo else np.array([lo])
    return steps, np.stack([np.interp(steps, x, y) for x, y in clean])


def sweep_curves_figure(sweep_dir: str | Path) -> Figure:
    """The validation curves of every group of a sweep directory (its summary.json and run dirs)."""
    from deepcov.experiments.stats import mean_ci
    from deepcov.figures.render import read_scalars

    sweep_dir = Path(sweep_dir)
    summary = read_summary(sweep_dir)
    finished = [t for t in summary["trials"] if t.get("checkpoint")]
    if not finished:
        raise ValueError(f"{sweep_dir}: no trial of the sweep has finished")
    scalars = {t["name"]: read_scalars(sweep_dir / t["run_dir"]) for t in finished}
    fig = Figure(figsize=(12, 4.2), layout="constrained")
    axes = fig.subplots(1, len(PANELS), sharex=True)
    colours = [f"C{i % 10}" for i in range(len(summary["groups"]))]
    drawn = 0
    for (tag, title), ax in zip(PANELS, axes, strict=True):
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("environment steps")
        ax.grid(alpha=0.3)
        for group, colour in zip(summary["groups"], colours, strict=True):
            same = json.dumps(group["overrides"], sort_keys=True)
            runs = [t["name"] for t in finished if json.dumps(t["overrides"], sort_keys=True) == same]
            steps, values = common_steps([scalars[r][tag] for r in runs if tag in scalars[r]])
            if not steps.size:
                continue
            lo, hi = mean_ci(values)
            label = f"{group_label(group['overrides'])} (n = {values.shape[0]})"
            ax.plot(
                steps, values.mean(0), color=colour, lw=1.6, marker="o" if steps.size < 30 else None, ms=3, label=label
            )
            ax.fill_between(steps, lo, hi, color=colour, alpha=0.2, lw=0)
            drawn += 1
        if tag == "validation/success_rate":
            ax.set_ylim(-0.02, 1.02)
        if ax.lines:
            ax.legend(fontsize=8, title="mean over seeds, 95 % CI band", title_fontsize=8)
        else:
            ax.text(0.5, 0.5, f"no {tag} in these runs", ha="center", va="center", transform=ax.transAxes)
    if not drawn:
        raise ValueError(f"{sweep_dir}: the trials' run directories hold no validation/* scalars")
    fig.suptitle(f"sweep {sweep_dir}", fontsize=10)
    return fig
