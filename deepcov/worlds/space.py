"""The 3D world as the commands see it (world3d.md): ``inspect --mesh``, and ``evaluate``, ``compare`` and
``render`` on a 3D cases file.

``inspect --mesh FILE [--points N] [--seed S] [--pose X Y Z PAN TILT ZOOM] [--json] [--out FILE.png]``:
with ``--json`` one object ``{"workspace": [[x0, y0, z0], [x1, y1, z1]], "points", "normals",
"coverable"}`` and, with ``--pose``, ``"camera": [x, y, z], "in_view", "visible"`` (in view: inside the
frustum and range and facing the camera; visible: in view and not occluded). X Y Z in metres; PAN degrees
counter-clockwise from +x about z, TILT degrees up from the horizontal (any angles); ZOOM a level index.

``evaluate (--policy NAME | --checkpoint CKPT [--search SPEC]) --cases FILE [--json]``: per-case ``results``
(``case``, ``success``, ``steps``, ``fraction_covered``, ``collisions``, ``seconds``, ``bound``, ``ratio_to_bound``)
and a ``summary`` (with ``--search``: ``search``, ``ms_per_case``, ``ms_per_decision``).
``compare --cases FILE [--checkpoint CKPT ...] [--search SPEC ...] [--json]``: one row per learned checkpoint
(named as given) and per (checkpoint, search), per planner and random, and the bound
(``deepcov.experiments.compare3d``).
``render (--policy NAME | --checkpoint CKPT [--search SPEC]) --cases FILE [--case I] --out FILE.png|gif``: one
episode drawn.
"""

from __future__ import annotations

import math

from deepcov.util import jsonio
from deepcov.util.errors import UsageError
from deepcov.util.formatting import number
from deepcov.worlds.kind import WorldKind
from deepcov.worlds.searching import search_fields, searched, searched_entrants

POLICY_CHOICES = ("greedy", "cover-then-tour", "random")


def load_cases(args):
    """The built cases of ``--cases`` (a 3D cases file or shipped name), with --uncoverable's rule."""
    from deepcov.runs import shipped
    from deepcov.sim3d.cases import build_cases, read_cases
    from deepcov.util.devices import resolve_device

    config, cases = read_cases(shipped.resolve_cases(args.cases))
    built = build_cases(cases, config, getattr(args, "uncoverable", "refuse"), resolve_device(args.device))
    names = getattr(args, "checkpoint", None)
    return continuous_cases(built) if _any_continuous([names] if isinstance(names, str) else names) else built


def _any_continuous(names) -> bool:
    """Whether a named checkpoint is a continuous-action 3D learner's (its cases are then played in that world)."""
    from deepcov.learners.registry import LEARNERS, get_learner
    from deepcov.runs import shipped
    from deepcov.runs.checkpoints import CheckpointError, load_checkpoint

    for name in names or ():
        try:
            learner = load_checkpoint(shipped.resolve_checkpoint(name)).get("learner")
        except CheckpointError:
            continue  # reported in one line where the policy is loaded
        if learner in LEARNERS and get_learner(learner).continuous:
            return True
    return False


def continuous_cases(built):
    """The cases in the continuous-action 3D world (continuous3d.md): the same scenes and starts; the planners and
    the lattice checkpoints play there unchanged (their lattice actions are its actions)."""
    from deepcov.sim3d.cases import Built
    from deepcov.sim3d.continuous import ContinuousWorld3D

    w = built.world
    world = ContinuousWorld3D(w.config, w.scenes, w.device)
    return Built(world, world.continuous(built.start), built.coverable, built.names)


def is_3d_cases(name) -> bool:
    from deepcov.runs import shipped
    from deepcov.sim3d.cases import is_3d_file

    if name is None:
        return False
    try:
        return is_3d_file(shipped.resolve_cases(name))
    except ValueError:
        return False


def learned_policies(names, world) -> dict:
    """name as given -> the greedy policy of that checkpoint (a file or a shipped name) in the 3D ``world``;
    CheckpointError (one line) for a missing, corrupt or 2D one."""
    from deepcov.learners import policy_for_checkpoint
    from deepcov.runs import shipped
    from deepcov.runs.checkpoints import CheckpointError, load_checkpoint

    out = {}
    for name in names or ():
        path = shipped.resolve_checkpoint(name)
        try:
            out[name] = policy_for_checkpoint(load_checkpoint(path), world)
        except CheckpointError as err:
            reason = str(err).removeprefix("not a valid deepcov checkpoint: ")
            raise CheckpointError(f"{name}: {reason}") from None
    return out


def evaluate(args) -> int:
    from deepcov.eval.scoring3d import make_policy
    from deepcov.experiments.compare3d import evaluate as run

    if (args.policy is None) == (args.checkpoint is None):
        raise UsageError(
            "3D cases: name a planner with --policy (greedy, cover-then-tour, random) or a 3D checkpoint with "
            "--checkpoint"
        )
    built = load_cases(args)
    if args.checkpoint is not None:
        name, policy = next(iter(learned_policies([args.checkpoint], built.world).items()))
    else:
        name, policy = args.policy, make_policy(args.policy)
    if args.search is not None:
        policy = searched(policy, args.search, built.world)
    out = run(built, policy)
    out["summary"].update(policy=name, cases=str(args.cases))
    if args.search is not None:
        out["summary"].update(search_fields(policy))
    if args.json:
        print(jsonio.dumps(out))
        return 0
    for r in out["results"]:
        print(
            f"{r['case']:>28s}: steps {r['steps']:3d}  success {str(r['success']):5s}  covered "
            f"{r['fraction_covered']:.3f}  bound {r['bound']:3d}  {r['seconds']:.2f} s"
        )
    s = out["summary"]
    print(
        f"{s['episodes']} episodes of {name}: success rate {s['success_rate']:.3f}, mean covered "
        f"{s['mean_fraction_covered']:.3f}, mean steps (successful) {number(s['mean_steps'])}, "
        f"{s['seconds_per_case']:.2f} s per case"
        + (f", search {s['search']}: {s['ms_per_decision']:.1f} ms per decision" if args.search is not None else "")
    )
    return 0


def compare(args) -> int:
    from deepcov.experiments.compare3d import compare as run

    built = load_cases(args)
    if args.search and not args.checkpoint:
        raise UsageError("compare --search: name the 3D checkpoints to search with --checkpoint")
    entrants = searched_entrants(learned_policies(args.checkpoint, built.world), args.search, built.world)
    rows = run(built, entrants, seed=args.seed, exact=args.exact)
    if args.search:
        for row in rows:
            row.update(search_fields(entrants.get(row["policy"])))
    if args.json:
        print(jsonio.dumps({"rows": rows}))
        return 0
    print(f"{len(built)} 3D cases: cases file {args.cases}")
    print(format_table(rows))
    print(
        "mean steps: over each policy's successful episodes (bound: the mean lower bound); ratio to best planner: "
        "mean over its solved cases of steps / the fewest steps greedy or cover-then-tour took there; ratio to "
        "bound: mean of steps / the case's lower bound; seconds: decision time per case"
    )
    return 0


def format_table(rows: list[dict]) -> str:
    exact = "ratio_to_optimal" in rows[0]
    head = f"{'policy':18s} {'success':>8s} {'covered':>8s} {'steps':>7s} {'/best':>6s} {'/bound':>7s} {'s/case':>8s}"
    lines = [head + (f" {'/optimal':>9s}" if exact else "")]
    for r in rows:
        lines.append(
            f"{r['policy']:18s} {number(r['success_rate'], '.3f'):>8s} {number(r['mean_fraction_covered'], '.3f'):>8s} "
            f"{number(r['mean_steps']):>7s} {number(r['ratio_to_best_planner'], '.3f'):>6s} "
            f"{number(r['ratio_to_bound'], '.2f'):>7s} {number(r['seconds_per_case'], '.3f'):>8s}"
            + (f" {number(r.get('ratio_to_optimal'), '.3f'):>9s}" if exact else "")
        )
    return "\n".join(lines)


def inspect(args) -> int:
    import torch

    from deepcov.sim3d import camera, tracer
    from deepcov.sim3d.config import World3DConfig
    from deepcov.sim3d.mesh import load_mesh
    from deepcov.sim3d.scene import SURFACE_OFFSET, make_scene

    if any(getattr(args, k, None) is not None for k in ("a", "b", "c", "cell", "camera")):
        raise UsageError("--mesh goes with --points N, --seed, --pose, --json and --out (not the 2D options)")
    n = _points(args.points)
    config = World3DConfig(n_points=n) if n else World3DConfig()
    mesh = load_mesh(args.mesh, config)
    scene = make_scene(mesh, config, seed=args.seed)
    w, h = config.half_width, config.height
    out = {
        "workspace": [[-w, -w, 0.0], [w, w, h]],
        "points": scene.points.double().tolist(),
        "normals": scene.normals.double().tolist(),
        "coverable": scene.coverable.tolist(),
        "triangles": int(mesh.faces.shape[0]),
        "free_cells": int(scene.free.sum()),
    }
    visible = None
    if args.pose is not None:
        x, y, z, pan, tilt, zoom = args.pose
        if not all(math.isfinite(v) for v in args.pose):
            raise UsageError("--pose: X Y Z PAN TILT ZOOM must be finite numbers")
        if zoom != int(zoom) or not 0 <= zoom < config.n_zooms:
            raise UsageError(f"--pose: ZOOM is a level index 0..{config.n_zooms - 1}, got {zoom:g}")
        cam = torch.tensor([[x, y, z]], dtype=torch.float32)
        frames = camera.orientation_frames(config, [pan], [tilt])
        seen = camera.in_view(cam, frames, scene.points, scene.normals, config.max_incidence_deg)[0, int(zoom)]
        starts = scene.points + SURFACE_OFFSET * scene.normals
        triangles = torch.as_tensor(mesh.triangles, dtype=torch.float32)
        blocked = tracer.segments_blocked(starts, cam.expand_as(starts), triangles)
        visible = seen & ~blocked
        out.update(camera=[x, y, z], in_view=seen.tolist(), visible=visible.tolist())
    if args.out:
        _draw_inspect(args, scene, config, visible)
    if args.json:
        print(jsonio.dumps(out))
        return 0
    cover = sum(out["coverable"])
    print(f"{args.mesh}: {out['triangles']} triangles, {out['free_cells']} of {config.n_cells} cells free")
    uncoverable = len(out["points"]) - cover
    print(f"{n or config.n_points} targets (seed {args.seed}): {cover} coverable, {uncoverable} seen from no pose")
    if visible is not None:
        print(f"from the pose: {sum(out['in_view'])} in view, {int(visible.sum())} visible (not occluded)")
    return 0


def _points(value) -> int | None:
    if value is None:
        return None
    try:
        n = int(value)
    except ValueError:
        raise UsageError(f"--points with --mesh is a number of targets, got {value!r}") from None
    if not 1 <= n <= 4096:
        raise UsageError(f"--points: between 1 and 4096 targets, got {n}")
    return n


def _draw_inspect(args, scene, config, visible) -> None:
    from deepcov.figures.render3d import save_figure, scene_figure
    from deepcov.sim3d import draw

    fig = scene_figure(scene, config, covered=visible, title=str(args.mesh))
    if args.pose is not None:
        x, y, z, pan, tilt, zoom = args.pose
        draw.draw_camera(fig.axes[0], config, [x, y, z], pan, tilt, int(zoom))
    save_figure(fig, args.out)


def render(args) -> int:
    import torch

    from deepcov.eval.scoring3d import make_policy
    from deepcov.figures.render3d import episode_figure, record_episode, save_figure, save_gif

    if args.cases is None:
        raise UsageError("a 3D episode is drawn on a 3D cases file: give --cases FILE")
    if (args.policy is None) == (args.checkpoint is None):
        raise UsageError("a 3D episode is drawn with --policy (a planner) or --checkpoint (a 3D checkpoint)")
    built = load_cases(args)
    i = args.case or 0
    if not 0 <= i < len(built):
        raise UsageError(f"--case {i}: the cases file has {len(built)} cases")
    if args.checkpoint is not None:
        name, policy = next(iter(learned_policies([args.checkpoint], built.world).items()))
    else:
        name, policy = args.policy, make_policy(args.policy, args.seed)
    if args.search is not None:
        name, policy = f"{name} + search {args.search}", searched(policy, args.search, built.world)
    start = built.start.index(torch.tensor([i], device=built.world.device))
    pose = [int(v[0]) for v in (start.cell, start.pan, start.tilt, start.zoom)]
    with torch.no_grad():
        episode = record_episode(built.world, policy, scene=int(start.scene[0]), start=pose)
    title = f"{name} on {built.names[i]}"
    if str(args.out).lower().endswith(".gif"):  # 480 px frames at the default 120 dpi
        save_gif(built.world, episode, args.out, title=title, size_px=4 * args.dpi)
    else:
        save_figure(episode_figure(built.world, episode, title=title), args.out, dpi=args.dpi)
    print(f"wrote {args.out}")
    return 0


def _recognises(args) -> bool:
    if args.command == "inspect":
        return getattr(args, "mesh", None) is not None
    if args.command == "render" and args.policy is not None:
        return True  # only the 3D planners are drawn by name
    return is_3d_cases(getattr(args, "cases", None))


_CASES = frozenset({"cases", "uncoverable", "json", "device"})
KIND = WorldKind(
    name="3d",
    title="3D cases",
    recognises=_recognises,
    commands={"evaluate": evaluate, "compare": compare, "render": render, "inspect": inspect},
    honours={
        "evaluate": frozenset({"policy", "checkpoint", "search"}) | _CASES,
        "compare": frozenset({"checkpoint", "seed", "exact", "search"}) | _CASES,
        "render": frozenset({"policy", "checkpoint", "cases", "case", "seed", "device", "out", "dpi", "search"}),
        "inspect": frozenset({"mesh", "points", "seed", "pose", "json", "out"}),
    },
    hints={k: "name 3D checkpoints with --checkpoint" for k in ("tabular", "dqn", "sweep", "team")},
)
