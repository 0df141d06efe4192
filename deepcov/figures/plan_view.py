"""A flight plan in the browser: one self-contained HTML page (plotly.js embedded whole, no network needed).

The mesh, the targets (seen by the current step, not yet seen, seen from no pose), the path so far, the camera
and its view frustum (drawn to ``FRUSTUM_FRACTION`` of its range, so the scene stays readable), a slider over
the steps and a play button. Everything is in the plan file's frame and units (docs/plan.md).

The page opens at step ``#step=K`` of its address when given (``view.html#step=12``), and keeps the camera's
position of the step shown in ``document.body.dataset.camera`` (the tests read it in headless Chromium).
"""

from __future__ import annotations

import math

import numpy as np

from deepcov.sim3d.frame import MeshFrame
from deepcov.util.files import write_text

FRUSTUM_FRACTION = 0.3
COLOURS = {"seen": "#2ca02c", "unseen": "#d62728", "unseeable": "#7f7f7f"}

# Runs after the figure is drawn: open at #step=K, and mirror the shown camera into the page's dataset.
POST_SCRIPT = """
var gd = document.getElementById('{plot_id}');
function mirror() {
    document.body.dataset.camera = JSON.stringify([gd.data[4].x[0], gd.data[4].y[0], gd.data[4].z[0]]);
}
gd.on('plotly_animated', mirror);
var m = /step=(\\d+)/.exec(window.location.hash);
if (m) { Plotly.animate(gd, [m[1]], {mode: 'immediate', frame: {duration: 0, redraw: true}, transition: {duration: 0}})
    .then(mirror); } else { mirror(); }
document.body.dataset.steps = String(gd._transitionData._frames.length);
"""


def require_plotly():
    try:
        import plotly.graph_objects as go
    except ImportError:
        raise ValueError("the plan's view needs plotly: pip install 'deepcov[3d]'") from None
    return go


def _basis(pan_deg: float, tilt_deg: float) -> np.ndarray:
    """[3, 3] the world-frame forward, right and up of a camera (world3d.md §5)."""
    p, t = math.radians(pan_deg), math.radians(tilt_deg)
    forward = np.array([math.cos(t) * math.cos(p), math.cos(t) * math.sin(p), math.sin(t)])
    right = np.array([math.sin(p), -math.cos(p), 0.0])
    return np.stack([forward, right, np.cross(right, forward)])


def frustum_lines(step: dict, frame: MeshFrame) -> np.ndarray:
    """[15, 3] the polyline of one step's frustum (apex to each corner, then the base), NaN between pieces."""
    forward, right, up = frame.direction_from_world(_basis(step["pan_deg"], step["tilt_deg"]))
    apex = np.asarray(step["position"])
    reach = FRUSTUM_FRACTION * step["range"]
    half = reach * math.tan(math.radians(step["fov_deg"]) / 2)
    corners = [
        apex + reach * forward + half * (sx * right + sy * up) for sx, sy in ((1, 1), (1, -1), (-1, -1), (-1, 1))
    ]
    gap = np.full(3, np.nan)
    rays = [x for c in corners for x in (apex, c, gap)]
    return np.array([*rays, *corners, corners[0]])


def plan_figure(plan: dict, vertices: np.ndarray, faces: np.ndarray):
    """The plotly figure of ``plan`` over the mesh (``vertices`` in the plan's frame)."""
    go = require_plotly()
    frame = MeshFrame(plan["units"], plan["up"], 1.0, (0.0, 0.0, 0.0))
    targets = np.asarray(plan["targets"])
    steps = plan["steps"]
    unseeable = set(plan.get("unseeable", []))
    path = np.array([plan["start"], *[s["position"] for s in steps]])
    first_seen = {i: k for k, s in enumerate(steps) for i in s["new_targets"]}

    def colours(k: int) -> list[str]:
        return [
            COLOURS["unseeable"]
            if i in unseeable
            else COLOURS["seen"]
            if first_seen.get(i, 1 << 30) <= k
            else COLOURS["unseen"]
            for i in range(len(targets))
        ]

    def moving(k: int) -> list:
        lines = frustum_lines(steps[k], frame)
        return [
            go.Scatter3d(
                x=targets[:, 0],
                y=targets[:, 1],
                z=targets[:, 2],
                mode="markers",
                marker={"size": 3, "color": colours(k)},
                name="targets",
            ),
            go.Scatter3d(
                x=path[: k + 2, 0],
                y=path[: k + 2, 1],
                z=path[: k + 2, 2],
                mode="lines+markers",
                line={"width": 4, "color": "#1f77b4"},
                marker={"size": 2},
                name="path",
            ),
            go.Scatter3d(
                x=lines[:, 0], y=lines[:, 1], z=lines[:, 2], mode="lines", line={"color": "#ff7f0e"}, name="view"
            ),
            go.Scatter3d(
                x=[path[k + 1, 0]],
                y=[path[k + 1, 1]],
                z=[path[k + 1, 2]],
                mode="markers",
                marker={"size": 6, "color": "#ff7f0e", "symbol": "diamond"},
                name="camera",
            ),
        ]

    mesh = go.Mesh3d(
        x=vertices[:, 0],
        y=vertices[:, 1],
        z=vertices[:, 2],
        i=faces[:, 0],
        j=faces[:, 1],
        k=faces[:, 2],
        color="#c7c7c7",
        opacity=0.7,
        flatshading=True,
        name="mesh",
    )
    frames = [go.Frame(data=moving(k), traces=[1, 2, 3, 4], name=str(k)) for k in range(len(steps))]
    slider = {
        "active": 0,
        "currentvalue": {"prefix": "step "},
        "steps": [
            {
                "label": str(k + 1),
                "method": "animate",
                "args": [
                    [str(k)],
                    {"mode": "immediate", "frame": {"duration": 0, "redraw": True}, "transition": {"duration": 0}},
                ],
            }
            for k in range(len(steps))
        ],
    }
    play = {
        "type": "buttons",
        "showactive": False,
        "x": 0.0,
        "y": 0.0,
        "buttons": [
            {
                "label": "play",
                "method": "animate",
                "args": [None, {"frame": {"duration": 400, "redraw": True}, "fromcurrent": True}],
            }
        ],
    }
    up_axis = {"z": {"x": 0, "y": 0, "z": 1}, "y": {"x": 0, "y": 1, "z": 0}}[plan["up"]]
    title = (
        f"{plan['policy']}: {len(steps)} steps, coverage {plan['coverage']:.3f}, "
        f"path {plan['path_length']:.3g} {plan['units']}"
    )
    fig = go.Figure(data=[mesh, *moving(0)], frames=frames)
    fig.update_layout(
        title=title,
        sliders=[slider],
        updatemenus=[play],
        scene={"aspectmode": "data", "camera": {"up": up_axis}},
        margin={"l": 0, "r": 0, "t": 40, "b": 0},
    )
    return fig


def write_plan_view(plan: dict, vertices: np.ndarray, faces: np.ndarray, path) -> None:
    """The page of ``plan_figure``, written atomically."""
    fig = plan_figure(plan, vertices, faces)
    html = fig.to_html(include_plotlyjs=True, full_html=True, post_script=POST_SCRIPT, auto_play=False)
    write_text(path, html)
