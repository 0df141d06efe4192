"""A flight plan: one episode of a 3D policy on a user's mesh, written out in the mesh file's own frame and
units (docs/plan.md).

``fly(world, start, policy)`` plays the episode and keeps every pose and the targets first seen there;
``flight_plan`` turns it into the plan's fields (``PLAN_FIELDS``; positions, ranges and path length in the
file's units through the ``MeshFrame``, angles in degrees about the file's up axis); ``write_plan`` stores
it as JSON or CSV (one row per step), atomically.
"""

from __future__ import annotations

import csv
import io
import math
import time
from pathlib import Path

import numpy as np
import torch

from deepcov.sim3d.camera import cell_centres
from deepcov.sim3d.world import unpack
from deepcov.util import jsonio
from deepcov.util.files import write_text

STEP_FIELDS = ("position", "pan_deg", "tilt_deg", "zoom", "fov_deg", "range", "direction", "new_targets")
PLAN_SUFFIXES = (".json", ".csv")


def fly(world, start, policy) -> tuple[list[dict], float]:
    """One episode from ``start`` (batch 1): per step ``{"cell", "pan", "tilt", "zoom", "new"}`` (new: the
    indices of targets first seen at that step), and the seconds the policy took to decide."""
    state, steps, thinking = start, [], 0.0
    n = world.n_points
    with torch.no_grad():
        for _ in range(world.max_steps):
            tic = time.perf_counter()
            action = policy(world, state)
            thinking += time.perf_counter() - tic
            out = world.step(state, action)
            before = unpack(state.covered, n)[0]
            after = unpack(out.state.covered, n)[0]
            s = out.state
            steps.append(
                {
                    "cell": int(s.cell[0]),
                    "pan": int(s.pan[0]),
                    "tilt": int(s.tilt[0]),
                    "zoom": int(s.zoom[0]),
                    "new": (after & ~before).nonzero().squeeze(1).tolist(),
                }
            )
            state = out.state
            if bool(out.done[0]):
                break
    return steps, thinking


def flight_plan(world, frame, steps: list[dict], points: torch.Tensor, normals: torch.Tensor, **extra) -> dict:
    """The plan's fields (docs/plan.md) from ``fly``'s steps on the scene with ``points`` and ``normals``."""
    config = world.config
    centres = cell_centres(config, torch.float64).numpy()
    out_steps = []
    for s in steps:
        pan = 360.0 * s["pan"] / config.pan_steps
        tilt = config.tilts_deg[s["tilt"]]
        p, t = math.radians(pan), math.radians(tilt)
        forward = np.array([math.cos(t) * math.cos(p), math.cos(t) * math.sin(p), math.sin(t)])
        out_steps.append(
            {
                "position": frame.from_world(centres[s["cell"]]).tolist(),
                "pan_deg": pan,
                "tilt_deg": float(tilt),
                "zoom": s["zoom"],
                "fov_deg": float(config.fovs_deg[s["zoom"]]),
                "range": frame.length_from_world(config.ranges_m[s["zoom"]]),
                "direction": frame.direction_from_world(forward).tolist(),
                "new_targets": s["new"],
            }
        )
    positions = np.array([s["position"] for s in out_steps]) if out_steps else np.zeros((0, 3))
    seen = sorted(i for s in steps for i in s["new"])
    w, h = config.half_width, config.height
    corners = frame.from_world(np.array([[-w, -w, 0.0], [w, w, h]]))
    return {
        "units": frame.units,
        "up": frame.up,
        "world": {
            "workspace": [corners.min(axis=0).tolist(), corners.max(axis=0).tolist()],
            "cell": frame.length_from_world(config.cell),
            "lattice": list(config.lattice),
            "ranges": [frame.length_from_world(r) for r in config.ranges_m],
            "fovs_deg": list(config.fovs_deg),
            "pan_steps": config.pan_steps,
            "tilts_deg": list(config.tilts_deg),
            "world_metres_per_unit": frame.scale,
        },
        "targets": frame.from_world(points.double().numpy()).tolist(),
        "normals": frame.direction_from_world(normals.double().numpy()).tolist(),
        "steps": out_steps,
        "coverage": len(seen) / max(points.shape[0], 1),
        "path_length": float(np.linalg.norm(np.diff(positions, axis=0), axis=1).sum()) if len(positions) else 0.0,
        **extra,
    }


def write_plan(plan: dict, path: str | Path) -> None:
    """The plan as JSON (all of it) or CSV (one row per step: ``step``, x, y, z and the step fields)."""
    path = Path(path)
    if path.suffix.lower() == ".json":
        write_text(path, jsonio.dumps(plan) + "\n")
        return
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(
        ["step", "x", "y", "z", "pan_deg", "tilt_deg", "zoom", "fov_deg", "range", "dx", "dy", "dz", "new_targets"]
    )
    for i, s in enumerate(plan["steps"]):
        x, y, z = s["position"]
        dx, dy, dz = s["direction"]
        writer.writerow(
            [
                i + 1,
                x,
                y,
                z,
                s["pan_deg"],
                s["tilt_deg"],
                s["zoom"],
                s["fov_deg"],
                s["range"],
                dx,
                dy,
                dz,
                " ".join(map(str, s["new_targets"])),
            ]
        )
    write_text(path, buffer.getvalue())
