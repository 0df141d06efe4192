"""Continuous control in 3D against the lattice: td3_3d / sac_3d checkpoints on held-out 3D meshes, beside the
lattice policies (docs/continuous3d.md §8).

Every case of ``deepcov/cases/world3d/heldout.json`` (``--cases N``: the first N) is played once from its own
start: the lattice policies (greedy next-best-view, cover-then-tour, the shipped ``dqn3d``) in the lattice world
(``World3D``), every checkpoint of a ``--group NAME=CKPT,CKPT,...`` deterministically in the continuous-action
world (``ContinuousWorld3D``, the same scenes and starts). Rows: success rate, mean steps of the successful
episodes, the mean over them of steps / cover-then-tour's, / greedy's and / the set-cover step bound's (world3d.md
§8) on the same case, collisions per episode, seconds a case (the policy's decisions and the world's steps). A
group of several seeds gives each metric's mean over them with its 95 % bootstrap interval
(``deepcov.experiments.stats.aggregate``), and the runs' frames and wall time from their checkpoints. The lattice
rows and the bounds are computed once and kept in ``--references`` (JSON). ``--replay``: greedy's and
cover-then-tour's lattice actions, chosen in the lattice world, are stepped in lockstep in the continuous world too;
the cases where any step's pose, coverage, reward or flags differ are counted (continuous3d.md §4).

    python benchmarks/continuous3d_heldout.py --group td3_3d=runs/td3_3d/checkpoint.pt [--cases 210] \
        [--references docs/continuous3d_references.json] [--out docs/continuous3d.json]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch

from deepcov.eval.scoring3d import bounds, make_policy, run_episodes
from deepcov.experiments.stats import aggregate, mean_or_none
from deepcov.learners import policy_for_checkpoint
from deepcov.runs import shipped
from deepcov.runs.checkpoints import load_checkpoint
from deepcov.sim3d.cases import build_cases, read_cases
from deepcov.util import jsonio
from deepcov.worlds.space import continuous_cases

LATTICE = ("greedy", "cover-then-tour", "dqn3d")
METRICS = ("success_rate", "mean_steps", "ratio_ctt", "ratio_greedy", "ratio_bound", "collisions", "s_per_case")


def played(built, policy) -> dict:
    """Per case steps (-1: not covered), collisions, and the seconds a case of the whole play."""
    t0 = time.perf_counter()
    results = run_episodes(built, policy)
    return {
        "steps": [r["steps"] if r["success"] else -1 for r in results],
        "collisions": [r["collisions"] for r in results],
        "s_per_case": (time.perf_counter() - t0) / len(results),
    }


def references(built, path: Path | None) -> dict:
    """The lattice policies' plays and the bounds, from ``path`` when it holds them for these cases."""
    out = json.loads(path.read_text()) if path is not None and path.exists() else {}
    if out.get("cases") != built.names:
        out = {"cases": built.names}
    for name in LATTICE:
        if name not in out:
            if name == "dqn3d":
                policy = policy_for_checkpoint(load_checkpoint(shipped.resolve_checkpoint(name)), built.world)
            else:
                policy = make_policy(name)
            out[name] = played(built, policy)
    if "bound" not in out:
        t0 = time.perf_counter()
        out["bound"] = [b["bound"] for b in bounds(built)]
        out["bound_s_per_case"] = (time.perf_counter() - t0) / len(built)
    if path is not None:
        path.write_text(jsonio.dumps(out) + "\n")
    return out


def replay_mismatches(built, continuous, policy) -> int:
    """The cases where stepping the lattice policy's actions in the continuous world differs from the lattice
    world at some step (pose, coverage, steps, reward, termination, truncation, collision)."""
    lattice, ours = built.start, continuous.start
    live = torch.ones(len(built), dtype=torch.bool)
    differs = torch.zeros(len(built), dtype=torch.bool)
    for _ in range(built.world.config.max_steps):
        action = policy(built.world, lattice)
        theirs, mine = built.world.step(lattice, action), continuous.world.step(ours, action)
        for f in ("cell", "pan", "tilt", "zoom", "steps"):
            differs |= live & (getattr(theirs.state, f) != getattr(mine.state, f))
        differs |= live & (theirs.state.covered != mine.state.covered).any(-1)
        for f in ("reward", "terminated", "truncated", "collided"):
            differs |= live & (getattr(theirs, f) != getattr(mine, f))
        live &= ~theirs.done
        lattice, ours = theirs.state, mine.state
        if not bool(live.any()):
            break
    return int(differs.sum())


def row(play: dict, refs: dict) -> dict:
    steps = play["steps"]
    won = [i for i, s in enumerate(steps) if s > 0]

    def ratio(ref: list[int]) -> float | None:
        return mean_or_none([steps[i] / ref[i] for i in won if ref[i] > 0])

    return {
        "success_rate": len(won) / len(steps),
        "mean_steps": mean_or_none([steps[i] for i in won]),
        "ratio_ctt": ratio(refs["cover-then-tour"]["steps"]),
        "ratio_greedy": ratio(refs["greedy"]["steps"]),
        "ratio_bound": ratio(refs["bound"]),
        "collisions": sum(play["collisions"]) / len(steps),
        "s_per_case": play["s_per_case"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--group", action="append", default=[], help="NAME=CKPT[,CKPT...]: seeds of one method")
    parser.add_argument("--cases", type=int, default=None, help="the first N held-out cases (default: all)")
    parser.add_argument("--references", type=Path, default=None, help="JSON holding the lattice rows and bounds")
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--replay", action="store_true", help="replay the planners' actions in the continuous world")
    args = parser.parse_args()
    torch.set_num_threads(1)
    config, cases = read_cases(shipped.resolve_cases("world3d/heldout"))
    built = build_cases(cases[: args.cases], config, "score", cache=True)
    refs = references(built, args.references)
    rows = {name: row(refs[name], refs) for name in LATTICE}
    rows["bound"] = {"mean_steps": mean_or_none(refs["bound"]), "s_per_case": refs["bound_s_per_case"]}
    continuous = continuous_cases(built)
    for group in args.group:
        name, paths = group.split("=", 1)
        seeds = []
        for path in paths.split(","):
            data = load_checkpoint(path)
            policy = policy_for_checkpoint(data, continuous.world)
            seeds.append(dict(row(played(continuous, policy), refs), frames=data["frames"], wall_s=data.get("wall_s")))
            seeds[-1]["checkpoint"] = path
        rows[name] = {k: aggregate([s[k] for s in seeds]) for k in (*METRICS, "frames", "wall_s")}
        rows[name]["seeds"] = seeds
    out = {"cases": len(built), "rows": rows}
    if args.replay:
        t0 = time.perf_counter()
        out["replay_mismatches"] = {p: replay_mismatches(built, continuous, make_policy(p)) for p in LATTICE[:2]}
        out["replay_s"] = time.perf_counter() - t0
    text = jsonio.dumps(out)
    if args.out is not None:
        args.out.write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
