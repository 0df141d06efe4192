"""Re-compute the numbers in README.md and docs/ on the code as it is.

    python benchmarks/readme_numbers.py [--only single,seeds,random,scenarios,compare,dqn,speed] [--runs DIR]

Each section runs the commands the README shows (``deepcov evaluate/compare/inspect/bench --json``,
``deepcov train``, ``benchmarks/tabular_speed.py``) and prints the table rows they give, in markdown:

- ``single`` (about 1 minute): the shipped ``checkpoints/tabular_single.pt`` from every free start of
  (8, 8, 2) against the oracle; a fresh ``configs/paper_single.yaml`` run's training curve (plateau,
  coverage time after episode 2000, the first 500 episodes) — README "The paper's learner" and
  docs/tabular.md "paper_single";
- ``seeds`` (about 2 minutes): seeds 1-4 of paper_single, the range of greedy mean steps;
- ``random`` (about 3 minutes): a fresh ``configs/paper_random.yaml`` run's last 20 000 episodes and the
  shipped ``checkpoints/tabular_random.pt`` on its 512-case validation set (docs/tabular.md "paper_random");
- ``scenarios`` (about 1 minute): the paper's Fig. 6 objects under ``tabular_random.pt`` from every free
  start, and the oracle's fewest steps (docs/tabular.md);
- ``compare`` (about 2 minutes): the two ``deepcov compare`` tables of the README;
- ``dqn`` (about 2 minutes): ``deepcov compare --cases heldout --dqn dqn ...`` on the shipped DQN (and any
  run checkpoints the README names that exist under the repository) beside the baselines;
- ``speed`` (about 10 minutes, needs a quiet machine): ``deepcov bench`` eager and compiled, and
  ``benchmarks/tabular_speed.py``;
- ``world3d`` (about 30 minutes on 2 cores): the 3D planners on the small cases beside the exact optimum and
  on the 210 held-out meshes beside the bound (README "Coverage in 3D"), and ``deepcov bench --world 3d``.

Default: single, random, scenarios, compare. Training runs go under ``--runs`` (default
``runs/readme_numbers``; existing ones are reused, so a second pass only evaluates).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SECTIONS = ("single", "seeds", "random", "scenarios", "compare", "dqn", "speed", "world3d")
DEFAULT = ("single", "random", "scenarios", "compare")
SCENARIOS = ((10.0, 10.0, 2.5), (5.0, 6.0, 1.4), (14.0, 15.0, 1.0))  # the paper's Fig. 6 objects
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}


def deepcov(*args: str, quiet: bool = True) -> str:
    """Run ``deepcov ARGS`` from the repository root; its stdout."""
    cmd = [sys.executable, "-m", "deepcov.cli", *args]
    print("$ deepcov " + " ".join(args), file=sys.stderr)
    out = subprocess.run(cmd, cwd=ROOT, env=ENV, capture_output=quiet, text=True, check=False)
    if out.returncode:
        raise SystemExit(f"deepcov {' '.join(args)} failed: {(out.stderr or '').strip().splitlines()[-1:]}")
    return out.stdout or ""


def script(path: str, *args: str) -> str:
    print(f"$ python {path} " + " ".join(args), file=sys.stderr)
    cmd = [sys.executable, str(ROOT / path), *args]
    return subprocess.run(cmd, cwd=ROOT, env=ENV, capture_output=True, text=True, check=True).stdout


def train(config: str, run_dir: Path, *overrides: str) -> Path:
    """A finished run of ``config`` in ``run_dir`` (trained unless it is there already)."""
    if not (run_dir / "checkpoint.pt").is_file():
        deepcov("train", config, "--run-dir", str(run_dir), *overrides)
    return run_dir


def evaluate(checkpoint: str, *where: str) -> dict:
    return json.loads(deepcov("evaluate", "--checkpoint", checkpoint, *where, "--json"))


def optimum(shape) -> list[int]:
    """The oracle's fewest steps from every free start cell of ``shape`` (``deepcov inspect --json``)."""
    a, b, c = (str(v) for v in shape)
    return [s for s in json.loads(deepcov("inspect", "--a", a, "--b", b, "--c", c, "--json"))["optimal_steps"] if s]


def curve(run_dir: Path) -> dict:
    """Training-curve facts of a tabular run from its ``episodes.npz``."""
    from deepcov.figures.training import plateau_episode

    e = np.load(run_dir / "episodes.npz")
    steps, success = e["steps"], e["success"]
    return dict(
        plateau=plateau_episode(steps),
        after_2000=float(steps[2000:].mean()),
        first_500=float(steps[:500].mean()),
        first_500_finished=float(success[:500].mean()),
        last_20000=float(steps[-20000:].mean()),
        last_20000_finished=float(success[-20000:].mean()),
        last_20000_discounted=float(e["discounted"][-20000:].mean()),
    )


def single(runs: Path) -> None:
    ev = evaluate("tabular_single", "--shape", "8", "8", "2", "--all-starts")
    s, best = ev["summary"], optimum((8, 8, 2))
    wins = sum(r["success"] for r in ev["results"])
    c = curve(train("configs/paper_single.yaml", runs / "paper_single"))
    print("\n## paper_single: (8, 8, 2), the shipped checkpoints/tabular_single.pt (seed 0)\n")
    print("| | deepcov |\n|---|---|")
    print(f"| greedy policy covers all 11 points from every free start cell | {wins} / {len(ev['results'])} |")
    print(f"| greedy mean steps over the free starts (successful episodes) | {s['mean_steps']:.2f} |")
    print(f"| coverage time during training after episode 2000 | {c['after_2000']:.2f} |")
    print(f"| plateau: 200-episode mean of the coverage time within 10 % of its final level | episode {c['plateau']} |")
    print(f"| first 500 episodes | mean {c['first_500']:.1f} steps, {100 * c['first_500_finished']:.0f} % finished |")
    print(f"| fewest-steps optimum (oracle) | {np.mean(best):.2f} (min {min(best)}, max {max(best)}) |")


def seeds(runs: Path) -> None:
    means = {}
    for seed in range(5):
        run = train(
            "configs/paper_single.yaml", runs / ("paper_single" if seed == 0 else f"seed_{seed}"), f"seed={seed}"
        )
        ev = evaluate(str(run / "checkpoint.pt"), "--shape", "8", "8", "2", "--all-starts")
        means[seed] = (ev["summary"]["mean_steps"], sum(r["success"] for r in ev["results"]), curve(run))
    steps = [m[0] for m in means.values()]
    print("\n## paper_single over seeds 0-4\n")
    print(
        "| seed | greedy mean steps | successes | plateau episode | coverage time after 2000 |\n|---|---|---|---|---|"
    )
    for seed, (mean, wins, c) in means.items():
        print(f"| {seed} | {mean:.2f} | {wins} | {c['plateau']} | {c['after_2000']:.2f} |")
    print(f"\ngreedy mean steps {min(steps):.2f}-{max(steps):.2f} over seeds 0-4, mean {np.mean(steps):.2f}")


def random(runs: Path) -> None:
    from deepcov.sim.cases import validation_set, write_cases
    from deepcov.sim.config import WorldConfig
    from deepcov.sim.world import World

    c = curve(train("configs/paper_random.yaml", runs / "paper_random"))
    held = validation_set(World(WorldConfig()), 512, 12345)  # the config's val_cases and val_seed
    with tempfile.TemporaryDirectory() as tmp:
        cases = Path(tmp) / "validation.json"
        write_cases(held, cases)
        s = evaluate("tabular_random", "--cases", str(cases))["summary"]
    print("\n## paper_random: 100 000 episodes, the shipped checkpoints/tabular_random.pt\n")
    print("| | deepcov |\n|---|---|")
    print(f"| discounted reward over the last 20 000 episodes | {c['last_20000_discounted']:.2f} per episode |")
    won = "" if s["mean_steps"] is None else f"; {s['mean_steps']:.2f} mean steps over the successful episodes"
    ratio = "" if s["ratio_to_optimal"] is None else f", {s['ratio_to_optimal']:.2f}x the optimum on those cases"
    rate = f"{100 * s['success_rate']:.1f} % success"
    print(f"| greedy policy on its 512 validation cases (val_seed 12345) | {rate}{won}{ratio} |")
    print(
        f"| training episodes, last 20 000 | mean {c['last_20000']:.1f} steps, "
        f"{100 * c['last_20000_finished']:.1f} % finished |"
    )


def scenarios(runs: Path) -> None:
    print("\n## The paper's Fig. 6 objects, from every free start\n")
    print("| object | tabular_random.pt: success, mean steps of successes | oracle fewest steps: mean (min-max) |")
    print("|---|---|---|")
    for shape in SCENARIOS:
        a, b, c = (f"{v:g}" for v in shape)
        ev = evaluate("tabular_random", "--shape", a, b, c, "--all-starts")
        wins = [r["steps"] for r in ev["results"] if r["success"]]
        n, best = len(ev["results"]), optimum(shape)
        won = f", {np.mean(wins):.1f}" if wins else ""
        print(
            f"| ({a}, {b}, {c}) | {len(wins)} / {n} ({100 * len(wins) / n:.1f} %){won} | "
            f"{np.mean(best):.2f} ({min(best)}-{max(best)}) |"
        )


def compare(runs: Path) -> None:
    for title, args in (
        ("held-out random objects", ["--cases", "heldout"]),
        ("(8, 8, 2) from every free start", ["--cases", "bell_8_8_2", "--tabular", "tabular_single"]),
    ):
        print(f"\n## deepcov compare {' '.join(args)} ({title})\n")
        print("\n".join(deepcov("compare", *args).splitlines()[1:-1]))


def dqn(runs: Path) -> None:
    named = ["runs/dqn_random_seed1", "runs/dqn_rich", "runs/dqn_rich2", "runs/dqn_plain", "runs/dqn_continuous"]
    extra = [f"{r}/checkpoint.pt" for r in named if (ROOT / r / "checkpoint.pt").is_file()]
    args = ["--cases", "heldout", "--dqn", "dqn", *extra]
    print(f"\n## The DQN on the 256 held-out cases (deepcov compare {' '.join(args)})\n")
    print("\n".join(deepcov("compare", *args).splitlines()[1:-1]))


def speed(runs: Path) -> None:
    print("\n## Speed (quiet machine needed)\n")
    for flags in ([], ["--compile"]):
        print(deepcov("bench", *flags))
    print(script("benchmarks/tabular_speed.py", "--cases", "single,single_batched,exact,random,random_sequential"))


def world3d(runs: Path) -> None:
    for title, args in (
        ("small cases, beside the exact optimum", ["--cases", "world3d/small", "--exact"]),
        ("210 held-out meshes, 30 per family", ["--cases", "world3d/heldout"]),
    ):
        print(f"\n## deepcov compare {' '.join(args)} ({title})\n")
        print("\n".join(deepcov("compare", *args).splitlines()[1:-1]))
    print("\n## deepcov bench --world 3d --threads 1\n")
    print(deepcov("bench", "--world", "3d", "--threads", "1"))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--only", default=",".join(DEFAULT), help=f"comma-separated, of {', '.join(SECTIONS)}")
    p.add_argument("--runs", type=Path, default=ROOT / "runs" / "readme_numbers", help="where training runs go")
    args = p.parse_args(argv)
    chosen = [s for s in args.only.split(",") if s]
    unknown = [s for s in chosen if s not in SECTIONS]
    if unknown or not chosen:
        p.error(f"--only: unknown section(s) {', '.join(unknown) or '(none)'} (known: {', '.join(SECTIONS)})")
    for name in chosen:
        globals()[name](args.runs.resolve())
    return 0


if __name__ == "__main__":
    sys.exit(main())
