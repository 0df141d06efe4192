"""The 3D world's settings: every number of docs/world3d.md is a field here.

Validated at load time like the 2D ``WorldConfig``: unknown keys, wrong types and out-of-range values
raise ``ConfigError`` with one line.
"""

from __future__ import annotations

import math
from typing import Annotated

from pydantic import BeforeValidator, Field, model_validator

from deepcov.util.settings import Strict, as_tuple

Floats = Annotated[tuple[float, ...], BeforeValidator(as_tuple)]

# world3d.md §4: move 0 stays, then +x, -x, +y, -y, +z, -z (one cell).
MOVES = ((0, 0, 0), (1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1))
PAN_CHANGES = (0, 1, -1)  # pan steps: keep, counter-clockwise, clockwise
TILT_CHANGES = (0, 1, -1)  # tilt levels: keep, up, down (clamped at the ends)


class World3DConfig(Strict):
    """The world of docs/world3d.md; the defaults are the documented ones."""

    half_width: float = Field(2.5, gt=0, description="workspace x and y in [-half_width, half_width], metres (§1)")
    height: float = Field(2.5, gt=0, description="workspace z in [0, height], metres (§1)")
    cell: float = Field(0.5, gt=0, description="lattice spacing, metres (§4)")
    clearance: float = Field(0.2, ge=0, description="a cell centre nearer the mesh than this collides (§4)")
    n_points: int = Field(128, ge=1, le=4096, description="target points sampled on the surface (§3)")
    pan_steps: int = Field(8, ge=1, le=64, description="pan angles, 360 / pan_steps degrees apart (§5)")
    tilts_deg: Floats = Field((-60.0, -30.0, 0.0, 30.0), min_length=1, description="tilt levels, degrees up (§5)")
    fovs_deg: Floats = Field((80.0, 40.0), min_length=1, description="square field of view per zoom level (§5)")
    ranges_m: Floats = Field((2.5, 5.0), min_length=1, description="sensing range per zoom level, metres (§5)")
    max_incidence_deg: float = Field(75.0, gt=0, le=90, description="largest angle of view ray to normal (§6)")
    w1: float = Field(1.0, description="time penalty (§7)")
    w2: float = Field(100.0, description="collision penalty (§7)")
    w3: float = Field(2.0, description="reward per newly seen target (§7)")
    max_steps: int = Field(200, ge=1, description="truncation horizon (§7)")

    @model_validator(mode="after")
    def _consistent(self):
        if len(self.fovs_deg) != len(self.ranges_m):
            raise ValueError(f"fovs_deg has {len(self.fovs_deg)} zoom levels but ranges_m has {len(self.ranges_m)}")
        if any(not 0 < f < 180 for f in self.fovs_deg):
            raise ValueError("fovs_deg: every field of view must be in (0, 180) degrees")
        if any(not r > 0 for r in self.ranges_m):
            raise ValueError("ranges_m: every range must be positive")
        if any(not -90 <= t <= 90 for t in self.tilts_deg) or list(self.tilts_deg) != sorted(self.tilts_deg):
            raise ValueError("tilts_deg: increasing levels in [-90, 90] degrees")
        for name in ("half_width", "height"):
            if getattr(self, name) / self.cell < 1:
                raise ValueError(f"{name}: the workspace must hold at least one cell of {self.cell} m")
        if self.n_cells > 100_000:
            raise ValueError(f"the lattice has {self.n_cells} cells; at most 100000 (make cell larger)")
        return self

    @property
    def lattice(self) -> tuple[int, int, int]:
        """Cells along x, y, z."""
        n = math.floor(2 * self.half_width / self.cell + 1e-9)
        return n, n, math.floor(self.height / self.cell + 1e-9)

    @property
    def n_cells(self) -> int:
        nx, ny, nz = self.lattice
        return nx * ny * nz

    @property
    def n_zooms(self) -> int:
        return len(self.fovs_deg)

    @property
    def n_orientations(self) -> int:
        return self.pan_steps * len(self.tilts_deg) * self.n_zooms

    @property
    def n_poses(self) -> int:
        return self.n_cells * self.n_orientations

    @property
    def action_dims(self) -> tuple[int, int, int, int]:
        """The factored action (move, pan change, tilt change, zoom level) (§4)."""
        return len(MOVES), len(PAN_CHANGES), len(TILT_CHANGES), self.n_zooms

    @property
    def n_actions(self) -> int:
        return math.prod(self.action_dims)
