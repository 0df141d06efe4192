"""``deepcov sweep CONFIG --out DIR [--seeds N] [--grid KEY=V1,V2,...]... [--time-limit SECONDS]
[--address ADDR] [--cpus-per-trial K] [--max-failures N] [--storage URI] [--resume] [--json]``.

Every (grid point x seed) is a Ray Tune trial running the training function of ``deepcov train``
(``deepcov.experiments.sweep.plan`` plans and summarizes, ``deepcov.experiments.sweep.tune`` runs).
Every trial's config is
validated before any trial starts. Prints the groups' table (or with ``--json`` the summary
object of ``DIR/summary.json``). A trial whose node or worker is lost is restarted from its last
checkpoint up to ``--max-failures`` times. Exit status: 0 when every trial finished, 1 when some trial
failed (its error is in the summary), 130 when interrupted (``--resume`` continues).
"""

from __future__ import annotations

import json
import sys


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "sweep",
        help="train a config over seeds and a grid of overrides on Ray Tune; statistics with 95%% CIs",
        description="Run every (grid point x seed) of a config as a Ray Tune trial (the training of deepcov train), "
        "locally or on a Ray cluster, and summarize the validation metrics per grid point: mean, interquartile "
        "mean and 95 % bootstrap confidence interval of the mean over seeds (DIR/summary.json).",
    )
    p.add_argument(
        "config", help="run config YAML, or a shipped config's name (e.g. configs/paper_single.yaml, paper_single)"
    )
    p.add_argument("--out", required=True, help="sweep directory: trials/<name>/ run directories, summary.json")
    p.add_argument("--seeds", type=int, default=3, help="seeds per grid point: config seed + 0..N-1 (default 3)")
    p.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="KEY=V1,V2,...",
        help="dotted config key and its values (YAML), e.g. settings.alpha=0.05,0.1; repeat for a product grid",
    )
    p.add_argument("--time-limit", type=float, metavar="SECONDS", help="wall-clock budget of each trial's training")
    p.add_argument("--address", help="join the Ray cluster at HOST:PORT (or 'auto') instead of starting Ray here")
    p.add_argument("--cpus-per-trial", type=float, default=1, metavar="K", help="CPUs Ray reserves per trial (1)")
    p.add_argument(
        "--max-failures",
        type=int,
        default=3,
        metavar="N",
        help="restarts of a trial from its last checkpoint after a lost node or worker (default 3)",
    )
    p.add_argument(
        "--storage",
        metavar="URI",
        help="where Tune keeps checkpoints and results, for clusters whose nodes share no disk: a shared path or a "
        "URI pyarrow takes (s3://..., gs://...); default DIR/tune",
    )
    p.add_argument("--resume", action="store_true", help="continue the interrupted (or killed) sweep in --out")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(run=run)


def run(args) -> int:
    from deepcov.cli.errors import UsageError
    from deepcov.experiments.sweep import plan as sweep
    from deepcov.runs import shipped

    args.config = str(shipped.resolve_config(args.config))
    sweep.ray_environment()  # before Ray is first imported
    from deepcov.experiments.sweep.tune import import_tune, run_sweep

    if args.time_limit is not None and not args.time_limit > 0:
        raise UsageError(f"--time-limit {args.time_limit} must be positive")
    if args.max_failures < 0:
        raise UsageError(f"--max-failures {args.max_failures} must be at least 0")
    trials = sweep.plan(args.config, sweep.parse_grid(args.grid), args.seeds)  # every config checked first
    import_tune()  # fails with the install command before anything is written
    summary, finished = run_sweep(
        args.config,
        trials,
        args.out,
        address=args.address,
        cpus_per_trial=args.cpus_per_trial,
        time_limit_s=args.time_limit,
        resume=args.resume,
        max_failures=args.max_failures,
        storage=args.storage,
    )
    if args.json:
        print(json.dumps(summary, allow_nan=False))
    else:
        print(f"{sweep.count_line(summary, len(trials))}; summary in {args.out}/{sweep.SUMMARY_FILE}")
        print(sweep.format_table(summary))
    if not finished:
        print(f"deepcov: sweep interrupted; continue it with --resume --out {args.out}", file=sys.stderr)
        return 130
    return 1 if any("error" in t for t in summary["trials"]) else 0
