"""``deepcov inspect``: one object (2D: ``deepcov.worlds.plane_inspect``) or one mesh (3D:
``deepcov.worlds.space``), the kind of world chosen by ``deepcov.worlds``."""

from __future__ import annotations


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "inspect",
        help="points, free cells, visibility and the optimum for one object",
        description="Inspect the object f(x) = a exp(-(x - b)^2 / 2c^2), or any object given by its boundary points: "
        "its 11 boundary points, the free cells, what every cell and camera covers, and the oracle's fewest steps "
        "from every start cell.",
    )
    p.add_argument("--a", type=float, help="height a (m), positive")
    p.add_argument("--b", type=float, help="centre b (m)")
    p.add_argument("--c", type=float, help="width c (m), positive")
    p.add_argument(
        "--points",
        metavar="FILE",
        help='instead of --a --b --c: JSON file {"points": [[x, y], ...]}; with --mesh: the number of targets N',
    )
    p.add_argument(
        "--mesh", metavar="FILE", help="a 3D mesh (OBJ, STL, PLY): its targets, free cells and one pose's view"
    )
    p.add_argument(
        "--pose",
        nargs=6,
        type=float,
        metavar=("X", "Y", "Z", "PAN", "TILT", "ZOOM"),
        help="with --mesh: a camera at X Y Z (m), PAN and TILT (degrees), ZOOM (level index)",
    )
    p.add_argument("--seed", type=int, default=0, help="with --mesh: seed of the sampled targets (default 0)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--out", help="draw the scene into this image file (e.g. scene.png)")
    p.add_argument("--cell", type=int, help="cell of the drawn view, i + 10 j (default: the best view)")
    p.add_argument("--camera", type=int, help="camera index 0..4 of the drawn view (default: the best view)")
    p.add_argument(
        "--kinematics",
        choices=["grid", "continuous"],
        default="grid",
        help="kinematics of the world (the oracle is exact for grid only)",
    )
    p.set_defaults(run=run, _parser=p)


def run(args) -> int:
    from deepcov import worlds

    return worlds.run(args, "inspect")
