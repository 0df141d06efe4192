"""The 3D world (docs/world3d.md): triangle meshes on the ground, a pan-tilt-zoom camera on a 3D lattice,
one batched torch tracer, visibility tables, and the classical planners a learner must beat.

Needs the ``3d`` extra (trimesh, manifold3d, highspy, ortools) only where meshes are made or loaded and
where the planners solve; the tracer, the tables and the batched world are plain torch.
"""

from deepcov.sim3d.config import World3DConfig

__all__ = ["World3DConfig"]
