"""The 3D step bound re-measured where it is stored beside episodes that need not be re-run.

Commit 0a0d05b corrected ``deepcov.sim3d.bound.step_bound`` (its program forced T >= the farthest
candidate's reach - 1 even when no far view was chosen, so it was not a proven lower bound). The policies'
steps do not depend on the bound, so the files that hold per-case steps are brought up to date from them and
the new per-case bounds, computed on the same cases as the benchmarks that wrote them
(``dqn3d_heldout.built_cases``, ``scoring3d.bounds``), each ratio exactly as its benchmark computes it:

- ``docs/dqn3d_planners.json`` (210 held-out meshes) and ``docs/dqn3d_planners_512.json`` (the first 2 of
  each family, 512 targets): the per-case ``bound`` list replaced (the earlier values kept as
  ``bound_before_0a0d05b``);
- ``docs/dqn3d.json`` and ``docs/dqn3d_512.json``: the planners' ``ratio_to_bound`` (mean over the cases
  solved of steps / bound, ``dqn3d_heldout.row``) and the bound's ``mean_steps``. The learners' rows hold no
  per-case steps, so their ``ratio_to_bound`` cannot be recomputed: it becomes null and the value measured
  with the earlier bound is kept as ``ratio_to_bound_before_0a0d05b``. One exception: seed 0 of
  ``docs/dqn3d.json`` is the shipped ``dqn3d``, whose per-case steps on the same 210 meshes
  ``docs/search3d_budget.json`` holds (its ``dqn3d`` row, no search); that seed's ratio and its per-family
  ones are recomputed from them, once they are checked to give every stored ratio with the earlier bounds,
  and kept as ``ratio_to_bound_seed_alone`` (its ``ratio_to_bound`` stays null like the other seeds', so that
  ``dqn3d_heldout.markdown`` does not show one seed as the mean over three);
- ``docs/search3d_budget.json``, ``_s1``, ``_s2``: every row's ``ratio_to_bound`` (bootstrap ``aggregate``
  over the cases solved of steps / bound, ``search3d_budget.row``) from its per-case ``steps``, and
  ``mean_bound``.

Before rewriting, every ratio is recomputed with the earlier bounds and checked against the stored one, so
the per-case data are known to be those the stored numbers came from.

    python benchmarks/bound_remeasure.py [--no-512]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))

from dqn3d_heldout import KEYS, built_cases, row  # noqa: E402  benchmarks/, beside this script

from deepcov.eval import scoring3d  # noqa: E402
from deepcov.experiments.stats import aggregate  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
BEFORE = "bound_before_0a0d05b"
RATIO_BEFORE = "ratio_to_bound_before_0a0d05b"
ALONE = "ratio_to_bound_seed_alone"
NOTE = (
    "bound re-measured by benchmarks/bound_remeasure.py after 0a0d05b (the earlier step bound was not a valid "
    "lower bound); learners' ratio_to_bound without per-case steps: null, the earlier value in " + RATIO_BEFORE
)


def new_bounds(planners_path: Path, per_family: int | None, points: int | None) -> dict:
    """The planners file with its per-case bounds re-measured (the earlier ones kept under BEFORE)."""
    data = json.loads(planners_path.read_text())
    _, built = built_cases("world3d/heldout", per_family, points)
    if built.names != data["cases"]:
        raise SystemExit(f"{planners_path}: its cases are not those of world3d/heldout {per_family} {points}")
    data.setdefault(BEFORE, [b["bound"] for b in data["bound"]])
    t0 = time.perf_counter()
    data["bound"] = scoring3d.bounds(built)
    print(f"{planners_path.name}: {len(built)} bounds in {time.perf_counter() - t0:.0f} s", flush=True)
    return data


def _close(a, b) -> bool:
    return (a is None and b is None) or (a is not None and b is not None and math.isclose(a, b, rel_tol=1e-9))


def _ratio(steps: list, bounds: list[int]):
    """dqn3d_heldout.row's ratio_to_bound from per-case steps (None where the episode failed)."""
    values = [s / b for s, b in zip(steps, bounds, strict=True) if s is not None and b]
    return sum(values) / len(values) if values else None


def rewrite_heldout(out_path: Path, planners: dict, seed_steps: dict[int, list] | None = None) -> None:
    """dqn3d_heldout.py's output: planners' ratios and the bound's mean anew, the learners' marked (or, for
    the seeds in ``seed_steps``, index -> per-case steps, recomputed)."""
    out = json.loads(out_path.read_text())
    everything = list(range(len(planners["cases"])))
    families = [name.split(":")[0] for name in planners["cases"]]
    bounds = [b["bound"] for b in planners["bound"]]
    old = {**planners, "bound": [{"bound": b} for b in planners[BEFORE]]}
    for name, stored in out["planners"].items():
        if name == "bound":
            stored["mean_steps"] = sum(b["bound"] for b in planners["bound"]) / len(everything)
            continue
        before = stored.get(RATIO_BEFORE, stored["ratio_to_bound"])
        if not _close(row(planners[name], old, everything)["ratio_to_bound"], before):
            raise SystemExit(f"{out_path}: {name}'s stored ratio is not its per-case steps over the earlier bounds")
        stored[RATIO_BEFORE] = before
        stored["ratio_to_bound"] = row(planners[name], planners, everything)["ratio_to_bound"]

    def mark(summary: dict) -> None:
        if RATIO_BEFORE not in summary:
            summary[RATIO_BEFORE] = summary["ratio_to_bound"]
        summary["ratio_to_bound"] = None

    def recompute(summary: dict, steps: list, pick: list[int]) -> None:
        before = summary.get(RATIO_BEFORE, summary["ratio_to_bound"])
        if not _close(_ratio([steps[i] for i in pick], [planners[BEFORE][i] for i in pick]), before):
            raise SystemExit(f"{out_path}: the per-case steps given do not give the stored ratio")
        summary[RATIO_BEFORE] = before
        summary["ratio_to_bound"] = None
        summary[ALONE] = _ratio([steps[i] for i in pick], [bounds[i] for i in pick])

    for group in out["groups"].values():
        for i, seed in enumerate(group["seeds"]):
            steps = (seed_steps or {}).get(i)
            if steps is None:
                mark(seed)
            else:
                recompute(seed, steps, everything)
            for name, family in seed["per_family"].items():
                if steps is None:
                    mark(family)
                else:
                    recompute(family, steps, [j for j in everything if families[j] == name])
        if RATIO_BEFORE not in group:
            group[RATIO_BEFORE] = group["ratio_to_bound"]
        group["ratio_to_bound"] = aggregate([s["ratio_to_bound"] for s in group["seeds"]])
        assert set(KEYS) <= set(group)
    for lofo in out["lofo"].values():
        mark(lofo)
    out["note"] = NOTE
    out_path.write_text(json.dumps(out, indent=1) + "\n")


def rewrite_search(path: Path, bounds: list[int], before: list[int]) -> None:
    """search3d_budget.py's output: every row's ratio to the bound from its per-case steps."""
    out = json.loads(path.read_text())
    if out["cases"] != "world3d/heldout" or out["n"] != len(bounds) or out["points"] is not None:
        raise SystemExit(f"{path}: not the 210 held-out meshes at their 128 targets")

    def ratio(steps: list, per_case: list[int]) -> dict:
        return aggregate([s / b for s, b in zip(steps, per_case, strict=True) if s is not None and b])

    for r in out["rows"]:
        stored = r.get(RATIO_BEFORE, r["ratio_to_bound"])
        if not _close(ratio(r["steps"], before)["mean"], stored["mean"]):
            raise SystemExit(f"{path}: {r['policy']}'s stored ratio is not its steps over the earlier bounds")
        r[RATIO_BEFORE] = stored
        r["ratio_to_bound"] = ratio(r["steps"], bounds)
    out.setdefault("mean_bound_before_0a0d05b", sum(before) / len(before))
    out["mean_bound"] = sum(bounds) / len(bounds)
    out["note"] = NOTE
    path.write_text(json.dumps(out, indent=1) + "\n")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--no-512", action="store_true", help="leave the 512-target files alone (their bounds: minutes)")
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args()
    torch.set_num_threads(args.threads)

    planners = new_bounds(DOCS / "dqn3d_planners.json", None, None)
    (DOCS / "dqn3d_planners.json").write_text(json.dumps(planners) + "\n")
    shipped = next(r for r in json.loads((DOCS / "search3d_budget.json").read_text())["rows"] if r["policy"] == "dqn3d")
    rewrite_heldout(DOCS / "dqn3d.json", planners, {0: shipped["steps"]})
    bounds = [b["bound"] for b in planners["bound"]]
    for name in ("search3d_budget.json", "search3d_budget_s1.json", "search3d_budget_s2.json"):
        rewrite_search(DOCS / name, bounds, planners[BEFORE])
    print(f"held-out mean bound {sum(planners[BEFORE]) / len(bounds):.2f} -> {sum(bounds) / len(bounds):.2f}")
    if not args.no_512:
        planners = new_bounds(DOCS / "dqn3d_planners_512.json", 2, 512)
        (DOCS / "dqn3d_planners_512.json").write_text(json.dumps(planners) + "\n")
        rewrite_heldout(DOCS / "dqn3d_512.json", planners)
        bounds = [b["bound"] for b in planners["bound"]]
        print(f"512 targets mean bound {sum(planners[BEFORE]) / len(bounds):.2f} -> {sum(bounds) / len(bounds):.2f}")


if __name__ == "__main__":
    main()
