"""Training curves from a run's per-episode log (the paper's Fig. 5, world.md §9).

``episodes`` is the dict saved as ``episodes.npz`` in a run directory: arrays over
episodes of ``reward`` (undiscounted return), ``discounted`` (Σ γ^t r_t, what the paper
plots), ``steps`` (coverage time), ``success``, ``collisions``, ``covered``, ``epsilon``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from deepcov.util import seeding
from deepcov.util.files import save_figure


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
    ax.plot(x, values, color=color, alpha=0.25, linewidth=0.5, label=f"{label}, per episode")
    ax.plot(x, moving_mean(values, window), color=color, linewidth=1.5, label=f"mean of {window} episodes")
    ax.set_xlabel("training episode")
    ax.grid(alpha=0.3)


def shapes_title(world_config) -> str:
    """``(a, b, c) = (8, 8, 2)`` for fixed objects, the random ranges otherwise."""
    if world_config is None:
        return ""
    if world_config.shapes:
        return "; ".join(f"(a, b, c) = ({a:g}, {b:g}, {c:g})" for a, b, c in world_config.shapes[:3])
    r = world_config.shape_ranges
    ranges = ", ".join(f"{k} in [{lo:g}, {hi:g}]" for k, (lo, hi) in (("a", r.a), ("b", r.b), ("c", r.c)))
    return f"random objects, {ranges}"


def oracle_mean_steps(
    world_config, cases: int = 16, seed: int = seeding.TABULAR_VALIDATION
) -> tuple[float, str] | None:
    """The oracle's mean fewest steps for the coverage-time plots, and what it is a mean over.

    Fixed objects: every free start cell of each object (the exact mean the learner could reach).
    Random objects: ``cases`` held-out cases (``deepcov.sim.cases.validation_set``), a reference level (the
    oracle costs about a second per random object, so not every training object is solved).
    """
    import torch

    from deepcov.eval.scoring import evaluation_world
    from deepcov.sim import oracle
    from deepcov.sim.cases import validation_set

    if world_config is None:
        return None
    world = evaluation_world(world_config)
    if world_config.shapes:
        shapes = torch.tensor(world_config.shapes, dtype=world.dtype)
        steps = oracle.optimal_steps(world, shapes)  # [F, C], -1 colliding or walled in
        ok = steps[steps >= 0].double()
        return float(ok.mean()), f"oracle's optimum, mean over the {ok.numel()} free starts"
    from deepcov.sim.oracle import case_optimal_steps as optimal_steps

    held = validation_set(world, cases, seed)
    best = optimal_steps(world, held.objects, held.start_cells).double()
    best = best[best >= 0]
    return float(best.mean()), f"oracle's optimum, mean over {best.numel()} random cases"


def plot_training(
    episodes: dict | str | Path, out_dir: str | Path, random_objects: bool, gamma: float = 0.8, world_config=None
) -> list:
    """Write the Fig. 5 panels into ``out_dir``; returns the paths written.

    Fixed object: ``fig5a_reward.png`` (discounted return per episode) and
    ``fig5b_coverage_time.png`` (steps per episode). Random objects: ``fig5c_reward.png``
    and ``coverage_time.png``. With ``world_config`` the titles name the object and the
    coverage-time plot draws the oracle's optimum (``oracle_mean_steps``).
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
    what = shapes_title(world_config) or ("random objects" if random_objects else "single object")
    written = []
    fig, ax = plt.subplots(figsize=(6.4, 3.8), layout="constrained")
    _curve(ax, episodes["discounted"], window, f"discounted reward (γ = {gamma:g})", "tab:blue")
    ax.set_ylabel("discounted episodic reward")
    ax.set_title(f"tabular Q-learning: {what}", fontsize=9)
    ax.legend(loc="lower right", fontsize=8)
    save_figure(fig, out_dir / names[0], dpi=120)
    plt.close(fig)
    written.append(out_dir / names[0])
    fig, ax = plt.subplots(figsize=(6.4, 3.8), layout="constrained")
    _curve(ax, episodes["steps"], window, "coverage time", "tab:red")
    best = oracle_mean_steps(world_config)
    if best is not None:
        ax.axhline(best[0], color="black", ls="--", lw=1.0, label=f"{best[1]}: {best[0]:.2f}")
    ax.set_ylabel("coverage time (steps per episode)")
    ax.set_title(f"tabular Q-learning: {what}", fontsize=9)
    ax.legend(loc="upper right", fontsize=8)
    save_figure(fig, out_dir / names[1], dpi=120)
    plt.close(fig)
    written.append(out_dir / names[1])
    return written


def plot_dqn_history(
    history: list[dict],
    out_dir: str | Path,
    title: str = "",
    ratio_key: str = "ratio_to_optimal",
    reference: str = "oracle's optimum",
) -> Path:
    """``learning_curve.png`` of a DQN run from its validation history (one entry per validation).

    Top: validation mean steps / the oracle's optimum on the same cases (1 is optimal: the dashed
    line; ``ratio_key`` and ``reference`` name another reference, e.g. greedy's steps in 3D); bottom:
    validation success rate; both against environment frames.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = [h["frames"] for h in history]
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(6.4, 5.2), sharex=True, layout="constrained")
    ratio = [h[ratio_key] for h in history]  # None while no validation episode succeeds
    top.plot(
        x,
        [float("nan") if r is None else r for r in ratio],
        "-o",
        ms=3,
        color="tab:blue",
        label="DQN, validation cases",
    )
    top.axhline(1.0, color="black", ls="--", lw=1.0, label=f"{reference} (ratio 1)")
    top.set_yscale("log")
    top.set_ylabel(f"steps / {reference} per case (log scale)")
    top.legend(fontsize=8)
    bottom.plot(x, [h["success_rate"] for h in history], "-o", ms=3, color="tab:green", label="DQN, validation cases")
    bottom.set_ylim(-0.02, 1.02)
    bottom.set_ylabel("success rate")
    bottom.set_xlabel("environment frames")
    bottom.legend(fontsize=8, loc="lower right")
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
    top.set_title(f"DQN validation{': ' + title if title else ''}", fontsize=9)
    path = Path(out_dir) / "learning_curve.png"
    save_figure(fig, path, dpi=120)
    plt.close(fig)
    return path
