"""The simulation: geometry and ray tracing, objects and their families, the world's settings, the batched world,
the exact oracle, baseline policies, observations, cases, and drawing the scene.

Everything here is pure batched torch on any device; nothing here knows a learner. ``World``,
``WorldConfig`` and ``State`` are the names most code starts from.
"""

from deepcov.sim.config import WorldConfig
from deepcov.sim.world import State, World

__all__ = ["State", "World", "WorldConfig"]
