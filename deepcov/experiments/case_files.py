"""Held-out cases files (``deepcov cases``): drawn by the one held-out rule, ``deepcov.sim.cases.draw_cases``.

``draw_cases(world_config, n, seed)`` keeps objects whose points are all coverable and free start
cells from which every point can be covered (the learners' validation rule, with a seed of its own).
``write_cases_file`` writes n of them for a world (bells as ``{"a", "b", "c", "start_cell"}``, other
objects as ``{"points", "start_cell"}``); ``write_family_files`` one file per shape family, each drawn
by the world with that family alone (``<family>.json``; the shipped ``deepcov/cases/families/`` are
``deepcov cases --families all --shapes 100 --seed 2024 world.dtype=float64``).

The shipped ``deepcov/cases/heldout.json`` (the 256 cases of the DQN tables) was drawn by an earlier
rule, retired since (reset 2n objects with seed 20261214 and keep those the oracle covers in more
than 0 steps); it stays as data.
"""

from __future__ import annotations

from pathlib import Path

from pydantic import ValidationError
from tqdm import tqdm

from deepcov.learners import load_run_config
from deepcov.runs import shipped
from deepcov.sim.cases import draw_cases, write_cases
from deepcov.sim.config import WorldConfig
from deepcov.sim.world import World, coverable_points
from deepcov.util.settings import ConfigError, apply_overrides, one_line

STATS_OBJECTS = 200  # random objects per family behind ``family_stats``


def world_config(config: str | None = None, overrides: list[str] = ()) -> WorldConfig:
    """The world of a run config (a path or a shipped name; default ``WorldConfig()``) with dotted
    ``world.key=value`` overrides; ConfigError (one line) for a bad one."""
    base = load_run_config(shipped.resolve_config(config)).world if config else WorldConfig()
    bad = [o for o in overrides if not o.startswith("world.")]
    if bad:
        raise ConfigError(f"override {bad[0]!r}: only world.KEY=VALUE overrides go with deepcov cases")
    data = apply_overrides({"world": base.model_dump(mode="json")}, list(overrides))["world"]
    try:
        return WorldConfig.from_data(data)
    except ValidationError as err:
        raise ConfigError(f"world: {one_line(err)}") from None


def write_cases_file(config: WorldConfig, n: int, seed: int, out: str | Path) -> dict:
    """Write ``n`` held-out cases of ``config``'s random objects drawn with ``seed`` to ``out``;
    ``{"path", "cases", "seed"}``."""
    cases = draw_cases(config, n, seed)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_cases(cases, out)
    return {"path": str(out), "cases": len(cases), "seed": seed}


def family_stats(config: WorldConfig, seed: int, n: int = STATS_OBJECTS) -> dict:
    """Of ``n`` random objects as training draws them (a world of ``config`` seeded ``seed``): the share
    with a point no free cell covers (``uncoverable_share``) and the mean number of free cells."""
    world = World(config.random_objects(), seed=seed)
    state = world.reset(batch_size=n)
    cover = coverable_points(world.visibility_table(state.points), state.free)
    return {
        "uncoverable_share": float((~cover.all(-1)).double().mean()),
        "free_cells": float(state.free.double().sum(-1).mean()),
    }


def write_family_files(
    config: WorldConfig, families: list[str], n: int, seed: int, out_dir: str | Path, progress: bool = True
) -> list[dict]:
    """For each family, ``n`` held-out cases of ``config`` with that family alone, drawn with ``seed``,
    written to ``out_dir/<family>.json``; ``{"path", "cases", "seed", "family", **family_stats}`` each."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise ValueError(f"--out {out_dir}: with --families, --out is a directory (one file per family)")
    written = []
    for name in tqdm(families, desc="cases", unit="family", disable=not progress, leave=False):
        alone = config.model_copy(update={"families": {name: 1.0}})
        info = write_cases_file(alone, n, seed, out_dir / f"{name}.json")
        written.append({**info, "family": name, **family_stats(alone, seed)})
    return written
