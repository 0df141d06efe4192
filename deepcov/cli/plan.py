"""``deepcov plan --mesh FILE [--units m|cm|mm] [--up z|y] [--fit] [--cell M] [--points N] [--seed S]
[--start X Y Z] [--tracer auto|embree|torch] (--policy cover-then-tour|greedy | --checkpoint CKPT [--search SPEC])
--out PLAN.json|PLAN.csv [--view VIEW.html]``.

A plan a camera can fly around a mesh of one's own, in the file's frame and units (docs/plan.md): the mesh
read (``deepcov.sim3d.frame``: units, up axis, ``--fit`` to scale and place it in the workspace; degenerate and
repeated faces dropped and counted), its targets sampled and its visibility table traced, one episode of the
policy from the start, and the plan written (``deepcov.eval.plan3d``), with ``--view`` also as a page
(``deepcov.figures.plan_view``). Prints one line: steps, coverage,
path length and seconds.
"""

from __future__ import annotations

import math
import time

from deepcov.util.errors import UsageError

POLICIES = ("cover-then-tour", "greedy")
START_TRIES = 256  # drawn starts tried for one that reaches a view of every target


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "plan",
        help="a flyable camera plan around a mesh file of your own (JSON or CSV)",
        description="Plan the camera's path around a mesh file (OBJ, PLY, STL, GLB): every target seen, the "
        "poses written in the file's own frame and units.",
    )
    p.add_argument("--mesh", required=True, metavar="FILE", help="the mesh file (OBJ, PLY, STL, OFF, GLB, glTF)")
    p.add_argument("--units", choices=["m", "cm", "mm"], default="m", help="the file's length unit (default m)")
    p.add_argument("--up", choices=["z", "y"], default="z", help="the file's up axis (default z)")
    p.add_argument("--fit", action="store_true", help="scale and place the mesh in the workspace like the 3D families")
    p.add_argument("--cell", type=float, metavar="M", help="lattice spacing in the file's units (default 0.5 m)")
    p.add_argument("--points", type=int, default=128, metavar="N", help="targets sampled on the mesh (default 128)")
    p.add_argument("--seed", type=int, default=0, help="seed of the targets and of a drawn start (default 0)")
    p.add_argument(
        "--start",
        nargs=3,
        type=float,
        metavar=("X", "Y", "Z"),
        help="start at the lattice cell nearest this point (file units; default: a free cell drawn with --seed)",
    )
    p.add_argument("--policy", choices=POLICIES, help="a classical planner")
    p.add_argument("--checkpoint", metavar="CKPT", help="a 3D checkpoint (a file or a shipped name, e.g. dqn3d)")
    p.add_argument("--search", metavar="SPEC", help="with --checkpoint: search at decision time (e.g. beam:4)")
    p.add_argument("--device", default="cpu", help="torch device of the world (default cpu)")
    p.add_argument(
        "--tracer",
        choices=["auto", "embree", "torch"],
        default="auto",
        help="the visibility table's ray tracer: Embree on the CPU (auto, when installed: fast on large meshes) or "
        "deepcov's torch tracer on --device",
    )
    p.add_argument("--out", required=True, metavar="PLAN", help="the plan file: .json (everything) or .csv (steps)")
    p.add_argument(
        "--view", metavar="VIEW.html", help="also an interactive page of the plan (self-contained, opens offline)"
    )
    p.set_defaults(run=run, _parser=p)


def run(args) -> int:
    from pydantic import ValidationError

    from deepcov.eval.plan3d import PLAN_SUFFIXES, flight_plan, fly, write_plan
    from deepcov.sim3d.config import World3DConfig
    from deepcov.sim3d.frame import UNITS, read_user_mesh
    from deepcov.sim3d.scene import make_scene
    from deepcov.sim3d.world import World3D
    from deepcov.util.devices import resolve_device

    if (args.policy is None) == (args.checkpoint is None):
        raise UsageError(
            "plan: name a planner with --policy (cover-then-tour, greedy) or a 3D checkpoint with --checkpoint"
        )
    if args.search is not None and args.checkpoint is None:
        raise UsageError("plan --search: searches a learned policy's Q-values; name it with --checkpoint")
    if not args.out.lower().endswith(PLAN_SUFFIXES):
        raise UsageError(f"plan --out {args.out}: a .json or .csv file")
    if args.view is not None and not args.view.lower().endswith(".html"):
        raise UsageError(f"plan --view {args.view}: an .html file")
    if args.view is not None:
        from deepcov.figures.plan_view import require_plotly

        require_plotly()
    if not 1 <= args.points <= 4096:
        raise UsageError(f"plan --points {args.points}: between 1 and 4096")
    if args.cell is not None and not (math.isfinite(args.cell) and args.cell > 0):
        raise UsageError(f"plan --cell {args.cell:g}: a positive length")
    if args.start is not None and not all(math.isfinite(v) for v in args.start):
        raise UsageError("plan --start: X Y Z must be finite numbers")
    device = resolve_device(args.device)
    config = World3DConfig(n_points=args.points)
    tic = time.perf_counter()
    mesh, frame, report = read_user_mesh(args.mesh, config, args.units, args.up, args.fit)
    if args.cell is not None:
        cell = args.cell * (frame.scale if args.fit else UNITS[args.units])
        try:
            config = World3DConfig(**{**config.model_dump(), "cell": cell})
        except ValidationError as err:
            raise UsageError(f"plan --cell {args.cell:g}: {err.errors()[0]['msg']}") from None
    tracer = args.tracer
    if tracer == "auto":
        from deepcov.sim3d import embree

        tracer = "embree" if embree.available() else "torch"
    scene = make_scene(mesh, config, seed=args.seed, device=device, tracer_name=tracer)
    world = World3D(config, [scene], device, seed=args.seed)
    table_seconds = time.perf_counter() - tic
    start = _start(world, frame, args)
    name, policy = _policy(args, world)
    steps, seconds = fly(world, start, policy)
    plan = flight_plan(
        world,
        frame,
        steps,
        scene.points.cpu(),
        scene.normals.cpu(),
        start=frame.from_world(_centre(world, int(start.cell[0]))).tolist(),
        unseeable=(~scene.coverable).nonzero().squeeze(1).tolist(),
        success=sum(len(s["new"]) for s in steps) == int(scene.coverable.sum()),
        policy=name,
        seconds=seconds,
        table_seconds=table_seconds,
        tracer=tracer,
        mesh={"file": str(args.mesh), **report.__dict__},
    )
    write_plan(plan, args.out)
    if args.view is not None:
        from deepcov.figures.plan_view import write_plan_view

        write_plan_view(plan, frame.from_world(mesh.vertices), mesh.faces, args.view)
    print(
        f"{args.out}: {len(plan['steps'])} steps of {name}, coverage {plan['coverage']:.3f} "
        f"({len(plan['unseeable'])} targets no pose sees), path {plan['path_length']:.3g} {frame.units}, "
        f"{seconds:.2f} s planning, {table_seconds:.2f} s reading and tracing the mesh"
    )
    return 0


def _centre(world, cell: int):
    import torch

    from deepcov.sim3d.camera import cell_centres

    return cell_centres(world.config, torch.float64)[cell].numpy()


def _start(world, frame, args):
    """The start state: the free cell nearest ``--start``, or a drawn free cell that reaches every target."""
    import torch

    from deepcov.sim3d.camera import cell_centres
    from deepcov.sim3d.cases import reaches_all
    from deepcov.sim3d.world import Pose

    config = world.config
    scene = torch.zeros(1, dtype=torch.long, device=world.device)
    if args.start is None:
        for _ in range(START_TRIES):
            state = world.reset(scene)
            if reaches_all(world, state):
                return state
        raise UsageError(f"plan: no drawn start of {START_TRIES} reaches a view of every target (give --start)")
    point = torch.tensor(frame.to_world(args.start), dtype=torch.float64)
    centres = cell_centres(config, torch.float64)
    cell = int((centres - point).norm(dim=1).argmin())
    if (centres[cell] - point).abs().max() > config.cell:
        raise UsageError(f"plan --start {' '.join(f'{v:g}' for v in args.start)}: outside the workspace")
    if not bool(world.free[0, cell]):
        raise UsageError(f"plan --start {' '.join(f'{v:g}' for v in args.start)}: that cell collides with the mesh")
    level = min(range(len(config.tilts_deg)), key=lambda i: abs(config.tilts_deg[i]))
    zero = torch.zeros(1, dtype=torch.long, device=world.device)
    pose = Pose(torch.tensor([cell], device=world.device), zero, zero + level, zero)
    return world.reset(scene, pose)


def _policy(args, world):
    """(name, policy) of --policy or --checkpoint [--search]."""
    from deepcov.eval import scoring3d
    from deepcov.worlds.searching import searched
    from deepcov.worlds.space import learned_policies

    if args.policy is not None:
        return args.policy, scoring3d.make_policy(args.policy)
    policy = learned_policies([args.checkpoint], world)[args.checkpoint]
    if args.search is None:
        return args.checkpoint, policy
    return f"{args.checkpoint} + search {args.search}", searched(policy, args.search, world)
