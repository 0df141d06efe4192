"""Figures of results: greedy episodes (Fig. 6), Q-value maps over the grid, learning curves (Fig. 5).

Drawing primitives come from ``deepcov.sim.draw`` (cells, object, points, views, ``episode_figure``);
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

from deepcov.runs import metrics
from deepcov.sim import draw, episodes
from deepcov.sim.world import N_MOVES, State, World

MOVE_NAMES = ("stay", "E", "NE", "N", "NW", "W", "SW", "S", "SE")
CAMERA_COLOURS = ("tab:red", "tab:orange", "tab:green", "tab:blue", "tab:purple")


# --------------------------------------------------------------------------- episodes (Fig. 6)
def render_episode(
    world: World, shape: Sequence, start_cell: int, label: str, policy: Callable | None = None, ax: Axes | None = None
) -> Figure | None:
    """The Fig. 6 drawing of ``record``'s episode, titled with ``label``, its result and the optimum (into ``ax``
    when given: then None)."""
    from deepcov.eval.scoring import reference_world
    from deepcov.sim.oracle import case_optimal_steps

    episode = episodes.record(world, shape, start_cell, policy)
    best = int(case_optimal_steps(reference_world(world), world.as_objects(shape), torch.tensor([start_cell]))[0])
    covered = int((episode.first_covered > 0).sum())
    steps = len(episode.cameras)
    title = (
        f"{label}: {draw.object_name(shape)}, start cell {start_cell}\n"
        f"{steps} steps, {covered}/{len(episode.first_covered)} points covered, "
        f"{int(episode.collided.sum())} collisions; optimum {best if best >= 0 else 'unreachable'} steps"
    )
    return draw.episode_figure(world, episode, ax=ax, title=title)


# --------------------------------------------------------------------------- value maps
def grid_states(
    world: World,
    shape: Sequence,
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
    shape_t = world.as_objects(shape)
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
    """``"NE, θ=42.5°"`` for an action index (move * K + camera, world.md §4)."""
    move, cam = divmod(int(action), world.config.n_cameras)
    return f"{MOVE_NAMES[move] if move < N_MOVES else move}, θ={world.config.cameras_deg[cam]:g}°"


# --------------------------------------------------------------------------- learning curves (Fig. 5)
# the (tag, title) of the three panels: the same tags for every learner (deepcov.runs.metrics), against env steps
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


def run_world_config(run_dir: str | Path):
    """The world of a run directory's ``config.yaml`` (None when it has none)."""
    import yaml

    from deepcov.sim.config import WorldConfig

    path = Path(run_dir) / "config.yaml"
    if not path.is_file():
        return None
    return WorldConfig.from_data((yaml.safe_load(path.read_text()) or {}).get("world") or {})


CURVE_YLABELS = {
    metrics.EPISODIC_RETURN: "episodic return (undiscounted)",
    metrics.EPISODIC_LENGTH: "coverage time (steps per episode)",
    "validation/success_rate": "validation success rate",
}


def curves_figure(runs: dict[str, str | Path], window: int | None = None, optimum: bool = True) -> Figure:
    """Learning curves of run directories as in the paper's Fig. 5, every run on shared axes.

    runs: label -> run directory. Panels: the undiscounted episodic return, the coverage time and
    the validation success rate, against environment steps, from the metrics every learner logs
    (``deepcov.runs.metrics``); one colour per run, the return and coverage time as logged (light) and
    as a trailing mean over ``window`` points (default: a fiftieth of the series, at least 5). With
    ``optimum`` the coverage-time panel draws the oracle's mean fewest steps of each run's world
    (``plots_training.oracle_mean_steps``: exact for fixed objects, a reference level for random ones).
    """
    from matplotlib import colormaps
    from matplotlib.lines import Line2D

    from deepcov.figures.training import moving_mean, oracle_mean_steps, shapes_title

    fig = Figure(figsize=(14, 4.6), layout="constrained")
    axes = fig.subplots(1, 3, squeeze=True)
    colours = colormaps["tab10"].colors
    optima: dict[str, tuple[float, str]] = {}
    handles, ends = [], []
    for k, (label, run_dir) in enumerate(runs.items()):
        scalars = read_scalars(run_dir)
        colour = colours[k % len(colours)]
        world = run_world_config(run_dir)
        short = "random objects" if world is not None and not world.shapes else shapes_title(world)
        name = f"{Path(str(label)).name or label}" + (f": {short}" if short else "")
        if optimum and world is not None and short not in optima:
            best = oracle_mean_steps(world)
            if best is not None:
                optima[short] = best
        handles.append(Line2D([], [], color=colour, lw=1.5, marker="o", ms=3, label=name))
        for ax, (tag, _) in zip(axes, CURVE_PANELS, strict=True):
            if tag not in scalars:
                continue
            x, y = scalars[tag]
            ends.append(float(x[-1]) if len(x) else 0.0)
            if tag.startswith("validation/"):
                ax.plot(x, y, "o-", ms=3, color=colour)
            else:
                w = window or max(5, len(y) // 50)
                ax.plot(x, y, color=colour, alpha=0.25, lw=0.6)
                ax.plot(x, moving_mean(y, w), color=colour, lw=1.5)
    styles = ("--", ":", "-.")
    for j, (short, (value, what)) in enumerate(optima.items()):
        axes[1].axhline(value, color="black", ls=styles[j % 3], lw=1.0, label=f"{short}: {what}, {value:.2f}")
    spread = max(ends, default=1) / max(min(ends, default=1), 1)
    for ax, (tag, title) in zip(axes, CURVE_PANELS, strict=True):
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("environment steps" + (" (log scale)" if spread > 20 else ""))
        if spread > 20:  # runs of very different lengths: a log axis keeps the short ones visible
            ax.set_xscale("log")
        ax.set_ylabel(CURVE_YLABELS.get(tag, tag))
        ax.grid(alpha=0.3)
    if optima:
        axes[1].legend(fontsize=7, loc="upper right")
    fig.legend(
        handles=handles,
        loc="outside lower center",
        ncol=min(len(handles), 3),
        fontsize=8,
        title="runs (light: as logged; bold: trailing mean; dots: validations)",
        title_fontsize=8,
    )
    axes[2].set_ylim(-0.02, 1.02)
    return fig
