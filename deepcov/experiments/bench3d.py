"""Speed of the 3D world (``deepcov bench --world 3d``; docs/world3d.md §10), three measurements side by side:

- the tracer: segment queries per second of deepcov's tracer (``tracer.segments_blocked``) and of Embree
  (embreex, the library behind trimesh's ``RayMeshIntersector``, queried for occlusion on the same
  segments), on the segments a visibility table traces (every target point, lifted off the surface, to
  every lattice cell centre) of family meshes from 62 to 2 016 triangles; with how many answers differ;
- the visibility table of a new mesh: ``scene.make_scene`` (targets, free cells, the table over every pose)
  of a 2 016-triangle torus (``torus_mesh``, a new turn per repeat) with 256 points; goal at most 5 s;
- stepping: ``World3D`` at batch 4 096 on a library of family meshes, random actions, finished episodes
  re-drawn by a masked reset, episode clocks staggered over the horizon; goal at least 1 M steps/s.

Each figure is the median of ``repeats`` runs after one warm-up; ``spread`` holds every run. Rays per second
are segments / seconds; ``pairs_per_s`` (segments x triangles / seconds) is deepcov's rate of ray-triangle
tests before its box culling, the work a brute-force tracer would do.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

import numpy as np
import torch

from deepcov.experiments.bench import _spread, _sync
from deepcov.sim3d import camera, scene, tracer
from deepcov.sim3d.config import World3DConfig
from deepcov.sim3d.embree import embree_scene, embree_segments_blocked
from deepcov.sim3d.families import FAMILIES, family_mesh
from deepcov.sim3d.mesh import Mesh, check_mesh
from deepcov.sim3d.world import State3D, World3D

TRACER_MESHES = (("tower", 0), ("blob", 0), ("ring", 0))  # 62, 800 and 1 024 triangles, and torus_mesh's 2 016
TABLE_POINTS = 256
TABLE_GOAL_S = 5.0
STEPS_GOAL = 1_000_000
TORUS = (0.7, 0.18, 24, 42)  # major and minor radius (m), segments around the tube and around the axis


def torus_mesh(seed: int = 0, config: World3DConfig | None = None) -> Mesh:
    """A torus standing on its rim on z = 0, 24 x 42 segments (2 016 triangles), turned about z by a seeded angle."""
    import manifold3d as m

    major, minor, around_tube, around_axis = TORUS
    turn = float(np.random.default_rng(seed).uniform(0, 360))
    circle = m.CrossSection.circle(minor, around_tube).translate([major, 0])
    shape = m.Manifold.revolve(circle, around_axis).rotate([90, 0, turn])
    mesh = shape.translate([0, 0, -shape.bounding_box()[2]]).to_mesh()  # standing on z = 0
    vertices = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3]
    return check_mesh(vertices, np.asarray(mesh.tri_verts, dtype=np.int64), config or World3DConfig(), f"torus:{seed}")


def table_segments(mesh: Mesh, config: World3DConfig, n_points: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The segments of a full visibility table: each target (lifted as scene.py lifts it) to each cell centre."""
    points, normals = scene.sample_targets(mesh, n_points, seed)
    centres = camera.cell_centres(config, torch.float64).numpy()
    starts = np.repeat(points + scene.SURFACE_OFFSET * normals, len(centres), axis=0)
    return starts, np.tile(centres, (n_points, 1))


def _timed(fn: Callable[[], object], device: torch.device) -> float:
    _sync(device)
    start = time.perf_counter()
    fn()
    _sync(device)
    return time.perf_counter() - start


def _repeat(fn: Callable[[], object], repeats: int, device: torch.device) -> dict:
    fn()  # warm-up
    return _spread([_timed(fn, device) for _ in range(repeats)])


def tracer_rates(config: World3DConfig, devices: list[torch.device], repeats: int, seed: int) -> list[dict]:
    """Rays per second of deepcov (per device) and Embree on each mesh of TRACER_MESHES and the torus."""
    meshes = [family_mesh(f, s, config) for f, s in TRACER_MESHES] + [torus_mesh(seed, config)]
    rows = []
    for mesh in meshes:
        starts, ends = table_segments(mesh, config, 64, seed)
        n, n_tri = len(starts), len(mesh.faces)
        row = {"mesh": mesh.name, "triangles": n_tri, "segments": n}
        for device in devices:
            s, e, tri = (torch.tensor(x, dtype=torch.float32, device=device) for x in (starts, ends, mesh.triangles))
            ours = _repeat(lambda s=s, e=e, tri=tri: tracer.segments_blocked(s, e, tri), repeats, device)
            key = device.type
            row[f"deepcov_{key}_rays_per_s"] = n / ours["median"]
            row[f"deepcov_{key}_pairs_per_s"] = n * n_tri / ours["median"]
            row[f"deepcov_{key}_seconds"] = ours
        built = embree_scene(mesh.triangles)
        query = lambda built=built, starts=starts, ends=ends: embree_segments_blocked(None, starts, ends, built)  # noqa: E731
        theirs = _repeat(query, repeats, torch.device("cpu"))
        row["embree_rays_per_s"] = n / theirs["median"]
        row["embree_seconds"] = theirs
        s, e, tri = (torch.tensor(x, dtype=torch.float32) for x in (starts, ends, mesh.triangles))
        ours = tracer.segments_blocked(s, e, tri).numpy()
        row["blocked_fraction"] = float(ours.mean())
        row["disagreements"] = int((ours != embree_segments_blocked(mesh.triangles, starts, ends)).sum())
        rows.append(row)
    return rows


def table_seconds(config: World3DConfig, device: torch.device, repeats: int, seed: int) -> dict:
    """``make_scene`` of a new torus_mesh (2 016 triangles), TABLE_POINTS targets, every pose: the spread of
    the seconds, with the time of its parts in the last run."""
    cfg = config.model_copy(update={"n_points": TABLE_POINTS})
    meshes = [torus_mesh(seed + 1 + r, cfg) for r in range(repeats + 1)]  # a new mesh every run
    runs = []
    for r, mesh in enumerate(meshes):
        seconds = _timed(lambda mesh=mesh: scene.make_scene(mesh, cfg, seed, device), device)
        if r:  # the first is the warm-up
            runs.append(seconds)
    mesh = meshes[-1]
    points = scene.sample_targets(mesh, TABLE_POINTS, seed)
    pts, nrm = (torch.as_tensor(p, dtype=torch.float32, device=device) for p in points)
    centres = camera.cell_centres(cfg, torch.float32, device)
    tri = torch.as_tensor(mesh.triangles, dtype=torch.float32, device=device)
    parts = {
        "free_cells": _timed(lambda: scene.free_cells(tri, centres, cfg.clearance, mesh.closed), device),
        "visibility_table": _timed(lambda: scene.visibility_table(cfg, tri, pts, nrm, centres), device),
    }
    return {
        "mesh": "torus (24 x 42 segments)",
        "triangles": len(mesh.faces),
        "points": TABLE_POINTS,
        "poses": cfg.n_poses,
        "seconds": _spread(runs),
        "parts_seconds": parts,
        "goal_seconds": TABLE_GOAL_S,
    }


def library(config: World3DConfig, device: torch.device, per_family: int, seed: int) -> list[scene.Scene]:
    """Scenes of every family, ``per_family`` seeds each."""
    return [
        scene.make_scene(family_mesh(f, seed + k, config), config, seed + k, device)
        for f in FAMILIES
        for k in range(per_family)
    ]


def _merge(state: State3D, rows: torch.Tensor, fresh: State3D) -> State3D:
    """``state`` with the environments ``rows`` replaced by ``fresh`` (a masked reset)."""
    return State3D(
        *(getattr(state, f.name).index_copy(0, rows, getattr(fresh, f.name)) for f in dataclasses.fields(State3D))
    )


def world_steps_per_second(
    world: World3D, batch_size: int, steps: int, warmup: int, seed: int = 0, resets: bool = True
) -> float:
    """Environment steps per second of ``world`` at ``batch_size``: random actions, finished episodes re-drawn
    on a random scene (masked reset), the episode clocks staggered over the horizon. Without ``resets``
    finished episodes keep stepping, which times ``World3D.step`` alone."""
    gen = torch.Generator(device=world.device).manual_seed(seed)
    dev = world.device

    def scenes(n):
        return torch.randint(world.n_scenes, (n,), generator=gen, device=dev)

    state = world.reset(scenes(batch_size))
    state = state.replace(steps=torch.randint(world.config.max_steps, (batch_size,), generator=gen, device=dev))

    def advance(state):
        action = torch.randint(world.config.n_actions, (batch_size,), generator=gen, device=dev)
        out = world.step(state, action)
        if not resets:
            return out.state
        rows = out.done.nonzero().squeeze(1)
        return _merge(out.state, rows, world.reset(scenes(rows.numel()))) if rows.numel() else out.state

    for _ in range(warmup):
        state = advance(state)
    _sync(dev)
    start = time.perf_counter()
    for _ in range(steps):
        state = advance(state)
    _sync(dev)
    return batch_size * steps / (time.perf_counter() - start)


def run_bench3d(
    batch_sizes: list[int] | None = None,
    device: str = "cpu",
    steps: int | None = None,
    repeats: int = 3,
    seed: int = 0,
    per_family: int = 1,
    parts: tuple[str, ...] = ("tracer", "table", "steps"),
    progress: Callable[[str], None] | None = None,
) -> dict:
    """Run the 3D benchmark; returns the JSON report of ``deepcov bench --world 3d``.

    Keys: ``tracer`` (a row per mesh: ``triangles``, ``segments``, ``deepcov_{cpu,cuda}_rays_per_s``,
    ``deepcov_{cpu,cuda}_pairs_per_s``, ``embree_rays_per_s``, ``disagreements``, ``blocked_fraction``; cuda
    beside cpu when the device is cuda), ``table`` (``seconds`` {median, min, max, runs}, ``parts_seconds``,
    ``goal_seconds``), ``env_steps_per_s`` {batch size: steps/s} (with resets), ``step_only_env_steps_per_s``
    (``World3D.step`` alone), ``steps_spread`` {"with_resets" | "step_only": {batch size: spread}}, ``library``,
    ``steps_goal``, and ``device``, ``threads``, ``torch``, ``repeats``.
    """
    if repeats < 1:
        raise ValueError(f"repeats must be at least 1, got {repeats}")
    dev = torch.device(device)
    config = World3DConfig()
    say = progress or (lambda _: None)
    report: dict = {}
    if "tracer" in parts:
        say("tracer")
        devices = [torch.device("cpu")] + ([dev] if dev.type != "cpu" else [])
        report["tracer"] = tracer_rates(config, devices, repeats, seed)
    if "table" in parts:
        say("table")
        report["table"] = table_seconds(config, dev, repeats, seed)
    if "steps" in parts:
        say("library")
        scenes = library(config, dev, per_family, seed)
        world = World3D(config, scenes, device=dev, seed=seed)
        rates, only, spread = {}, {}, {}
        for b in batch_sizes or [4096]:
            n = steps or min(500, max(20, (1 << 21) // b))
            say(f"steps at batch {b}")
            for key, out, resets in (("with_resets", rates, True), ("step_only", only, False)):
                warmups = [max(2, n // 10)] + [0] * (repeats - 1)
                runs = [world_steps_per_second(world, b, n, w, seed + r, resets) for r, w in enumerate(warmups)]
                spread.setdefault(key, {})[str(b)] = _spread(runs)
                out[str(b)] = spread[key][str(b)]["median"]
        report.update(
            env_steps_per_s=rates,
            step_only_env_steps_per_s=only,
            steps_spread=spread,
            library={"scenes": len(scenes), "families": list(FAMILIES), "per_family": per_family},
            steps_goal=STEPS_GOAL,
        )
    report.update(
        device=torch.cuda.get_device_name(dev) if dev.type == "cuda" else "cpu",
        threads=torch.get_num_threads(),
        torch=torch.__version__,
        repeats=repeats,
    )
    return report


def _pm(s: dict) -> str:
    """``±p%``: half the range between the slowest and the fastest run, over the median."""
    return f"±{50 * (s['max'] - s['min']) / s['median']:.0f}%"


def format_table3d(report: dict) -> str:
    """The report as plain-text tables: the tracer per mesh, the table build, the stepping."""
    lines = [f"device {report['device']}, {report['threads']} threads, torch {report['torch']}"]
    if "tracer" in report:
        first = report["tracer"][0]
        keys = [
            k[len("deepcov_") : -len("_rays_per_s")]
            for k in first
            if k.startswith("deepcov_") and k.endswith("_rays_per_s")
        ]
        lines.append("tracer: the segments of a visibility table (64 targets to every cell centre), rays/s")
        head = f"{'mesh':>10} {'triangles':>9} {'segments':>9}"
        head += (
            "".join(f" {'deepcov ' + k:>16}" for k in keys) + f" {'Embree':>12} {'deepcov/Embree':>14} {'differ':>6}"
        )
        lines.append(head)
        for row in report["tracer"]:
            line = f"{row['mesh']:>10} {row['triangles']:>9} {row['segments']:>9}"
            for k in keys:
                rate = row[f"deepcov_{k}_rays_per_s"]
                line += f" {f'{rate:,.0f} ' + _pm(row[f'deepcov_{k}_seconds']):>16}"
            best = max(row[f"deepcov_{k}_rays_per_s"] for k in keys)
            embree = row["embree_rays_per_s"]
            line += f" {f'{embree:,.0f} ' + _pm(row['embree_seconds']):>12} {best / embree:>14.2f}"
            line += f" {row['disagreements']:>6}"
            lines.append(line)
    if "table" in report:
        t = report["table"]
        s = t["seconds"]
        part = ", ".join(f"{k.replace('_', ' ')} {v:.2f} s" for k, v in t["parts_seconds"].items())
        verdict = "meets" if s["median"] <= t["goal_seconds"] else "misses"
        lines.append(
            f"visibility table of a new {t['triangles']}-triangle mesh, {t['points']} points x {t['poses']} poses: "
            f"{s['median']:.2f} s {_pm(s)} ({verdict} the goal of {t['goal_seconds']:g} s; {part})"
        )
    if "env_steps_per_s" in report:
        lib = report["library"]
        for b, rate in report["env_steps_per_s"].items():
            verdict = "meets" if rate >= report["steps_goal"] else "misses"
            only = report["step_only_env_steps_per_s"][b]
            lines.append(
                f"World3D at batch {b} on {lib['scenes']} meshes: {rate:,.0f} steps/s "
                f"{_pm(report['steps_spread']['with_resets'][b])} with resets ({verdict} the goal of "
                f"{report['steps_goal']:,}); step alone {only:,.0f} {_pm(report['steps_spread']['step_only'][b])}"
            )
    lines.append(f"median of {report['repeats']} runs each; ±: half the range between the slowest and the fastest run")
    return "\n".join(lines)
