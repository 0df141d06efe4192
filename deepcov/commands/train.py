"""``deepcov train CONFIG --run-dir DIR [key=value ...] [--resume] [--device cpu|cuda]``.

Loads and validates the config (dotted ``key=value`` overrides), prepares the run
directory and hands over to ``deepcov.learners.<config.learner>.train(config, run, resume,
device)``; the learner writes ``config.yaml``'s companions: TensorBoard events, periodic
checkpoints, ``checkpoint.pt`` and its figures.
"""

from __future__ import annotations

import importlib

from deepcov.cli import UsageError


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "train",
        help="train a learner from a YAML config into a run directory",
        description="Train the learner a config names (learner: tabular | dqn) into a run directory: resolved "
        "config.yaml, TensorBoard events, periodic checkpoints, checkpoint.pt and training figures.",
    )
    p.add_argument("config", help="run config YAML (e.g. configs/paper_single.yaml)")
    p.add_argument("overrides", nargs="*", metavar="key=value", help="dotted overrides, e.g. settings.episodes=200")
    p.add_argument("--run-dir", required=True, help="directory of the run (created; refused if it holds a run)")
    p.add_argument("--resume", action="store_true", help="continue the run in --run-dir from its latest checkpoint")
    p.add_argument(
        "--device", default=None, choices=["cpu", "cuda"], help="torch device (default: the config's, else cpu)"
    )
    p.set_defaults(run=run)
    _collect_trailing_overrides(p)


def _collect_trailing_overrides(parser) -> None:
    """Let ``key=value`` overrides follow the options too (``CONFIG --run-dir DIR key=value``).

    argparse binds a ``*`` positional once, before the first option, and leaves later
    positionals unrecognised; this moves them into ``overrides`` (checked when the config loads).
    """
    parse = parser.parse_known_args

    def parse_known_args(args=None, namespace=None):
        ns, extras = parse(args, namespace)
        later = [e for e in extras if not e.startswith("-")]
        ns.overrides = list(ns.overrides) + later
        return ns, [e for e in extras if e not in later]

    parser.parse_known_args = parse_known_args


def run(args) -> int:
    import torch

    from deepcov.config import load_run_config, validate_run_config
    from deepcov.runs import RunDir

    config = load_run_config(args.config, args.overrides)
    if args.device == "cuda" and not torch.cuda.is_available():
        raise UsageError("--device cuda: no CUDA device is available")
    run_dir = RunDir(args.run_dir)
    if args.resume:
        if not run_dir.config_path.is_file():
            raise UsageError(f"--resume: {run_dir.root} holds no run to resume")
        stored = validate_run_config(_read_yaml(run_dir.config_path), str(run_dir.config_path))
        if stored != config:
            raise UsageError(f"--resume: the config differs from the run's {run_dir.config_path}")
        if run_dir.final_checkpoint.exists():
            print(f"{run_dir.root} has finished already ({run_dir.final_checkpoint})")
            return 0
    run_dir.prepare(config, args.resume)
    learner = importlib.import_module(f"deepcov.learners.{config.learner}")
    learner.train(config, run_dir, args.resume, args.device)
    return 0


def _read_yaml(path):
    import yaml

    return yaml.safe_load(path.read_text())
