"""The tabular learner's settings (the paper's α, γ, ε schedule and the state kind) and their checks."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from deepcov.runs.config import RunConfig
from deepcov.sim.observations import n_exact_states
from deepcov.util import seeding
from deepcov.util.settings import Strict

MAX_EXACT_STATES = 2**22  # rows of an exact-state table (204 800 for P = 11 and one object)


class TabularSettings(Strict):
    """Settings of the tabular learner (defaults: the paper's single-object run, world.md §8)."""

    episodes: int = Field(5000, ge=1, le=10**8, description="training episodes (batched: finished episodes)")
    alpha: float = Field(0.1, gt=0, le=1, description="learning rate α")
    gamma: float = Field(0.8, ge=0, le=1, description="discount factor γ")
    epsilon0: float = Field(0.9, ge=0, le=1, description="initial exploration rate ε0")
    epsilon_decay: float = Field(0.9999, gt=0, le=1, description="ε <- d ε after every environment step")
    mode: Literal["sequential", "batched"] = Field(
        "sequential", description="sequential: one env, the paper's semantics; batched: n_envs share one table"
    )
    n_envs: int = Field(256, ge=1, le=2**20, description="environments stepping together (batched mode only)")
    state: Literal["paper", "exact"] = Field(
        "paper", description="paper: (cell, n_new, d̂) of world.md §8; exact: (object, cell, coverage mask)"
    )
    checkpoint_every: int = Field(1000, ge=1, description="episodes between periodic checkpoints")
    val_every: int = Field(500, ge=0, description="episodes between greedy validations (0 = never)")
    log_every: int = Field(1, ge=1, description="episodes averaged into one TensorBoard point (1 = every episode)")
    val_cases: int = Field(256, ge=1, le=100_000, description="random objects in the validation set")
    val_seed: int = Field(seeding.TABULAR_VALIDATION, description="seed of the validation set of random objects")
    threads: int = Field(1, ge=1, le=256, description="torch CPU threads")


def check_run(config: RunConfig) -> None:
    """Raise ValueError (one line) when the settings cannot run on this world."""
    s, w = config.settings, config.world
    if s.state == "exact":
        if not w.fixed or w.kinematics != "grid":
            raise ValueError("settings.state=exact needs fixed objects (world.shapes or points) and grid kinematics")
        if n_exact_states(w) > MAX_EXACT_STATES:
            raise ValueError(f"settings.state=exact: {n_exact_states(w)} states exceed {MAX_EXACT_STATES}")
