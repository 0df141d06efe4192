"""Multi-seed sweeps: the plan of trials, and the summary of their results (no Ray here).

A sweep is a base config, a grid of overrides (``KEY=V1,V2,...``, dotted keys as in
``deepcov train``) and a number of seeds. Every (grid point x seed) is one trial: the base
config with the point's overrides and ``seed = config seed + i`` for i in 0..seeds-1. Every
grid point gets the same seeds, so groups are compared on paired seeds; the seeds within a
group are distinct. Every trial's config is loaded and validated before anything runs.

A sweep directory holds ``sweep.json`` (the plan), ``trials/<name>/`` (each trial's run
directory, as ``deepcov train`` writes it), ``tune/`` (Ray Tune's experiment state, for
``--resume``) and ``summary.json`` (``build_summary``), rewritten after every trial that
ends, so an interrupted sweep keeps every finished trial.

The running of trials is ``deepcov.experiments.sweep.tune``; the statistics are ``deepcov.experiments.stats``.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from deepcov.learners import load_run_config
from deepcov.runs.config import RunConfig
from deepcov.util import files
from deepcov.util.settings import ConfigError

PLAN_FILE = "sweep.json"
SUMMARY_FILE = "summary.json"
TRIALS_DIR = "trials"
TUNE_DIR = "tune"
METRICS = ("success_rate", "ratio_to_optimal")  # the aggregated validation metrics
VALIDATION_KEYS = ("success_rate", "mean_steps", "ratio_to_optimal")


class SweepError(ValueError):
    """A sweep that cannot start or continue (one-line message)."""


@dataclass(frozen=True)
class Trial:
    """One training run of a sweep: the base config with ``overrides`` and ``seed``."""

    name: str
    seed: int
    overrides: dict[str, Any]
    config: RunConfig

    @property
    def run_dir(self) -> str:
        """The run directory, relative to the sweep directory."""
        return f"{TRIALS_DIR}/{self.name}"

    def spec(self) -> dict:
        """Plain data that a Ray worker rebuilds the trial from (no file of the driver needed)."""
        return {
            "name": self.name,
            "seed": self.seed,
            "overrides": self.overrides,
            "run_dir": self.run_dir,
            "config": self.config.model_dump(mode="json"),
        }


MAX_TRIALS = 10_000  # trials of one sweep: each is planned (its config validated) before any runs


def parse_grid(texts: list[str]) -> dict[str, list]:
    """``["KEY=V1,V2", ...]`` -> ``{KEY: [V1, V2]}``; values are YAML, so ``[[8,8,2]],[[10,10,2.5]]`` is two lists."""
    grid: dict[str, list] = {}
    for text in texts:
        key, sep, values = text.partition("=")
        if not sep or not key or not values:
            raise SweepError(f"--grid {text!r} is not KEY=V1,V2,...")
        if key == "seed":
            raise SweepError("--grid seed=...: the seeds come from --seeds")
        if key in grid:
            raise SweepError(f"--grid {key} is given twice")
        try:
            parsed = yaml.safe_load(f"[{values}]")
        except yaml.YAMLError:
            raise SweepError(f"--grid {text!r}: the values are not a comma-separated YAML list") from None
        if not parsed:
            raise SweepError(f"--grid {text!r} has no values")
        if len({json.dumps(v, sort_keys=True) for v in parsed}) < len(parsed):
            raise SweepError(f"--grid {text!r} repeats a value")
        grid[key] = parsed
    return grid


def _override_text(key: str, value: Any) -> str:
    return f"{key}={json.dumps(value, separators=(',', ':'))}"


def trial_name(index: int, overrides: dict[str, Any], seed: int) -> str:
    """``003_settings.alpha=0.1_seed2``: the index keeps names unique, the rest says what the trial is."""
    parts = [_override_text(k, v) for k, v in overrides.items()] + [f"seed{seed}"]
    return re.sub(r"[^A-Za-z0-9._=,+-]", "", f"{index:03d}_" + "_".join(parts))[:120]


def plan(config_path: str | Path, grid: dict[str, list], seeds: int) -> list[Trial]:
    """Every (grid point x seed) trial, each config validated; SweepError (one line) on the first bad one."""
    if seeds < 1:
        raise SweepError(f"--seeds {seeds}: need at least one seed")
    n = seeds * math.prod(len(v) for v in grid.values())
    if n > MAX_TRIALS:
        raise SweepError(f"--seeds and --grid make {n} trials; a sweep runs at most {MAX_TRIALS}")
    base = load_run_config(config_path)  # a bad file fails here, before any grid point
    keys = list(grid)
    trials = []
    for values in itertools.product(*(grid[k] for k in keys)):
        overrides = dict(zip(keys, values, strict=True))
        texts = [_override_text(k, v) for k, v in overrides.items()]
        for i in range(seeds):
            seed = base.seed + i
            try:
                config = load_run_config(config_path, [*texts, f"seed={seed}"])
            except ConfigError as err:
                raise SweepError(f"--grid {' '.join(texts)}: {err}") from None
            trials.append(Trial(trial_name(len(trials), overrides, seed), seed, overrides, config))
    return trials


def plan_record(config_path: str | Path, trials: list[Trial], storage: str | None = None) -> dict:
    """What ``sweep.json`` stores: the config file, every trial's resolved config and the ``--storage`` URI."""
    return {"config": str(config_path), "storage": storage, "trials": [t.spec() for t in trials]}


def check_same_plan(stored: dict, trials: list[Trial], sweep_dir: Path) -> None:
    """--resume must continue the same trials: SweepError when the plan differs from the stored one."""
    now = [t.spec() for t in trials]
    if stored.get("trials") != now:
        raise SweepError(f"--resume: {sweep_dir} was started with another config, grid or number of seeds")


def ray_environment() -> None:
    """Settings Ray reads from the environment when it is first imported (call before ``import ray``).

    Tune's newer console output ignores verbose=0 and prints to stdout, which ``--json`` keeps for the
    summary (the sweep's own progress bar replaces it). The authentication mode is not guessed here: a
    driver joining a cluster asks the cluster (``deepcov.experiments.sweep.tune.match_authentication``).
    """
    os.environ.setdefault("RAY_AIR_NEW_OUTPUT", "0")  # read when a Tuner runs


# ------------------------------------------------------------------------------ outcomes and summary
def trial_record(
    spec: dict,
    result: dict | None = None,
    error: str | None = None,
    *,
    node_id: str | None = None,
    retries: int = 0,
    wall_s: float | None = None,
) -> dict:
    """One entry of summary.json's ``trials``.

    A finished trial: ``result`` is what it reported (the training function's return value, its
    checkpoint relative to the sweep directory). A failed one: ``error`` is one line, and
    ``checkpoint`` and ``validation`` are null. node_id: the Ray node the trial ended on; retries: how
    often Tune restarted it after a failure (a lost node, a killed worker); wall_s: its wall-clock
    seconds in Tune over every attempt.
    """
    record = {
        "name": spec["name"],
        "seed": spec["seed"],
        "overrides": spec["overrides"],
        "run_dir": spec["run_dir"],
        "checkpoint": None,
        "validation": None,
        "node_id": node_id,
        "retries": int(retries),
        "wall_s": None if wall_s is None else _finite(wall_s),
    }
    if error is not None:
        record["error"] = error
        return record
    record["checkpoint"] = result["checkpoint"]
    record["validation"] = {k: _finite(result["validation"].get(k)) for k in VALIDATION_KEYS}
    return record


def _finite(v):
    return float(v) if v is not None and math.isfinite(float(v)) else None


def build_summary(specs: list[dict], records: dict[str, dict]) -> dict:
    """summary.json: ``{"trials": [...], "groups": [...]}``.

    specs: every trial of the plan, in order; records: name -> ``trial_record`` of the trials that
    ended (finished or failed; trials that never ended are left out). A group is one grid point:
    ``n`` and ``seeds`` count its finished trials, and each metric of ``METRICS`` is aggregated over
    them by ``stats.aggregate`` (mean, interquartile mean, 95 % bootstrap interval of the mean).
    """
    from deepcov.experiments.stats import aggregate

    trials = [records[s["name"]] for s in specs if s["name"] in records]
    groups: dict[str, dict] = {}
    for spec in specs:
        groups.setdefault(json.dumps(spec["overrides"], sort_keys=True), {"overrides": spec["overrides"], "runs": []})
    for t in trials:
        if t["validation"] is not None:
            groups[json.dumps(t["overrides"], sort_keys=True)]["runs"].append(t)
    out = []
    for g in groups.values():
        runs = g["runs"]
        entry = {"overrides": g["overrides"], "n": len(runs), "seeds": [r["seed"] for r in runs]}
        for metric in METRICS:
            entry[metric] = aggregate([r["validation"][metric] for r in runs])
        out.append(entry)
    return {"trials": trials, "groups": out}


def write_json(path: Path, data: dict) -> None:
    """Strict JSON (no NaN), whole or not at all (``deepcov.util.files``)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    files.write_text(path, json.dumps(data, indent=1, allow_nan=False) + "\n")


def read_summary(sweep_dir: str | Path) -> dict:
    """A sweep directory's summary.json; SweepError (one line) when there is none or it is unreadable."""
    path = Path(sweep_dir) / SUMMARY_FILE
    if not path.is_file():
        raise SweepError(f"{sweep_dir} is not a sweep directory (no {SUMMARY_FILE})")
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise SweepError(f"{path} cannot be read: {str(err).splitlines()[0]}") from None
    if not isinstance(data, dict) or not all(isinstance(data.get(k), list) for k in ("trials", "groups")):
        raise SweepError(f"{path} is not a sweep summary")
    return data


def group_label(overrides: dict) -> str:
    """``settings.alpha=0.1 world.n_points=5``, or ``(base config)`` for a sweep without a grid."""
    return " ".join(_override_text(k, v) for k, v in overrides.items()) or "(base config)"


def format_table(summary: dict) -> str:
    """The groups as a Markdown table (mean, [95 % interval], IQM), then one line per failed trial."""

    def stat(s):
        if s["mean"] is None:
            return "-", "-"
        lo, hi = s["ci"]
        return f"{s['mean']:.3f} [{lo:.3f}, {hi:.3f}]", f"{s['iqm']:.3f}"

    lines = [
        "| group | n | seeds | success rate [95 % CI] | IQM | ratio to optimal [95 % CI] | IQM |",
        "|---|---:|---|---:|---:|---:|---:|",
    ]
    for g in summary["groups"]:
        (sr, sr_iqm), (rt, rt_iqm) = stat(g["success_rate"]), stat(g["ratio_to_optimal"])
        seeds = ",".join(map(str, g["seeds"])) or "-"
        lines.append(f"| {group_label(g['overrides'])} | {g['n']} | {seeds} | {sr} | {sr_iqm} | {rt} | {rt_iqm} |")
    for t in summary["trials"]:
        if "error" in t:
            lines.append(f"trial {t['name']} failed: {t['error']}")
    return "\n".join(lines)


def count_line(summary: dict, planned: int) -> str:
    """``4 of 4 trials ended (1 failed; 2 retried after a lost node or worker)``."""
    trials = summary["trials"]
    failed = sum("error" in t for t in trials)
    retried = sum(bool(t.get("retries")) for t in trials)
    return f"{len(trials)} of {planned} trials ended ({failed} failed; {retried} retried after a lost node or worker)"
