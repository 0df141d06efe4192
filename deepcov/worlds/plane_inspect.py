"""``deepcov inspect`` of one 2D object (world.md §2-§7, §9): its points, free cells, visibility table and optimum.

The object is a bell (``--a --b --c``) or any boundary of P points (``--points FILE``, a JSON file
``{"points": [[x, y], ...]}``, checked by ``objects.check_points``). Everything is computed in
float64 from a ``World`` whose only object it is. With
``--json`` the output is exactly one JSON object with the keys ``points``, ``free``,
``visibility``, ``coverable`` and ``optimal_steps`` (see ``inspect_object``). With ``--out`` the
scene is drawn (``deepcov.sim.draw.scene_figure``) for one view: ``--cell`` and ``--camera``, or by
default the free cell and camera that cover the most points (the first in index order on ties;
with only one of the two given, the best choice for the other).
"""

from __future__ import annotations

import sys
import warnings

import torch

from deepcov.sim.config import WorldConfig, check_shape
from deepcov.sim.world import World
from deepcov.util import jsonio
from deepcov.util.errors import UsageError
from deepcov.util.files import save_figure, writing


def make_world(a: float, b: float, c: float, kinematics: str = "grid") -> World:
    """A float64 CPU world whose only object is (a, b, c); raises ValueError (one line) for a bad shape."""
    check_shape(a, b, c)
    return _world(kinematics, shapes=[(a, b, c)])


def make_points_world(points, kinematics: str = "grid") -> World:
    """A float64 CPU world whose only object is given by its points (checked by ``objects.read_points``)."""
    return _world(kinematics, points=[[tuple(p) for p in points]])


def _world(kinematics: str, **objects) -> World:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # uncoverable points are reported by ``inspect_object``
        return World(WorldConfig(**objects, kinematics=kinematics, dtype="float64"), seed=0)


def inspect_object(world: World) -> dict:
    """The ``--json`` object for the world's single fixed object.

    points: 11 [x, y] (m); free: 100 bools (cell i + 10 j, centre outside the hull);
    visibility: 100 lists of K ints, bit k set when point k is covered from that cell centre with
    that camera (colliding cells included); coverable: bitmask of the points some free cell
    covers; optimal_steps: 100 entries, the oracle's fewest steps from that start cell, None for
    colliding cells and where full coverage is impossible (and for every cell under continuous
    kinematics, where the cell-based oracle does not apply).
    """
    from deepcov.sim import oracle

    bits = 1 << torch.arange(world.config.n_points)
    table = world.fixed_table[0].long()  # [C, K, P]
    free = world.fixed_objects["free"][0]
    if world.config.kinematics == "grid":
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # reported once, by the command
            steps = oracle.optimal_steps(world, world.fixed_inputs).tolist()[0]
    else:
        steps = [-1] * len(free)
    return {
        "points": world.fixed_objects["points"][0].tolist(),
        "free": free.tolist(),
        "visibility": (table * bits).sum(-1).tolist(),
        "coverable": int((world.fixed_coverable[0].long() * bits).sum()),
        "optimal_steps": [s if (s >= 0 and ok) else None for s, ok in zip(steps, free.tolist(), strict=True)],
    }


def choose_view(world: World, cell: int | None, camera: int | None) -> tuple[int, int]:
    """The drawn view: the given cell/camera, the rest filled in with the (free cell, camera) that
    covers the most points (first in index order on ties). Out-of-range values raise UsageError."""
    c = world.config
    if cell is not None and not 0 <= cell < c.n_cells:
        raise UsageError(f"--cell {cell} is outside 0..{c.n_cells - 1}")
    if camera is not None and not 0 <= camera < c.n_cameras:
        raise UsageError(f"--camera {camera} is outside 0..{c.n_cameras - 1}")
    score = world.fixed_table[0].sum(-1)  # [C, K] points covered
    score = torch.where(world.fixed_objects["free"][0][:, None], score, -1)
    if cell is not None:
        score[torch.arange(c.n_cells) != cell] = -2
        score[cell] = score[cell].clamp_min(0)  # a colliding cell may still be drawn when asked for
    if camera is not None:
        score[:, torch.arange(c.n_cameras) != camera] = -3
    best = int(score.argmax())  # first maximum in (cell, camera) order
    return best // c.n_cameras, best % c.n_cameras


def inspect(args) -> int:
    """``deepcov inspect`` of a bell or a boundary of points."""
    bell = [args.a, args.b, args.c]
    if args.points is not None:
        if any(v is not None for v in bell):
            raise UsageError("--points goes instead of --a, --b, --c")
        from deepcov.sim.objects import read_points

        world = make_points_world(read_points(args.points, WorldConfig()), args.kinematics)
    elif any(v is None for v in bell):
        raise UsageError("give --a, --b and --c, or --points FILE")
    else:
        world = make_world(args.a, args.b, args.c, args.kinematics)
    name = _name(world)
    cell, camera = choose_view(world, args.cell, args.camera)
    report = inspect_object(world)
    missing = [k for k, ok in enumerate(world.fixed_coverable[0].tolist()) if not ok]
    if missing:
        print(
            f"deepcov: warning: points {missing} of {name} cannot be covered "
            "from any free cell; they are left out of the targets",
            file=sys.stderr,
        )
    if args.kinematics != "grid":
        print("deepcov: note: optimal_steps are null: the oracle is exact for grid kinematics only", file=sys.stderr)
    if args.out:
        from deepcov.sim import draw

        fig = draw.scene_figure(world, world.fixed_inputs[0], cell, camera)
        with writing(args.out):
            save_figure(fig, args.out, dpi=130)
    if args.json:
        print(jsonio.dumps(report))
    else:
        print(_summary(world, report, cell, camera, args.out))
    return 0


def _summary(world: World, report: dict, cell: int, camera: int, out: str | None) -> str:
    n = world.config.n_points
    steps = [s for s in report["optimal_steps"] if s is not None]
    lines = [
        f"object {_name(world)}",
        "points: " + "  ".join(f"p{k} ({x:.2f}, {y:.2f})" for k, (x, y) in enumerate(report["points"])),
        f"free cells: {sum(report['free'])} of {len(report['free'])}",
        f"coverable points: {bin(report['coverable']).count('1')} of {n} (bitmask {report['coverable']})",
    ]
    if steps:
        lines.append(
            f"optimal steps over free starts: mean {sum(steps) / len(steps):.2f}, min {min(steps)}, max {max(steps)}"
        )
    seen = report["visibility"][cell][camera]
    covered = ", ".join(f"p{k}" for k in range(n) if seen >> k & 1) or "nothing"
    deg = world.config.cameras_deg[camera]
    lines.append(
        f"view: cell {cell} (i={cell % world.config.grid}, j={cell // world.config.grid}), "
        f"camera {camera} ({deg:g} deg) covers {covered}"
    )
    if out:
        lines.append(f"wrote {out}")
    return "\n".join(lines)


def _name(world: World) -> str:
    if world.config.shapes:
        a, b, c = world.config.shapes[0]
        return f"(a, b, c) = ({a:g}, {b:g}, {c:g})"
    return f"of {world.config.n_points} given points"
