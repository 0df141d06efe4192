"""Training speed of the tabular learner: the shipped configs, end to end.

Each case runs ``deepcov train CONFIG --run-dir TMP [overrides]`` as a subprocess and reports
the wall time of the whole command (Python start-up, imports, the transition table, training,
evaluations, TensorBoard, checkpoints and figures), the training time the learner measured
(``train_seconds`` in the final checkpoint: the loop with its evaluations and logging), and
episodes and environment steps per second of that training time; ``loop_env_steps_per_s``
leaves out the transition table, the evaluations, TensorBoard and the checkpoints (the
checkpoint's ``timing``).

    .venv/bin/python benchmarks/tabular_speed.py [--cases single,random,...] [--device cpu|cuda] [--json]

Cases: ``single`` (configs/paper_single.yaml, sequential, the paper's semantics), ``single_batched``
(the same, 64 environments), ``exact`` (configs/experiments/paper_single_exact.yaml), ``random``
(configs/paper_random.yaml, 100 000 episodes batched), ``random_sequential`` (random objects,
one environment stepping the World, 300 episodes: what sequential mode costs without a table).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from deepcov.runs.checkpoints import load_checkpoint

ROOT = Path(__file__).resolve().parents[1]
CASES = {
    "single": ("configs/paper_single.yaml", []),
    "single_batched": ("configs/paper_single.yaml", ["settings.mode=batched", "settings.n_envs=64"]),
    "exact": ("configs/experiments/paper_single_exact.yaml", []),
    "random": ("configs/paper_random.yaml", []),
    "random_sequential": (
        "configs/paper_random.yaml",
        [
            "settings.mode=sequential",
            "settings.episodes=300",
            "settings.val_every=0",
            "settings.checkpoint_every=1000",
        ],
    ),
}


def run_case(name: str, device: str) -> dict:
    config, overrides = CASES[name]
    deepcov = Path(sys.executable).with_name("deepcov")
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = Path(tmp) / "run"
        cmd = [str(deepcov), "train", config, "--run-dir", str(run_dir), "--device", device, *overrides]
        start = time.perf_counter()
        subprocess.run(cmd, cwd=ROOT, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        wall = time.perf_counter() - start
        final = load_checkpoint(run_dir / "checkpoint.pt")
        size = (run_dir / "checkpoint.pt").stat().st_size
    seconds, timing = final["train_seconds"], final["timing"]
    loop = seconds - timing["table_s"] - timing["eval_s"] - timing["log_s"] - timing["checkpoint_s"]
    return {
        "case": name,
        "command": " ".join(["deepcov", "train", config, "--run-dir", "DIR", "--device", device, *overrides]),
        "wall_s": round(wall, 2),
        "train_s": round(seconds, 2),
        "episodes": final["episode"],
        "env_steps": final["env_steps"],
        "episodes_per_s": round(final["episode"] / seconds, 1),
        "env_steps_per_s": round(final["env_steps"] / seconds),
        "table_s": round(timing["table_s"], 2),
        "eval_s": round(timing["eval_s"], 2),
        "log_s": round(timing["log_s"] + timing["checkpoint_s"], 2),
        "loop_env_steps_per_s": round(final["env_steps"] / max(loop, 1e-9)),
        "checkpoint_bytes": size,
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default="single,random", help=f"comma-separated, from {','.join(CASES)}")
    parser.add_argument("--device", default="cpu", choices=["cpu", "cuda"])
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    names = [n for n in args.cases.split(",") if n]
    unknown = [n for n in names if n not in CASES]
    if unknown:
        parser.error(f"unknown cases {unknown}")
    rows = [run_case(n, args.device) for n in names]
    if args.json:
        print(json.dumps({"device": args.device, "results": rows}, indent=1))
    else:
        print(
            f"{'case':18s} {'wall s':>7s} {'train s':>7s} {'table s':>7s} {'eval s':>7s} {'log s':>6s} "
            f"{'episodes':>8s} {'env steps':>9s} {'ep/s':>7s} {'steps/s':>8s} {'loop steps/s':>12s} {'ckpt kB':>7s}"
        )
        for r in rows:
            print(
                f"{r['case']:18s} {r['wall_s']:7.1f} {r['train_s']:7.1f} {r['table_s']:7.1f} {r['eval_s']:7.1f} "
                f"{r['log_s']:6.1f} {r['episodes']:8d} {r['env_steps']:9d} {r['episodes_per_s']:7.0f} "
                f"{r['env_steps_per_s']:8d} {r['loop_env_steps_per_s']:12d} {r['checkpoint_bytes'] / 1e3:7.0f}"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
