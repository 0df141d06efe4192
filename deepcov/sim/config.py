"""The world's settings: every number of docs/world.md is a field here (the "paper" preset is the default).

Validated at load time; unknown keys, wrong types and out-of-range values raise ``ConfigError``
(``deepcov.util.settings``) with a one-line message.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BeforeValidator, Field, model_validator

from deepcov.sim.objects import FAMILIES, check_points
from deepcov.sim.schema import Points
from deepcov.util.settings import Strict, as_tuple

Shape = Annotated[tuple[float, float, float], BeforeValidator(as_tuple)]
Pair = Annotated[tuple[float, float], BeforeValidator(as_tuple)]
FLOAT32_MAX = 3.4028234663852886e38


class ShapeRanges(Strict):
    """Uniform ranges of random objects (world.md §2)."""

    a: Pair = (1.0, 18.0)
    b: Pair = (5.0, 15.0)
    c: Pair = (1.0, 4.0)

    @model_validator(mode="after")
    def _ordered(self):
        for name in ("a", "b", "c"):
            lo, hi = getattr(self, name)
            if not lo <= hi:
                raise ValueError(f"shape_ranges.{name}: low {lo} is above high {hi}")
        if self.a[0] <= 0 or self.c[0] <= 0:
            raise ValueError("shape_ranges: a and c must be positive")
        return self


class WorldConfig(Strict):
    """The world of docs/world.md; defaults are the paper's setup."""

    workspace: float = Field(20.0, gt=0, description="side of the square workspace W, metres (§1)")
    grid: int = Field(10, ge=2, le=64, description="cells per side (§1)")
    n_points: int = Field(11, ge=3, le=31, description="boundary points |P| (§2)")
    n_samples: int = Field(2001, ge=11, description="x samples for the arc-length rule (§2)")
    fov_deg: float = Field(40.0, gt=0, lt=180, description="angle of view phi (§5)")
    range_m: float = Field(10.0, gt=0, description="sensing range h (§5)")
    cameras_deg: Annotated[tuple[float, ...], BeforeValidator(as_tuple)] = Field(
        (-85.0, -42.5, 0.0, 42.5, 85.0), min_length=1
    )
    n_rays: int = Field(5, ge=2, le=64, description="rays per view (§6)")
    step_m: float = Field(2.0, gt=0, description="radial step Delta_R of continuous kinematics (§4)")
    kinematics: Literal["grid", "continuous"] = "grid"
    w1: float = Field(1.0, description="time penalty (§7)")
    w2: float = Field(100.0, description="collision penalty (§7)")
    w3: float = Field(2.0, description="reward per newly covered point (§7)")
    max_steps: int = Field(100, ge=1, description="truncation horizon (§7)")
    agents: int = Field(
        1, ge=1, le=8, description="cameras sharing the coverage (team.md; grid kinematics when above 1)"
    )
    shapes: list[Shape] | None = Field(
        None, description="fixed objects (a, b, c), one drawn per episode; null = random objects"
    )
    points: list[Points] | None = Field(
        None, description="fixed objects given by their P boundary points [[x, y], ...] (instead of shapes)"
    )
    families: dict[str, float] = Field(
        {"bell": 1.0}, description="random objects: shape family -> weight in the mix (deepcov.sim.objects.FAMILIES)"
    )
    shape_ranges: ShapeRanges = ShapeRanges()
    dtype: Literal["float32", "float64"] = "float32"

    @property
    def cell_size(self) -> float:
        return self.workspace / self.grid

    @property
    def n_cells(self) -> int:
        return self.grid * self.grid

    @property
    def n_cameras(self) -> int:
        return len(self.cameras_deg)

    @property
    def n_actions(self) -> int:
        return 9 * self.n_cameras  # world.md §4: move * n_cameras + camera

    @property
    def fixed(self) -> bool:
        """Objects come from a fixed list (``shapes`` or ``points``), not drawn at random."""
        return self.shapes is not None or self.points is not None

    @property
    def bells_only(self) -> bool:
        """Random objects are all bells (the paper's mix)."""
        return set(self.families) == {"bell"}

    @model_validator(mode="after")
    def _shapes_valid(self):
        if self.shapes is not None and not self.shapes:
            raise ValueError("shapes: give at least one (a, b, c), or null for random objects")
        for shape in self.shapes or []:
            check_shape(*shape, workspace=self.workspace)
        if self.shapes is not None and self.points is not None:
            raise ValueError("shapes and points are exclusive (fixed objects are either bells or point objects)")
        if self.points is not None:
            if not self.points:
                raise ValueError("points: give at least one object")
            for i, pts in enumerate(self.points):
                try:
                    check_points(pts, self.n_points, self.workspace)
                except ValueError as err:
                    raise ValueError(f"points[{i}]: {err}") from None
        if self.agents > 1 and self.kinematics != "grid":
            raise ValueError(f"agents: {self.agents} agents need kinematics: grid (team.md)")
        unknown = sorted(set(self.families) - set(FAMILIES))
        if unknown:
            raise ValueError(f"families: unknown family {unknown[0]!r} (known: {', '.join(FAMILIES)})")
        if any(not w >= 0 for w in self.families.values()) or not sum(self.families.values()) > 0:
            raise ValueError("families: weights must be non-negative with a positive sum")
        return self

    def random_objects(self) -> WorldConfig:
        """This world with random objects instead of its fixed list (the evaluation world)."""
        return self.model_copy(update={"shapes": None, "points": None})


def check_shape(a: float, b: float, c: float, workspace: float = 20.0) -> None:
    """Raise ValueError with a one-line reason when (a, b, c) is not a usable object."""
    import math

    for name, v in (("a", a), ("b", b), ("c", c)):
        if not math.isfinite(v):
            raise ValueError(f"shape parameter {name}={v} is not finite")
        if abs(v) > FLOAT32_MAX:  # worlds compute in float32 by default
            raise ValueError(f"shape parameter {name}={v:g} overflows float32 (|{name}| at most {FLOAT32_MAX:.4g})")
    if a <= 0:
        raise ValueError(f"shape parameter a={a} must be positive")
    if c <= 0:
        raise ValueError(f"shape parameter c={c} must be positive")
    if max(0.0, b - 3 * c) >= min(workspace, b + 3 * c):
        raise ValueError(f"shape (a={a}, b={b}, c={c}): x-range [b-3c, b+3c] misses the workspace [0, {workspace}]")
