"""The 3D tabular reference's settings (the 2D tabular learner's α, γ, ε schedule; the case it learns) and
their checks."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from deepcov.runs.config import RunConfig
from deepcov.util.settings import Strict

# Keys of the table's row map: poses x 2^targets (an int32 array, 4 bytes a key: 256 MB at this limit).
MAX_KEYS = 2**26


class Tabular3DSettings(Strict):
    """Settings of the 3D tabular reference (docs/tabular.md, "The 3D tabular reference").

    The case: ``cases`` (a 3D cases file, or a shipped one's name such as ``world3d/small``) and ``case``
    (its index), or ``family`` and ``family_seed`` (one family mesh, as the cases entry
    ``{"family": family, "seed": family_seed}``). The world is the run config's ``world3d``.
    """

    cases: str | None = Field(None, description="3D cases file (or shipped name, e.g. world3d/small) holding the case")
    case: int = Field(0, ge=0, description="index of the case in the cases file")
    family: str | None = Field(None, description="instead of cases: a mesh family (docs/world3d.md §2)")
    family_seed: int = Field(0, ge=0, lt=2**63, description="with family: the case's seed (mesh, targets, start)")
    start: Literal["case", "random"] = Field(
        "case", description="case: every episode from the case's start; random: a free cell and pan drawn each time"
    )
    episodes: int = Field(20000, ge=1, le=10**9, description="training episodes (finished episodes)")
    alpha: float = Field(1.0, gt=0, le=1, description="learning rate α (1: exact for the deterministic 3D world)")
    gamma: float = Field(1.0, ge=0, le=1, description="discount factor γ (1: the fewest steps is the optimum)")
    epsilon0: float = Field(1.0, ge=0, le=1, description="initial exploration rate ε0")
    epsilon_decay: float = Field(0.99999, gt=0, le=1, description="ε <- d ε after every environment step")
    n_envs: int = Field(256, ge=1, le=2**16, description="environments stepping together, sharing one table")
    max_rows: int = Field(2_000_000, ge=1, le=2**31 - 1, description="most rows (states acted from) the table may hold")
    exact_optimum: bool = Field(True, description="compute the case's exact fewest steps once (validation's ratio)")
    checkpoint_every: int = Field(10000, ge=1, description="episodes between periodic checkpoints")
    val_every: int = Field(2000, ge=0, description="episodes between greedy validations (0 = never)")
    log_every: int = Field(100, ge=1, description="episodes averaged into one TensorBoard point")
    threads: int = Field(1, ge=1, le=256, description="torch CPU threads")

    @model_validator(mode="after")
    def _one_case(self):
        if (self.cases is None) == (self.family is None):
            raise ValueError("give exactly one of cases (a 3D cases file and case, its index) and family")
        return self


def check_run(config: RunConfig) -> None:
    """Raise ValueError (one line) when the settings cannot run: no 3D world, no such case, or a table whose
    row map would not fit (poses x 2^targets keys above ``MAX_KEYS``)."""
    from deepcov.learners.tabular3d.case import case_entry

    w = config.world3d
    if w is None:
        raise ValueError("learner tabular3d needs world3d (the 3D world's settings, docs/world3d.md)")
    entry = case_entry(config.settings)
    points = entry.points or w.n_points
    if w.n_poses * 2**points > MAX_KEYS:
        raise ValueError(
            f"the table's keys (poses x 2^targets = {w.n_poses} x 2^{points}) exceed {MAX_KEYS}: "
            "the tabular reference is for small cases (fewer points or a coarser lattice)"
        )
