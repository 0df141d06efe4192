"""Re-make the shipped checkpoints from their configs.

    python benchmarks/make_checkpoints.py [--only tabular_single,tabular_random,dqn] [--runs DIR] [--dry-run]

Each checkpoint is the final ``checkpoint.pt`` of one ``deepcov train CONFIG --run-dir DIR`` (the
commands the README shows), copied into the shipped ``deepcov/checkpoints/`` atomically (``--out``):

- ``tabular_single.pt``: ``configs/paper_single.yaml`` (about 10-30 s on 2 CPU cores). Training is
  seeded and runs on tabulated dynamics, so the table comes out bit for bit the same on the same code
  (``tests/learners/test_reproduce_checkpoints.py`` checks it);
- ``tabular_random.pt``: ``configs/paper_random.yaml`` (about 30-90 s);
- ``dqn.pt``: ``configs/dqn_fast_expert.yaml`` (the fast configuration with the oracle as a demonstrator, on
  both cores; 30 minutes: its ``time_limit_s``; not bit-reproducible, as the frames reached in the time limit
  depend on the machine). Not re-made unless named in ``--only``;
- ``dqn_first.pt``: ``configs/dqn_random.yaml`` (the first configuration, rewards only, 30 minutes on one core;
  the earlier ``dqn.pt``, kept for the comparisons that name it). Only when named;
- ``dqn_plain.pt``, ``dqn_points.pt``: ``configs/dqn_plain_expert.yaml``, ``configs/dqn_points_expert.yaml`` (the
  plain and points observations with the oracle as a demonstrator; a frame budget of 2.72 M each, repeatable
  on one CPU, 30-95 minutes on one core depending on the machine; docs/dqn.md). Only when
  named in ``--only``;
- ``dqn_objects.pt``: ``configs/dqn_objects.yaml`` (the ten shape families, 30 minutes). Only when named;
- ``dqn3d.pt``: ``configs/dqn3d.yaml`` (the 3D DQN, greedy next-best-view as its demonstrator, 25 minutes on one
  core, the meshes' tracing included; docs/world3d.md §12). Only when named;
- ``tabular3d_small.pt``: ``configs/tabular3d_small.yaml`` (the 3D tabular reference on one small 3D case,
  about 40 s on one core). Only when named;
- ``team2.pt``: ``configs/team2.yaml`` (two cameras, VDN, started from the shipped ``dqn.pt``, the joint optimum as
  demonstrator; 30 minutes on one core, docs/team.md §6). Only when named;
- ``teams.pt``: ``configs/teams.yaml`` (one network for teams of every size: the nearest teammates' encoding, the
  split demonstrator on teams of 2, 3 and 4, VDN on teams of 3; 20 minutes on one core, docs/team.md §6, "One
  network for every K"). Trained with ``seed=1`` (``SEEDS``: the best of the three seeds measured). Only when
  named;
- ``td3.pt``: ``configs/td3.yaml`` (TD3 with the anchored actor in the continuous-action world, the lattice oracle as
  demonstrator, 10 minutes on one thread; docs/continuous.md). Only when named.

Run directories go under ``--runs`` (default ``runs/make_checkpoints``); an existing one is replaced.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CHECKPOINTS = {  # shipped file -> its config
    "tabular_single": "configs/paper_single.yaml",
    "tabular_random": "configs/paper_random.yaml",
    "dqn": "configs/dqn_fast_expert.yaml",
    "dqn_first": "configs/dqn_random.yaml",
    "dqn_plain": "configs/dqn_plain_expert.yaml",
    "dqn_points": "configs/dqn_points_expert.yaml",
    "dqn_objects": "configs/dqn_objects.yaml",
    "dqn3d": "configs/dqn3d.yaml",
    "tabular3d_small": "configs/tabular3d_small.yaml",
    "team2": "configs/team2.yaml",
    "teams": "configs/teams.yaml",
    "td3": "configs/td3.yaml",
}
# Parts of a final checkpoint only training needs, left out of the shipped copy (the wheel stays small): td3's
# optimizer, last weights and its loss module's copies of the actor and the target networks (the best-validated
# actor, the two critics, which notebook 06 reads, and the config stay).
TRAINING_ONLY = {"td3": ("optimizer", "model_last")}
KEPT_LOSS_PARTS = {"td3": "qvalue_network_params."}
SEEDS = {"teams": 1}  # the shipped one is this training seed's run (the best of three, docs/team.md), not seed 0
DEFAULT = ("tabular_single", "tabular_random")  # the DQNs take up to 30 minutes each: only when asked for


def command(name: str, run_dir: Path) -> list[str]:
    seed = [f"seed={SEEDS[name]}"] if name in SEEDS else []
    return [sys.executable, "-m", "deepcov.cli", "train", CHECKPOINTS[name], "--run-dir", str(run_dir), *seed]


def make(name: str, runs: Path, out_dir: Path, dry_run: bool = False) -> Path:
    """Train ``name``'s config into ``runs/name`` and copy its final checkpoint to ``out_dir/name.pt``."""
    run_dir = runs / name
    target = out_dir / f"{name}.pt"
    cmd = command(name, run_dir)
    print(
        " ".join(["deepcov", *cmd[3:]]), f"  # -> {target.relative_to(ROOT) if target.is_relative_to(ROOT) else target}"
    )
    if dry_run:
        return target
    if run_dir.exists():
        shutil.rmtree(run_dir)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    subprocess.run(cmd, cwd=ROOT, env=env, check=True)
    ship(name, run_dir / "checkpoint.pt", target)
    return target


def ship(name: str, final: Path, target: Path) -> None:
    """Copy the run's final checkpoint to ``target`` atomically, without ``name``'s training-only parts."""
    tmp = target.with_suffix(".pt.tmp")
    if name in TRAINING_ONLY:
        import torch

        data = torch.load(final, map_location="cpu", weights_only=False)
        data = {k: v for k, v in data.items() if k not in TRAINING_ONLY[name]}
        data["loss"] = {k: v for k, v in data["loss"].items() if k.startswith(KEPT_LOSS_PARTS[name])}
        torch.save(data, tmp)
    else:
        shutil.copyfile(final, tmp)
    os.replace(tmp, target)  # atomic: a reader never sees half a checkpoint


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--only", default=",".join(DEFAULT), help=f"comma-separated, of {', '.join(CHECKPOINTS)}")
    p.add_argument("--runs", type=Path, default=ROOT / "runs" / "make_checkpoints", help="where the runs go")
    p.add_argument(
        "--out", type=Path, default=ROOT / "deepcov" / "checkpoints", help="where the checkpoints go (the shipped ones)"
    )
    p.add_argument("--dry-run", action="store_true", help="print the commands only")
    args = p.parse_args(argv)
    names = [n for n in args.only.split(",") if n]
    unknown = [n for n in names if n not in CHECKPOINTS]
    if unknown or not names:
        p.error(
            f"--only: unknown checkpoint(s) {', '.join(unknown) or '(none given)'} (known: {', '.join(CHECKPOINTS)})"
        )
    for name in names:
        make(name, args.runs.resolve(), args.out.resolve(), args.dry_run)
    return 0


if __name__ == "__main__":
    sys.exit(main())
