"""Interactive Q-value exploration for the notebooks: one figure, and ipywidgets controls around it.

``explorer_figure`` draws, for an object (a, b, c), a coverage mask and a camera: the learned
Q-values over the grid (the agent put in every cell, ``render.grid_states``: max over moves of
Q(s, move, camera), the greedy action of every cell as an arrow) and the greedy episode from a
start cell that begins with that mask covered. ``explorer`` wraps it in ipywidgets sliders for
a, b, c and the start cell, a toggle per point for the mask and a camera menu, so a notebook can
show the static figure for readers without a kernel and the live controls for those with one.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import torch
from matplotlib.figure import Figure

from deepcov.figures import render
from deepcov.sim import draw
from deepcov.sim.episodes import record_episode, to_numpy
from deepcov.sim.world import State, World

QValues = Callable[[State], torch.Tensor]  # states [B] -> action values [B, A]


def explorer_figure(
    world: World,
    q_values: QValues,
    policy,
    shape: Sequence[float] = (8.0, 8.0, 2.0),
    covered: Sequence[bool] | None = None,
    camera: int = 2,
    start_cell: int = 95,
    label: str = "",
) -> Figure:
    """Q-value map for one camera (left) and the greedy episode from ``start_cell`` (right)."""
    c = world.config
    covered = torch.zeros(c.n_points, dtype=torch.bool) if covered is None else torch.as_tensor(covered).bool()
    a, b, cc = (float(v) for v in shape)
    state = render.grid_states(world, shape, covered)
    free = world.objects(torch.tensor([shape], dtype=world.dtype, device=world.device))["free"][0]
    q = q_values(state).double().cpu()  # [C, A]
    k = c.n_cameras
    per_camera = q.reshape(-1, 9, k)[:, :, camera].amax(1)  # [C]
    fig = Figure(figsize=(12, 5.4), layout="constrained")
    left, right = fig.subplots(1, 2)
    image = render.draw_cell_values(left, world, per_camera, free)
    render.draw_cell_actions(left, world, q.argmax(-1), free)
    draw.draw_object(left, world, shape, state.points[0], hull=False)
    colours = ["0.3" if v else "white" for v in covered.tolist()]
    draw.draw_points(left, state.points[0], colours=colours, numbers=False, size=22)
    start_xy = world.cell_centres[start_cell].tolist()
    left.scatter(*start_xy, marker="*", s=260, color="black", zorder=9, label=f"start cell {start_cell}")
    render.camera_legend(left, world)
    left.add_artist(left.get_legend())
    left.legend(loc="lower left", fontsize=7)
    fig.colorbar(image, ax=left, shrink=0.8, label=f"max over moves of Q(s, move, θ = {c.cameras_deg[camera]:g}°)")
    left.set_title(
        f"{label}: (a, b, c) = ({a:g}, {b:g}, {cc:g}), {int(covered.sum())} points covered (dark)\n"
        f"colour: Q with camera θ = {c.cameras_deg[camera]:g}°; arrows: the greedy action (colour: its camera)",
        fontsize=9,
    )
    if not bool(free[start_cell]):
        draw.draw_cells(right, world, free)
        right.set_title(f"start cell {start_cell} collides with the object: pick another", fontsize=9)
        return fig
    with torch.no_grad():
        episode = record_episode(world, shape, start_cell, policy=policy, covered=covered)
    from deepcov.sim.oracle import case_optimal_steps as optimal_steps

    best = int(optimal_steps(world, torch.tensor([[a, b, cc]]), torch.tensor([start_cell]))[0])
    draw.episode_figure(world, episode, ax=right)
    if bool(covered.any()):  # the points covered before the start: grey, not "never covered"
        from matplotlib.lines import Line2D

        pts = to_numpy(state.points[0])[covered.numpy()]
        right.scatter(pts[:, 0], pts[:, 1], s=40, c="0.45", edgecolors="black", linewidths=0.8, zorder=6)
        start = Line2D([], [], ls="", marker="o", ms=6, color="0.45", mec="black", label="covered before the start")
        right.legend(handles=[*draw.episode_legend_handles(), start], loc="upper right", fontsize=6, framealpha=0.85)
    done = int(((episode.first_covered > 0) | covered.numpy()).sum())
    right.set_title(
        f"greedy episode from cell {start_cell}: {len(episode.cameras)} steps, {done}/{c.n_points} covered "
        f"(started with {int(covered.sum())});\noracle's optimum from nothing covered: "
        f"{best if best >= 0 else 'unreachable'} steps",
        fontsize=9,
    )
    return fig


def explorer(world: World, q_values: QValues, policy, label: str = "", **defaults):
    """ipywidgets controls for ``explorer_figure``: a, b, c, start cell, the coverage mask and the camera."""
    import ipywidgets as w
    from IPython.display import display

    c = world.config
    r = c.shape_ranges
    shape = defaults.get("shape", (8.0, 8.0, 2.0))
    a = w.FloatSlider(value=shape[0], min=r.a[0], max=r.a[1], step=0.5, description="a (height)")
    b = w.FloatSlider(value=shape[1], min=r.b[0], max=r.b[1], step=0.5, description="b (centre)")
    cc = w.FloatSlider(value=shape[2], min=r.c[0], max=r.c[1], step=0.1, description="c (width)")
    start = w.IntSlider(value=defaults.get("start_cell", 95), min=0, max=c.n_cells - 1, description="start cell")
    cameras = [(f"{d:g}°", i) for i, d in enumerate(c.cameras_deg)]
    camera = w.Dropdown(options=cameras, value=defaults.get("camera", 2), description="camera")
    mask = [w.ToggleButton(value=False, description=f"p{i}", layout=w.Layout(width="48px")) for i in range(c.n_points)]
    out = w.Output()

    def redraw(*_):
        with out:
            out.clear_output(wait=True)
            covered = [t.value for t in mask]
            fig = explorer_figure(
                world, q_values, policy, (a.value, b.value, cc.value), covered, camera.value, start.value, label
            )
            display(fig)

    for control in (a, b, cc, start, camera, *mask):
        control.observe(redraw, names="value")
    redraw()
    return w.VBox([w.HBox([a, b, cc]), w.HBox([start, camera]), w.HBox([w.Label("covered:"), *mask]), out])
