"""Training curves from a run's per-episode log (the paper's Fig. 5, SPEC §9).

``episodes`` is the dict saved as ``episodes.npz`` in a run directory: arrays over
episodes of ``reward`` (undiscounted return), ``discounted`` (Σ γ^t r_t, what the paper
plots), ``steps`` (coverage time), ``success``, ``collisions``, ``covered``, ``epsilon``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def moving_mean(values: np.ndarray, window: int) -> np.ndarray:
    """Trailing mean over ``window`` episodes (shorter at the start). [E] -> [E]."""
    values = np.asarray(values, dtype=np.float64)
    if values.size == 0:
        return values
    c = np.concatenate([[0.0], np.cumsum(values)])
    i = np.arange(1, values.size + 1)
    lo = np.maximum(0, i - window)
    return (c[i] - c[lo]) / (i - lo)


def plateau_episode(values: np.ndarray, window: int = 200, tolerance: float = 0.1) -> int:
    """First episode whose trailing ``window`` mean is within ``tolerance`` of the final level.

    The final level is the mean of the last fifth of the episodes; the band is ``tolerance``
    times its magnitude, at least 1 unit (1 step, 1 reward). Returns the episode number (1-based).
    """
    values = np.asarray(values, dtype=np.float64)
    if values.size == 0:
        return 0
    final = values[-max(1, values.size // 5) :].mean()
    m = moving_mean(values, window)
    inside = np.nonzero(np.abs(m - final) <= max(abs(final) * tolerance, 1.0))[0]
    return int(inside[0] + 1) if inside.size else values.size


def _curve(ax, values, window, label, color):
    x = np.arange(1, len(values) + 1)
    ax.plot(x, values, color=color, alpha=0.25, linewidth=0.5, label=label)
    ax.plot(x, moving_mean(values, window), color=color, linewidth=1.5, label=f"mean of {window} episodes")
    ax.set_xlabel("episode")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right" if "reward" in label else "upper right")


def plot_training(episodes: dict | str | Path, out_dir: str | Path, random_objects: bool, gamma: float = 0.8) -> list:
    """Write the Fig. 5 panels into ``out_dir``; returns the paths written.

    Fixed object: ``fig5a_reward.png`` (discounted return per episode) and
    ``fig5b_coverage_time.png`` (steps per episode). Random objects: ``fig5c_reward.png``
    and ``coverage_time.png``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not isinstance(episodes, dict):
        episodes = dict(np.load(episodes))
    out_dir = Path(out_dir)
    n = len(episodes["steps"])
    window = max(10, min(1000, n // 50))
    if random_objects:
        names = ("fig5c_reward.png", "coverage_time.png")
    else:
        names = ("fig5a_reward.png", "fig5b_coverage_time.png")
    written = []
    fig, ax = plt.subplots(figsize=(6, 3.5), layout="constrained")
    _curve(ax, episodes["discounted"], window, f"discounted reward (γ = {gamma:g})", "tab:blue")
    ax.set_ylabel("episodic discounted reward")
    ax.set_title("random objects" if random_objects else "single object")
    fig.savefig(out_dir / names[0], dpi=120)
    plt.close(fig)
    written.append(out_dir / names[0])
    fig, ax = plt.subplots(figsize=(6, 3.5), layout="constrained")
    _curve(ax, episodes["steps"], window, "coverage time", "tab:red")
    ax.set_ylabel("coverage time (steps)")
    ax.set_title("random objects" if random_objects else "single object")
    fig.savefig(out_dir / names[1], dpi=120)
    plt.close(fig)
    written.append(out_dir / names[1])
    return written
