"""Checkpoints of one method over training seeds on the same cases: each one's row, and the mean with its 95 % CI.

``deepcov stats CHECKPOINT ...``, for a method whose runs are not a ``deepcov sweep``: every checkpoint
runs one greedy episode per case in one comparison (``deepcov.experiments.compare.compare``: one world,
one oracle solve for all, each row exactly as ``deepcov compare`` gives it), then per metric the mean
over the checkpoints with its 95 % bootstrap interval and interquartile mean
(``deepcov.experiments.stats.aggregate``; a checkpoint with no successful episode has no ratio and is
left out of the ratio's mean). A checkpoint may be named twice (it then counts twice).
"""

from __future__ import annotations

import math

import torch

from deepcov.eval.scoring import evaluation_world
from deepcov.experiments import compare
from deepcov.experiments.stats import aggregate
from deepcov.learners import checkpoint_config
from deepcov.runs import shipped
from deepcov.runs.checkpoints import load_checkpoint
from deepcov.sim.cases import read_cases
from deepcov.util import seeding

METRICS = ("success_rate", "ratio_to_optimal", "mean_steps", "collisions")


def seed_stats(
    checkpoints: list[str],
    cases: str = "heldout",
    seed: int = seeding.HELDOUT,
    device: str | torch.device = "cpu",
    uncoverable: str = "refuse",
    progress: bool = True,
) -> dict:
    """``{"cases": n, "rows": [compare row per checkpoint, in the order given], "aggregate": {metric:
    {"mean", "iqm", "ci"}}}``.

    checkpoints: paths or shipped names; cases: a cases file or a shipped name (``resolve_cases``),
    checked against the checkpoints' common world (``compare.common_world``: ValueError when they
    were trained on different worlds); seed: the random policy's (compare runs the baselines too).
    """
    if not checkpoints:
        raise ValueError("name at least one checkpoint")
    learned = {}
    for i, path in enumerate(map(str, checkpoints)):  # rows name them as given
        data = load_checkpoint(shipped.resolve_checkpoint(path))
        learned[f"{data['learner']} {i + 1}"] = (data, checkpoint_config(data).world, path)  # the bar's label
    world_config = compare.common_world({label: w for label, (_, w, _) in learned.items()})
    checked = read_cases(shipped.resolve_cases(cases), evaluation_world(world_config, device), uncoverable)
    result = compare.compare(
        checked, learned, world_config, seed=seed, device=device, progress=progress, uncoverable=uncoverable
    )
    rows = [
        compare.row(data["learner"], result.episodes[label], result.optimum, path)
        for label, (data, _, path) in learned.items()
    ]
    return {
        "cases": len(checked),
        "rows": rows,
        "aggregate": {key: aggregate([r[key] for r in rows]) for key in METRICS},
    }


def format_stats(result: dict) -> str:
    """One line per checkpoint, then one per metric: mean [95 % CI] over the checkpoints."""

    def num(v, spec=".3f"):
        return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, spec)

    lines = [
        f"{r['checkpoint']}: success {num(r['success_rate'])}, ratio {num(r['ratio_to_optimal'])}, "
        f"mean steps {num(r['mean_steps'], '.2f')}, collisions {num(r['collisions'])}"
        for r in result["rows"]
    ]
    n = len(result["rows"])
    for key in METRICS:
        a = result["aggregate"][key]
        interval = "-" if a["mean"] is None else f"{a['mean']:.3f} [{a['ci'][0]:.3f}, {a['ci'][1]:.3f}]"
        lines.append(f"{key} over {n} checkpoints: {interval}")
    return "\n".join(lines)
