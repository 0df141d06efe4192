"""``deepcov render``: the paper's figures as image files.

- ``--checkpoint PATH --a A --b B --c C --start-cell K --out FILE.png``: one greedy episode of a
  tabular or DQN checkpoint drawn as in Fig. 6 (``deepcov.figures.render.render_episode``);
  ``--optimal`` instead of ``--checkpoint``: the oracle's optimal plan; ``--greedy``: the greedy
  heuristic (``deepcov.sim.policies.GreedyPolicy``). ``--out FILE.gif``: the episode animated instead,
  one frame per step (``deepcov.sim.frames.save_gif``). ``--search SPEC`` (with ``--checkpoint``): the episode of
  search at decision time over the checkpoint's Q-values instead (``deepcov.eval.search``, e.g. ``beam:8``).
- ``--greedy --start-cells K1 K2 ...``: the greedy team's episode, each agent in its own colour
  (``deepcov.worlds.team``).
- ``--policy NAME | --checkpoint CKPT --cases FILE3D [--case I]``: one 3D episode
  (``deepcov.worlds.space``).

An episode is drawn by the kind of world it is in (``deepcov.worlds``); an option that kind does not act on is
refused in one line.
- ``--sensor --out FILE.png [--a A --b B --c C]``: the sensor model as in Fig. 1 and 4 (FOV at every
  camera rotation; a view where the object blocks rays), ``deepcov.sim.draw.sensor_figure``; the
  object defaults to (8, 8, 2).
- ``--curves RUN_DIR [RUN_DIR ...] --out FILE.png``: the learning curves of training runs from their
  TensorBoard logs, as in Fig. 5 (``deepcov.figures.render.curves_figure``).
- ``--curves SWEEP_DIR --out FILE.png``: a ``deepcov sweep`` directory's validation curves, one line
  per group: the mean over seeds with a 95 % bootstrap band (``deepcov.experiments.sweep.curves``).
- ``--families --out FILE.png [--seed S]``: random objects of every shape family
  (``deepcov.figures.families.families_figure``).

Episodes and the sensor model take any object: ``--points FILE`` (JSON ``{"points": [[x, y], ...]}``)
instead of ``--a --b --c``.
"""

from __future__ import annotations

from deepcov.cli.errors import UsageError
from deepcov.cli.options import add_search_option
from deepcov.util.files import save_figure, writing

MIN_DPI, MAX_DPI = 10, 1200  # above it, a figure of a few inches is an image too large to allocate


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "render",
        help="draw an episode (Fig. 6), the sensor model (Fig. 1, 4) or learning curves (Fig. 5)",
        description="Draw one greedy episode of a checkpoint, of the oracle's optimal plan or of the greedy "
        "heuristic as in the paper's Fig. 6; or the sensor model (--sensor); or training curves (--curves).",
    )
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument(
        "--checkpoint", help="tabular or DQN checkpoint (a file or a shipped name) whose greedy policy is drawn"
    )
    what.add_argument("--optimal", action="store_true", help="draw the oracle's optimal plan")
    what.add_argument("--greedy", action="store_true", help="draw the greedy heuristic's episode")
    what.add_argument("--sensor", action="store_true", help="draw the sensor model (FOV rotations, occlusion)")
    what.add_argument(
        "--curves", nargs="+", metavar="DIR", help="draw the learning curves of these runs, or of one sweep directory"
    )
    what.add_argument("--families", action="store_true", help="draw random objects of every shape family")
    what.add_argument(
        "--policy", choices=["greedy", "cover-then-tour", "random"], help="draw a 3D planner's episode (with --cases)"
    )
    what.add_argument("--families3d", action="store_true", help="draw a mesh of every 3D family (see --seed)")
    p.add_argument("--cases", help="with --policy or a 3D checkpoint: a 3D (team) cases file (or shipped name)")
    p.add_argument("--case", type=int, help="with --policy: which case of --cases (default 0)")
    p.add_argument("--device", default="cpu", choices=["cpu", "cuda"], help="torch device (default cpu)")
    p.add_argument("--a", type=float, help="height a (m)")
    p.add_argument("--b", type=float, help="centre b (m)")
    p.add_argument("--c", type=float, help="width c (m)")
    p.add_argument("--points", metavar="FILE", help='instead of --a --b --c: JSON file {"points": [[x, y], ...]}')
    p.add_argument("--start-cell", type=int, help="start cell i + 10 j of the episode")
    p.add_argument(
        "--start-cells", type=int, nargs="+", metavar="K", help="with --greedy or a team --checkpoint: its start cells"
    )
    p.add_argument("--seed", type=int, default=0, help="with --families: seed of the drawn objects (default 0)")
    p.add_argument(
        "--out", required=True, help="image file to write (episode.png; episode.gif: animated, one frame per step)"
    )
    p.add_argument("--dpi", type=int, default=120, help="resolution of the image (default 120)")
    add_search_option(p)
    p.set_defaults(run=run, _parser=p)


def _curves(dirs: list[str]):
    from pathlib import Path

    from deepcov.experiments.sweep.plan import SUMMARY_FILE
    from deepcov.figures import render

    sweeps = [d for d in dirs if (Path(d) / SUMMARY_FILE).is_file()]
    if not sweeps:
        return render.curves_figure({path: path for path in dirs})
    if len(dirs) > 1:
        raise UsageError(f"--curves takes one sweep directory ({sweeps[0]}) or run directories, not both")
    from deepcov.experiments.sweep.curves import sweep_curves_figure

    return sweep_curves_figure(sweeps[0])


def run(args) -> int:
    from deepcov.eval.scoring import evaluation_world
    from deepcov.sim import draw
    from deepcov.sim.config import WorldConfig
    from deepcov.worlds.plane import shape_of

    if not MIN_DPI <= args.dpi <= MAX_DPI:
        raise UsageError(f"--dpi {args.dpi} is outside {MIN_DPI}..{MAX_DPI}")
    if args.families3d:
        from deepcov.figures.render3d import families_figure

        save_figure(families_figure(seed=args.seed), args.out, dpi=args.dpi)
        print(f"wrote {args.out}")
        return 0
    if not (args.sensor or args.curves or args.families):  # an episode: drawn by the kind of world it is in
        from deepcov import worlds

        return worlds.run(args, "render")
    if args.cases is not None or args.case is not None:
        raise UsageError("--cases and --case go with --policy (3D episodes)")
    if args.search is not None:
        raise UsageError("--search goes with --checkpoint")
    if args.start_cell is not None:
        raise UsageError("--start-cell goes with --checkpoint, --optimal or --greedy")
    if str(args.out).lower().endswith(".gif"):
        raise UsageError("--out FILE.gif animates an episode: it goes with --checkpoint, --optimal or --greedy")
    if (args.curves or args.families) and any(v is not None for v in (args.a, args.b, args.c, args.points)):
        raise UsageError("--a, --b, --c and --points do not go with --curves or --families")
    if args.curves:
        fig = _curves(args.curves)
    elif args.families:
        from deepcov.figures.families import families_figure

        fig = families_figure(WorldConfig(), seed=args.seed)
    else:
        shape = shape_of(args, default=(8.0, 8.0, 2.0))
        fig = draw.sensor_figure(evaluation_world(WorldConfig(dtype="float64")), shape)
    with writing(args.out):
        save_figure(fig, args.out, dpi=args.dpi)
    print(f"wrote {args.out}")
    return 0
