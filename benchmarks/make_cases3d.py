"""Write the shipped 3D cases files (deepcov/cases/world3d/): held-out meshes of every family, and small
cases (12 targets on a coarse lattice) where the exact optimum is computable.

    python benchmarks/make_cases3d.py
"""

from pathlib import Path

from deepcov.sim3d.cases import draw_cases, write_cases
from deepcov.sim3d.config import World3DConfig
from deepcov.util import seeding

OUT = Path(__file__).resolve().parents[1] / "deepcov" / "cases" / "world3d"
# The small cases' world: 1 m cells (50), 4 pans, 2 tilts, 12 targets: 800 poses x 2^12 coverage states.
SMALL_WORLD = World3DConfig(cell=1.0, pan_steps=4, tilts_deg=(-45.0, 0.0), n_points=12, max_steps=60)

if __name__ == "__main__":
    OUT.mkdir(parents=True, exist_ok=True)
    write_cases(draw_cases(210, seeding.HELDOUT_3D), OUT / "heldout.json")
    write_cases(draw_cases(28, seeding.SMALL_3D), OUT / "small.json", SMALL_WORLD)
    print(f"wrote {OUT}/heldout.json (210 cases) and small.json (28 cases)")
