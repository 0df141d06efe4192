"""Figures of results: greedy episodes (Fig. 6), Q-value maps over the grid, learning curves (Fig. 5).

Drawing primitives come from ``deepcov.plots`` (cells, object, points, views, ``episode_figure``);
this module adds what the results need on top of them:

- ``render_episode``: one episode of a policy (tabular, DQN, greedy, ...) or of the oracle's
  optimal plan, drawn as in the paper's Fig. 6, titled with its steps and the optimum;
- ``grid_states``, ``draw_cell_values``, ``draw_cell_actions``: a state in every cell for a
  given object and coverage mask, and maps of per-cell values and greedy actions (notebooks);
- ``read_scalars``, ``curves_figure``: TensorBoard scalars of run directories (read with
  tensorboard's ``EventAccumulator``) plotted as in Fig. 5, the same tags for every learner.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import torch
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from deepcov import metrics, plots
from deepcov.world import N_MOVES, State, World

MOVE_NAMES = ("stay", "E", "NE", "N", "NW", "W", "SW", "S", "SE")
CAMERA_COLOURS = ("tab:red", "tab:orange", "tab:green", "tab:blue", "tab:purple")


# --------------------------------------------------------------------------- episodes (Fig. 6)
def record(world: World, shape: Sequence[float], start_cell: int, policy: Callable | None = None) -> plots.Episode:
    """One episode from ``start_cell``: ``policy`` (greedy, until done or ``max_steps``), or with
    ``policy=None`` the oracle's optimal plan (``oracle.optimal_plan``). Raises ValueError (one line)
    for a colliding start cell."""
    from deepcov import oracle

    free = world.objects(torch.tensor([list(shape)], dtype=world.dtype, device=world.device))["free"][0]
    if not 0 <= start_cell < world.config.n_cells:
        raise ValueError(f"start cell {start_cell} is outside 0..{world.config.n_cells - 1}")
    if not bool(free[start_cell]):
        raise ValueError(f"start cell {start_cell} collides with the object {tuple(shape)}")
    if policy is None:
        return plots.record_episode(world, shape, start_cell, actions=oracle.optimal_plan(world, shape, start_cell))
    with torch.no_grad():
        return plots.record_episode(world, shape, start_cell, policy=policy)


def render_episode(
    world: World, shape: Sequence[float], start_cell: int, label: str, policy: Callable | None = None
) -> Figure:
    """The Fig. 6 drawing of ``record``'s episode, titled with ``label``, its result and the optimum."""
    from deepcov.oracle import case_optimal_steps

    episode = record(world, shape, start_cell, policy)
    best = int(case_optimal_steps(world, torch.tensor([list(shape)]), torch.tensor([start_cell]))[0])
    covered = int((episode.first_covered > 0).sum())
    steps = len(episode.cameras)
    a, b, c = shape
    title = (
        f"{label}: (a, b, c) = ({a:g}, {b:g}, {c:g}), start cell {start_cell}\n"
        f"{steps} steps, {covered}/{len(episode.first_covered)} points covered, "
        f"{int(episode.collided.sum())} collisions; optimum {best if best >= 0 else 'unreachable'} steps"
    )
    return plots.episode_figure(world, episode, title=title)


# --------------------------------------------------------------------------- value maps
def grid_states(
    world: World,
    shape: Sequence[float],
    covered: Sequence[bool] | torch.Tensor,
    camera: int = -1,
    t: int = 0,
    n_new: int = 0,
) -> State:
    """The agent at every cell centre (C entries, colliding cells included) of one object.

    covered: [P] bool coverage mask; camera: the last camera (-1: none, as after reset); t: steps
    taken; n_new: points newly covered by the last step (the paper's state). Returns a State [C].
    """
    c = world.config
    shape_t = torch.tensor([list(shape)], dtype=world.dtype, device=world.device)
    free = world.objects(shape_t)["free"][0]
    start = world.reset(shapes=shape_t, start_cell=free.long().argmax()[None])
    cells = torch.arange(c.n_cells, device=world.device)
    mask = torch.as_tensor(covered, dtype=torch.bool, device=world.device).reshape(1, c.n_points)
    ones = torch.ones(c.n_cells, dtype=torch.long, device=world.device)
    return start.index(cells * 0).replace(
        position=world.cell_centres,
        cell=cells,
        camera=ones * camera,
        covered=mask.expand(c.n_cells, -1).clone(),
        n_new=ones * n_new,
        t=ones * t,
    )


def _array(x) -> np.ndarray:
    return x.detach().cpu().numpy() if isinstance(x, torch.Tensor) else np.asarray(x)


def draw_cell_values(
    ax: Axes, world: World, values, free=None, cmap: str = "viridis", label: str = "", vmin=None, vmax=None
):
    """Per-cell values [C] (cell = i + grid * j) as an image over the workspace; colliding cells
    (``free`` [C] False) and NaN values left blank. Returns the image (for a colour bar)."""
    g, w = world.config.grid, world.config.workspace
    v = np.array(_array(values), dtype=float).reshape(g, g)  # [j, i]
    if free is not None:
        v[~_array(free).astype(bool).reshape(g, g)] = np.nan
    image = ax.imshow(v, origin="lower", extent=(0, w, 0, w), cmap=cmap, vmin=vmin, vmax=vmax, interpolation="nearest")
    ax.set_xlim(0, w)
    ax.set_ylim(0, w)
    ax.set_aspect("equal")
    if label:
        ax.set_title(label, fontsize=8)
    return image


def draw_cell_actions(ax: Axes, world: World, actions, free=None, size: float = 0.7) -> None:
    """Greedy actions [C] (move * K + camera): an arrow along the move (a dot for "stay"),
    coloured by the camera (``CAMERA_COLOURS``, index 0..K-1); colliding cells skipped."""
    k = world.config.n_cameras
    actions = _array(actions).astype(int)
    free = np.ones(actions.shape, bool) if free is None else _array(free).astype(bool)
    centres = _array(world.cell_centres)
    offsets = _array(world.move_offsets)
    for cell in np.flatnonzero(free):
        move, cam = divmod(int(actions[cell]), k)
        x, y = centres[cell]
        colour = CAMERA_COLOURS[cam % len(CAMERA_COLOURS)]
        if move == 0:
            ax.plot([x], [y], "o", color=colour, ms=4)
            continue
        dx, dy = offsets[move] / np.linalg.norm(offsets[move]) * size
        ax.annotate(
            "", (x + dx, y + dy), (x - dx / 2, y - dy / 2), arrowprops=dict(arrowstyle="->", color=colour, lw=1.3)
        )


def camera_legend(ax: Axes, world: World) -> None:
    """Legend of the camera colours of ``draw_cell_actions``."""
    from matplotlib.lines import Line2D

    handles = [
        Line2D([], [], color=CAMERA_COLOURS[i % len(CAMERA_COLOURS)], lw=2, label=f"θ = {deg:g}°")
        for i, deg in enumerate(world.config.cameras_deg)
    ]
    ax.legend(handles=handles, fontsize=7, loc="upper right", title="camera", title_fontsize=7)


def action_name(world: World, action: int) -> str:
    """``"NE, θ=42.5°"`` for an action index (move * K + camera, SPEC §4)."""
    move, cam = divmod(int(action), world.config.n_cameras)
    return f"{MOVE_NAMES[move] if move < N_MOVES else move}, θ={world.config.cameras_deg[cam]:g}°"


# --------------------------------------------------------------------------- learning curves (Fig. 5)
# the (tag, title) of the three panels: the same tags for every learner (deepcov.metrics), against env steps
CURVE_PANELS = (
    (metrics.EPISODIC_RETURN, "episodic return"),
    (metrics.EPISODIC_LENGTH, "coverage time"),
    ("validation/success_rate", "validation success rate"),
)


def read_scalars(run_dir: str | Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Every TensorBoard scalar under ``run_dir`` (event files searched recursively), read with
    tensorboard's ``EventAccumulator``: tag -> (steps [N], values [N]), sorted by step; a tag
    written by several event files (a resumed run) keeps the last value of each step."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    files = sorted(Path(run_dir).rglob("events.out.tfevents*"))
    if not files:
        raise ValueError(f"{run_dir} holds no TensorBoard event files")
    merged: dict[str, dict[int, float]] = {}
    for path in files:
        acc = EventAccumulator(str(path), size_guidance={"scalars": 0})
        acc.Reload()
        for tag in acc.Tags()["scalars"]:
            merged.setdefault(tag, {}).update({e.step: e.value for e in acc.Scalars(tag)})
    return {tag: (np.array(sorted(d)), np.array([d[s] for s in sorted(d)], dtype=float)) for tag, d in merged.items()}


def curves_figure(runs: dict[str, str | Path], window: int | None = None) -> Figure:
    """Learning curves of run directories as in the paper's Fig. 5, one row per run.

    runs: label -> run directory. Columns: the undiscounted episodic return, the coverage time and
    the validation success rate, against environment steps, from the metrics every learner logs
    (``deepcov.metrics``); the return and coverage time as logged (light) and as a trailing mean over
    ``window`` points (default: a fiftieth of the series, at least 5).
    """
    from deepcov.plots_training import moving_mean

    fig = Figure(figsize=(13, 3.2 * len(runs)), layout="constrained")
    axes = fig.subplots(len(runs), 3, squeeze=False)
    for row, (label, run_dir) in zip(axes, runs.items(), strict=True):
        scalars = read_scalars(run_dir)
        for ax, (tag, name) in zip(row, CURVE_PANELS, strict=True):
            ax.set_title(f"{label}: {name}", fontsize=9)
            ax.set_xlabel("environment steps")
            ax.grid(alpha=0.3)
            if tag not in scalars:
                ax.text(0.5, 0.5, f"no {tag} in this run", ha="center", va="center", transform=ax.transAxes)
                continue
            x, y = scalars[tag]
            if tag.startswith("validation/"):
                ax.plot(x, y, "o-", ms=3, color="tab:green")
                ax.set_ylim(-0.02, 1.02)
            else:
                w = window or max(5, len(y) // 50)
                ax.plot(x, y, color="tab:blue", alpha=0.3, lw=0.6)
                ax.plot(x, moving_mean(y, w), color="tab:blue", lw=1.5, label=f"mean of {w} points")
                ax.legend(fontsize=7)
            ax.set_ylabel(tag, fontsize=7)
    return fig
