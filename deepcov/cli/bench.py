"""``deepcov bench``: environment steps per second of the batched world (see ``deepcov.experiments.bench``)."""

from __future__ import annotations

import argparse

import torch
from tqdm import tqdm

from deepcov.util import jsonio

MAX_BATCH = 2**24  # a few GB of world state; beyond it the allocation cannot be made on common machines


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
        "per-environment numpy reference with the ratio.",
    )
    p.add_argument("--batch-sizes", type=_batch_sizes, default=[1, 256, 4096, 65536], help="comma-separated")
    p.add_argument("--device", choices=["cpu", "cuda"], default="cpu")
    p.add_argument(
        "--steps",
        type=_integer(1),
        default=None,
        help="timed steps per batch size, after a warm-up of a tenth as many (default: about 2^20 environment "
        "steps, 20 to 500 steps)",
    )
    p.add_argument("--numpy-steps", type=_integer(0), default=3000, help="environment steps of the numpy reference")
    p.add_argument("--threads", type=_integer(1), default=None, help="torch CPU threads (default: torch's)")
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
    if args.threads is not None:
        torch.set_num_threads(args.threads)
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
