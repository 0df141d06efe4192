"""``deepcov bench``: environment steps per second of the batched world (see ``deepcov.experiments.bench``);
with ``--world 3d`` the 3D world's tracer against Embree, its table build and its stepping
(``deepcov.experiments.bench3d``)."""

from __future__ import annotations

import argparse

import torch
from tqdm import tqdm

from deepcov.cli.errors import UsageError
from deepcov.util import jsonio

MAX_BATCH = 2**24  # a few GB of world state; beyond it the allocation cannot be made on common machines
BATCH_SIZES = {"2d": [1, 256, 4096, 65536], "3d": [4096]}
THREADS_3D = 2  # torch CPU threads of --world 3d unless --threads says otherwise (the 2 cores)


def _batch_sizes(text: str) -> list[int]:
    try:
        sizes = [int(part) for part in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not comma-separated integers") from None
    if not sizes or min(sizes) < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: every batch size must be at least 1")
    if max(sizes) > MAX_BATCH:
        raise argparse.ArgumentTypeError(f"{text!r}: a batch size of at most {MAX_BATCH} (2^24) fits in memory")
    return sizes


def _integer(minimum: int):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"expected an integer of at least {minimum}, got {value}")
        return value

    return parse


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "bench",
        help="environment steps per second, batched torch against a per-environment numpy reference",
        description="Step the batched world with random actions and masked resets and report environment steps "
        "per second per batch size: random shapes, the fixed object (8, 8, 2) from its cached table, and the "
        "per-environment numpy reference with the ratio. With --world 3d: segment queries per second of deepcov's "
        "tracer and of Embree on the same segments and meshes, the seconds to build the visibility table of a new "
        "2016-triangle mesh with 256 points over every pose, and World3D's steps per second on a library of meshes.",
    )
    p.add_argument("--world", choices=["2d", "3d"], default="2d", help="which world to time (default 2d)")
    p.add_argument(
        "--batch-sizes", type=_batch_sizes, default=None, help="comma-separated (default 1,256,4096,65536; 3d: 4096)"
    )
    p.add_argument("--device", choices=["cpu", "cuda"], default="cpu")
    p.add_argument(
        "--steps",
        type=_integer(1),
        default=None,
        help="timed steps per batch size, after a warm-up of a tenth as many (default: about 2^20 environment "
        "steps, 20 to 500 steps)",
    )
    p.add_argument("--numpy-steps", type=_integer(0), default=3000, help="environment steps of the numpy reference")
    p.add_argument(
        "--threads", type=_integer(1), default=None, help=f"torch CPU threads (default: torch's; 3d: {THREADS_3D})"
    )
    p.add_argument("--fixed", action="store_true", help="time only the fixed-object table stepping")
    p.add_argument(
        "--compile", action="store_true", help="torch.compile the tracer and object generation (compiles 10-30 s first)"
    )
    p.add_argument(
        "--repeats", type=_integer(1), default=3, help="runs of each measurement: the median and the spread (default 3)"
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=run)


def run(args) -> int:
    from deepcov.experiments import bench
    from deepcov.util.devices import resolve_device

    resolve_device(args.device)
    if args.world == "3d":
        return run_3d(args)
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    args.batch_sizes = args.batch_sizes or BATCH_SIZES["2d"]
    total = bench.total_progress(args.batch_sizes, args.steps, args.numpy_steps, args.fixed, args.repeats)
    with tqdm(total=total, desc="bench", unit="step", leave=False) as bar:
        report = bench.run_bench(
            args.batch_sizes,
            device=args.device,
            steps=args.steps,
            numpy_steps=args.numpy_steps,
            fixed_only=args.fixed,
            compile=args.compile,
            seed=args.seed,
            progress=bar.update,
            repeats=args.repeats,
        )
    print(jsonio.dumps(report) if args.json else bench.format_table(report))
    return 0


def run_3d(args) -> int:
    from deepcov.experiments import bench3d

    for flag, given in (("--fixed", args.fixed), ("--compile", args.compile)):
        if given:
            raise UsageError(f"{flag} is an option of --world 2d only")
    torch.set_num_threads(args.threads or THREADS_3D)
    with tqdm(total=4, desc="bench 3d", leave=False) as bar:

        def progress(stage: str) -> None:
            bar.set_postfix_str(stage)
            bar.update(1)

        report = bench3d.run_bench3d(
            args.batch_sizes or BATCH_SIZES["3d"],
            device=args.device,
            steps=args.steps,
            repeats=args.repeats,
            seed=args.seed,
            progress=progress,
        )
    print(jsonio.dumps(report) if args.json else bench3d.format_table3d(report))
    return 0
