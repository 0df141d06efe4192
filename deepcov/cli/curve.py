"""``deepcov curve RUN_DIR [RUN_DIR ...] [--cases FILE|NAME] [--targets R ...] [--min-success S] [--out FILE.png]
[--json]`` and ``deepcov curve --history CHECKPOINT [CHECKPOINT ...] [--labels L ...] [--out FILE.png]``.

Every periodic checkpoint of each run (``RUN/checkpoints/step_*.pt``) and its final ``RUN/checkpoint.pt``
scored on the cases (default the 256 held-out cases, ``heldout``); a sweep directory stands for its
trials. Per run: the frames and training time of the first checkpoint with at least 99 % success
(``--min-success``) and a ratio to optimal at most each target (default 1.15 and 1.05); over the runs
the mean with its 95 % bootstrap interval (a run that never reaches a target is counted apart), and
the final checkpoints' success rate and ratio (``deepcov.experiments.curve``, where every field is
defined). ``--history``: each checkpoint's own validation history (the run's validation cases,
nothing scored), for checkpoints without their run directory, e.g. the shipped ones. ``--out``
draws the ratio and success rate against frames, one line per run
(``deepcov.figures.quality.quality_figure``).

With ``--json`` the output is one object ``{"cases": n or null (--history), "targets": [...],
"min_success", "runs": [{"run", "points": [{"checkpoint", "frames", "wall_s", "success_rate",
"mean_steps", "ratio_to_optimal", "collisions", "eval_s"}, ...], "final": point or null, "reached":
{target: {"checkpoint", "frames", "wall_s"} or null}}, ...], "summary": {target: {"reached", "runs",
"frames", "wall_s"}, "final_success_rate", "final_ratio_to_optimal"}}`` (each aggregate ``{"mean",
"iqm", "ci"}``).
"""

from __future__ import annotations

from deepcov.cli.errors import UsageError
from deepcov.cli.options import add_scoring_options
from deepcov.util import jsonio
from deepcov.util.files import save_figure, writing

TARGETS = (1.15, 1.05)  # deepcov.experiments.curve's defaults, not imported: --help stays light
MIN_SUCCESS = 0.99


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "curve",
        help="every checkpoint of training runs on held-out cases: frames and time to a target ratio",
        description="Score every periodic checkpoint of each run on the same cases and report, per run and over "
        "the runs (mean and 95 % bootstrap CI), the frames and training time at which a checkpoint first reaches "
        "at least 99 % success and at most each target ratio to optimal; --out draws quality against frames.",
    )
    p.add_argument(
        "runs",
        nargs="+",
        metavar="RUN_DIR",
        help="run directories or deepcov sweep directories (with --history: checkpoints or shipped names)",
    )
    p.add_argument("--cases", help="cases file or shipped name (default heldout: the 256 held-out cases)")
    p.add_argument(
        "--targets",
        nargs="+",
        type=float,
        default=list(TARGETS),
        metavar="R",
        help="ratios to optimal to reach (default 1.15 1.05)",
    )
    p.add_argument(
        "--min-success",
        type=float,
        default=MIN_SUCCESS,
        metavar="S",
        help="success rate a checkpoint needs to reach a target (default 0.99)",
    )
    p.add_argument(
        "--history", action="store_true", help="read each checkpoint's validation history instead of scoring"
    )
    p.add_argument("--labels", nargs="+", metavar="LABEL", help="one label per run, for the printout and figure")
    p.add_argument("--out", metavar="FILE.png", help="draw the ratio and success rate against frames here")
    add_scoring_options(p)
    p.set_defaults(run=run)


def run(args) -> int:
    from deepcov.experiments import curve
    from deepcov.experiments.heldout import HeldOut
    from deepcov.runs import shipped
    from deepcov.util.devices import resolve_device

    heldout = None
    if args.history:
        if args.cases is not None:
            raise UsageError("--history reads the checkpoints' validation history: leave out --cases")
    else:
        args.cases = args.cases or "heldout"
        heldout = HeldOut.read(shipped.resolve_cases(args.cases), resolve_device(args.device), args.uncoverable)
    runs = list(args.runs) if args.history else [str(d) for d in curve.run_dirs(args.runs)]  # a sweep: its trials
    if args.labels and len(args.labels) != len(runs):
        raise UsageError(f"--labels: {len(args.labels)} labels for {len(runs)} runs")
    labels = dict(zip(runs, args.labels, strict=True)) if args.labels else {}
    result = curve.curves(args.runs, heldout, args.targets, args.min_success)
    if args.out:
        _draw(result, labels, args)
    if args.json:
        out = {
            "cases": None if heldout is None else len(heldout),
            "targets": list(args.targets),
            "min_success": args.min_success,
            **result,
        }
        print(jsonio.dumps(out))
        return 0
    source = "validation history" if heldout is None else f"{len(heldout)} cases: cases file {args.cases}"
    print(f"{len(result['runs'])} runs, {source}; a target needs success >= {args.min_success:g}")
    print(curve.format_report(result, args.targets, labels))
    if args.out:
        print(f"wrote {args.out}")
    return 0


def _draw(result: dict, labels: dict, args) -> None:
    from deepcov.figures.quality import quality_figure

    curves = {labels.get(c["run"], c["run"]): c["points"] for c in result["runs"]}
    what = "validation" if args.history else "held-out"
    fig = quality_figure(curves, args.targets, what)
    with writing(args.out):
        save_figure(fig, args.out, dpi=120)
