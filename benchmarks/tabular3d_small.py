"""The 3D tabular reference on small 3D cases, beside greedy next-best-view, cover-then-tour and the optimum.

    python benchmarks/tabular3d_small.py [--cases 0,1,2,3,4,5,6] [--seeds 0] [--config configs/tabular3d_small.yaml]
        [--checkpoint NAME=PATH ...] [--json docs/tabular3d_small.json] [key=value ...]

For every case index of ``world3d/small`` (default: the first seven, one per family) and every seed, trains
``configs/tabular3d_small.yaml`` with ``settings.case`` (and ``seed``) set, through ``run_training`` as
``deepcov train`` does, into a temporary run directory; then plays the case once with the learned greedy
policy, with greedy next-best-view and with cover-then-tour on the World3D, and reads the exact fewest steps
(``deepcov.sim3d.oracle``, as the learner computed it). ``--checkpoint NAME=PATH`` adds a learned 3D policy
(a DQN, say) played on the same cases. Trailing ``key=value`` are config overrides (e.g.
``settings.episodes=20000``). Prints one line per case and writes the rows as JSON.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import tempfile
import time
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from deepcov.eval.scoring3d import make_policy, run_episodes  # noqa: E402
from deepcov.experiments.training import run_training  # noqa: E402
from deepcov.learners import load_run_config, policy_for_checkpoint  # noqa: E402
from deepcov.runs import shipped  # noqa: E402
from deepcov.runs.checkpoints import load_checkpoint  # noqa: E402
from deepcov.sim3d.cases import build_cases, read_cases  # noqa: E402


def one_case(config, index: int, seed: int, others: dict) -> dict:
    world, cases = read_cases(shipped.resolve_cases(config.settings.cases))
    built = build_cases([cases[index]], world)
    with tempfile.TemporaryDirectory() as tmp:
        tic = time.perf_counter()
        summary = run_training(config, Path(tmp) / "run")
        wall = time.perf_counter() - tic
        path = Path(tmp) / "run" / "checkpoint.pt"
        data = load_checkpoint(path)
        policy = policy_for_checkpoint(data, built.world)
        size = path.stat().st_size
    learned = run_episodes(built, policy)[0]
    row = {
        "case": index,
        "name": built.names[0],
        "seed": seed,
        "targets": data["case"]["n_targets"],
        "optimum": data["case"]["optimum"],
        "tabular3d": learned["steps"] if learned["success"] else None,
        "greedy": _steps(run_episodes(built, make_policy("greedy"))[0]),
        "cover-then-tour": _steps(run_episodes(built, make_policy("cover-then-tour"))[0]),
        "frames": summary["steps"],
        "episodes": data["episode"],
        "train_s": round(data["train_seconds"], 1),
        "wall_s": round(wall, 1),
        "optimum_s": round(data["timing"]["optimum_s"], 1),
        "table_rows": data["table_size"]["rows"],
        "table_mb": round(data["table_size"]["bytes"] / 1e6, 1),
        "states": data["table_size"]["keys"],
        "checkpoint_mb": round(size / 1e6, 1),
        "fallbacks": policy.fallbacks,
    }
    for name, other in others.items():
        row[name] = _steps(run_episodes(built, policy_for_checkpoint(other, built.world))[0])
    return row


def _steps(result: dict) -> int | None:
    return result["steps"] if result["success"] else None


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cases", default="0,1,2,3,4,5,6", help="case indices of world3d/small, comma-separated")
    p.add_argument("--seeds", default="0", help="training seeds, comma-separated")
    p.add_argument("--config", default=str(ROOT / "configs" / "tabular3d_small.yaml"))
    p.add_argument("--checkpoint", action="append", default=[], metavar="NAME=PATH", help="another 3D policy")
    p.add_argument("--json", type=Path, default=ROOT / "docs" / "tabular3d_small.json")
    p.add_argument("overrides", nargs="*", metavar="key=value")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    others = dict(c.split("=", 1) for c in args.checkpoint)
    rows = []
    for index in (int(i) for i in args.cases.split(",")):
        for seed in (int(s) for s in args.seeds.split(",")):
            config = load_run_config(args.config, [*args.overrides, f"settings.case={index}", f"seed={seed}"])
            row = one_case(config, index, seed, others)
            rows.append(row)
            print(
                f"{row['name']:>22s} seed {seed}: tabular3d {row['tabular3d']}  optimum {row['optimum']}  greedy "
                f"{row['greedy']}  cover-then-tour {row['cover-then-tour']}"
                + "".join(f"  {n} {row[n]}" for n in others)
                + f"  ({row['frames']} frames, {row['train_s']} s, {row['table_rows']} rows)",
                flush=True,
            )
    solved = [r for r in rows if r["tabular3d"] is not None and r["optimum"]]
    out = {
        "config": str(Path(args.config).relative_to(ROOT)) if Path(args.config).is_relative_to(ROOT) else args.config,
        "overrides": args.overrides,
        "machine": f"{platform.machine()}, {torch.get_num_threads()} torch thread, shared 2-core CPU",
        "optimal": sum(r["tabular3d"] == r["optimum"] for r in rows),
        "runs": len(rows),
        "mean_ratio_to_optimal": sum(r["tabular3d"] / r["optimum"] for r in solved) / len(solved) if solved else None,
        "rows": rows,
    }
    args.json.write_text(json.dumps(out, indent=1) + "\n")
    print(f"{out['optimal']} of {out['runs']} runs optimal; wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
