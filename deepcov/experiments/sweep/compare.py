"""A sweep's checkpoints on the same cases, aggregated per group (``deepcov compare --sweep DIR``).

Every finished trial of the sweep's summary.json runs one greedy episode per case (as every
learner does in ``deepcov.experiments.compare``) and gets that module's row; the trials of one group (grid
point) are then aggregated over their seeds:

- ``success_rate``, ``mean_ratio_to_optimal``: the mean over the group's trials of each trial's
  value, with ``*_ci``, the 95 % bootstrap interval of that mean (``deepcov.experiments.stats``); a trial
  with no successful episode has no ratio and is left out of the ratio's mean;
- ``collisions``: the mean over the group's trials of each trial's collisions per episode;
- ``n``: the trials evaluated. Failed trials have no checkpoint and are reported, not evaluated.

Each checkpoint is evaluated in its own world (objects aside), so a grid over world settings
compares too; the oracle's optimum is computed once per distinct world.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import torch
from tqdm import tqdm

from deepcov.eval.scoring import evaluation_world, reference_world, run_episodes
from deepcov.experiments.compare import row
from deepcov.experiments.stats import aggregate
from deepcov.experiments.sweep.plan import group_label, read_summary
from deepcov.learners import checkpoint_config, policy_for_checkpoint
from deepcov.runs.checkpoints import load_checkpoint
from deepcov.sim.cases import Cases, check_cases
from deepcov.sim.oracle import case_optimal_steps

ROW_KEYS = (
    "learner",
    "group",
    "n",
    "success_rate",
    "success_rate_ci",
    "mean_ratio_to_optimal",
    "mean_ratio_to_optimal_ci",
    "collisions",
)


def first_world(sweep_dir: str | Path):
    """The world (random objects) of the sweep's first finished trial: where ``--shapes`` draws cases."""
    from deepcov.experiments.sweep.plan import SweepError

    for trial in read_summary(sweep_dir)["trials"]:
        if trial.get("checkpoint"):
            data = load_checkpoint(Path(sweep_dir) / trial["checkpoint"])
            return checkpoint_config(data).world.model_copy(update={"shapes": None})
    raise SweepError(f"{sweep_dir}: no trial of the sweep has finished")


def compare_sweep(
    sweep_dir: str | Path,
    cases: Cases,
    device: str | torch.device = "cpu",
    progress: bool = True,
) -> tuple[list[dict], list[dict]]:
    """(rows, failed): one row per group of the sweep (``ROW_KEYS``, in the summary's order) and the
    summary's failed trials (``{"name", "error"}``). Raises SweepError / CheckpointError / ValueError
    (one line) for a bad directory, checkpoint or case."""
    sweep_dir = Path(sweep_dir)
    summary = read_summary(sweep_dir)
    finished = [t for t in summary["trials"] if t.get("checkpoint")]
    failed = [
        {"name": t["name"], "error": t.get("error", "no checkpoint")}
        for t in summary["trials"]
        if not t.get("checkpoint")
    ]
    worlds, checked, optima, per_trial = {}, {}, {}, {}
    for trial in tqdm(finished, desc="compare", unit="trial", disable=not progress, leave=False):
        data = load_checkpoint(sweep_dir / trial["checkpoint"])
        world_config = checkpoint_config(data).world.model_copy(update={"shapes": None})
        key = world_config.model_dump_json()
        if key not in worlds:
            worlds[key] = evaluation_world(world_config, device)
            checked[key] = check_cases(worlds[key], cases.objects, cases.start_cells)  # each trial world's own check
            optima[key] = case_optimal_steps(reference_world(worlds[key]), cases.objects, cases.start_cells).cpu()
        world = worlds[key]
        with torch.no_grad():
            episodes = run_episodes(world, policy_for_checkpoint(data, world), checked[key])
        per_trial[trial["name"]] = row(data["learner"], episodes, optima[key], trial["checkpoint"])
    rows = []
    for group in summary["groups"]:
        same = json.dumps(group["overrides"], sort_keys=True)
        runs = [per_trial[t["name"]] for t in finished if json.dumps(t["overrides"], sort_keys=True) == same]
        success = aggregate([r["success_rate"] for r in runs])
        ratio = aggregate([r["ratio_to_optimal"] for r in runs])
        rows.append(
            {
                "learner": runs[0]["learner"] if runs else None,
                "group": group["overrides"],
                "n": len(runs),
                "success_rate": success["mean"],
                "success_rate_ci": success["ci"],
                "mean_ratio_to_optimal": ratio["mean"],
                "mean_ratio_to_optimal_ci": ratio["ci"],
                "collisions": aggregate([r["collisions"] for r in runs])["mean"],
            }
        )
    return rows, failed


def format_table(rows: list[dict], failed: list[dict]) -> str:
    """The groups as a Markdown table, then one line per failed trial."""

    def interval(mean, ci, fmt=".3f"):
        if mean is None or (isinstance(mean, float) and math.isnan(mean)):
            return "-"
        return f"{mean:{fmt}} [{ci[0]:{fmt}}, {ci[1]:{fmt}}]"

    lines = [
        "| group | learner | n | success rate [95 % CI] | ratio to optimal [95 % CI] | collisions per episode |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for r in rows:
        collisions = "-" if r["collisions"] is None else f"{r['collisions']:.3f}"
        lines.append(
            f"| {group_label(r['group'])} | {r['learner'] or '-'} | {r['n']} | "
            f"{interval(r['success_rate'], r['success_rate_ci'])} | "
            f"{interval(r['mean_ratio_to_optimal'], r['mean_ratio_to_optimal_ci'])} | {collisions} |"
        )
    lines += [f"trial {f['name']} failed: {f['error']}" for f in failed]
    return "\n".join(lines)
