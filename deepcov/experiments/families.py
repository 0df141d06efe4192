"""Checkpoints on the held-out cases of every shape family (``deepcov families``), against the oracle.

For each family the shipped cases file ``deepcov/cases/families/<family>.json`` (100 cases, drawn by
``deepcov cases --families``) is checked and the oracle solved once; every checkpoint's greedy policy
runs one episode per case in its own world (random-object mode, its mix of families kept, the cases'
objects given at reset: ``deepcov.experiments.heldout``). Each cell is ``compare.row``: success rate,
mean steps of the successful episodes and their mean ratio to the oracle's fewest steps on the same
case (``deepcov compare``'s definitions, docs/metrics.md). The checkpoints must share one world
(objects aside, ``compare.common_world``), so the oracle's column is theirs.
"""

from __future__ import annotations

import torch
from tqdm import tqdm

from deepcov.experiments import compare
from deepcov.experiments.heldout import HeldOut
from deepcov.learners import checkpoint_config
from deepcov.runs import shipped
from deepcov.runs.checkpoints import load_checkpoint
from deepcov.sim.objects import FAMILIES


def check_families(names: list[str] | None) -> list[str]:
    """The families asked for (all of ``FAMILIES`` for None or ``["all"]``); ValueError naming an unknown one."""
    if not names or list(names) == ["all"]:
        return list(FAMILIES)
    unknown = [n for n in names if n not in FAMILIES]
    if unknown:
        raise ValueError(f"unknown family {unknown[0]!r} (known: {', '.join(FAMILIES)}, or all)")
    return list(dict.fromkeys(names))


def family_table(
    checkpoints: list[str],
    families: list[str] | None = None,
    limit: int | None = None,
    device: str | torch.device = "cpu",
    uncoverable: str = "refuse",
    progress: bool = True,
) -> dict:
    """``{"checkpoints": [as given, ...], "families": [{"family", "cases", "optimal_mean_steps", "rows":
    [compare row per checkpoint, in the order given]}, ...]}``.

    checkpoints: paths or shipped names; families: names (default all, ``FAMILIES`` order); limit:
    only the first N cases of each file."""
    names = check_families(families)
    if not checkpoints:
        raise ValueError("name at least one checkpoint")
    loaded = [(str(c), load_checkpoint(shipped.resolve_checkpoint(c))) for c in checkpoints]  # rows name them as given
    world = compare.common_world({path: checkpoint_config(data).world for path, data in loaded})
    out = []
    bar = tqdm(total=len(names) * len(loaded), desc="families", unit="checkpoint", disable=not progress, leave=False)
    for name in names:
        bar.set_postfix_str(name)
        heldout = HeldOut.read(shipped.resolve_cases(f"families/{name}"), device, uncoverable, limit)
        rows = []
        for path, data in loaded:
            rows.append(heldout.score(data, path))
            bar.update()
        out.append(
            {"family": name, "cases": len(heldout), "optimal_mean_steps": heldout.mean_optimum(world), "rows": rows}
        )
    bar.close()
    return {"checkpoints": [str(c) for c in checkpoints], "families": out}


def format_family_table(result: dict) -> str:
    """A markdown table: one row per family, a column group (success, mean steps, ratio) per checkpoint
    (headed by the checkpoint as named)."""

    def num(value, spec=".2f"):
        return "-" if value is None else format(value, spec)

    paths = result["checkpoints"]
    lines = [
        "| family | cases | optimum |" + "".join(f" {p}: success | steps | / optimum |" for p in paths),
        "|---|---:|---:|" + "---:|---:|---:|" * len(paths),
    ]
    for f in result["families"]:
        cols = [f["family"], str(f["cases"]), num(f["optimal_mean_steps"])]
        for r in f["rows"]:
            cols += [num(r["success_rate"], ".3f"), num(r["mean_steps"]), num(r["ratio_to_optimal"], ".3f")]
        lines.append("| " + " | ".join(cols) + " |")
    return "\n".join(lines)
