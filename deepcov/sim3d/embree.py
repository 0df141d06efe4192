"""Embree (embreex, the library behind trimesh's ``RayMeshIntersector``) as a CPU tracer: the independent check
of deepcov's own tracer in the tests and the benchmark, and the fast choice for large meshes on the CPU
(``make_scene(..., tracer="embree")``; ``deepcov plan --tracer``)."""

from __future__ import annotations

import numpy as np
import torch

from deepcov.sim3d.mesh import MeshError

TRACERS = ("torch", "embree")


def available() -> bool:
    try:
        import embreex  # noqa: F401
    except ImportError:
        return False
    return True


def embree_scene(triangles: np.ndarray):
    """An Embree scene of triangles [T, 3, 3] (float32, as Embree stores them)."""
    try:
        from embreex import mesh_construction, rtcore_scene
    except ImportError:
        raise MeshError("Embree needs embreex: pip install 'deepcov[3d]'") from None
    built = rtcore_scene.EmbreeScene()
    mesh_construction.TriangleMesh(built, np.ascontiguousarray(triangles, dtype=np.float32))
    return built


def embree_segments_blocked(triangles: np.ndarray, starts: np.ndarray, ends: np.ndarray, scene=None) -> np.ndarray:
    """Embree's answer for each segment start -> end ([S, 3] each): does it meet a triangle [T, 3, 3]?

    An occlusion query along ``end - start`` with t in [0, 1] (Embree's ends are closed, deepcov's open).
    ``scene``: an ``embree_scene`` of the triangles, to leave its build out of a timing. bool [S].
    """
    scene = scene or embree_scene(triangles)
    o = np.ascontiguousarray(starts, dtype=np.float32)
    d = np.ascontiguousarray(ends - starts, dtype=np.float32)
    return scene.run(o, d, dists=np.ones(len(o), dtype=np.float32), query="OCCLUDED") != -1


def segment_tracer(triangles: torch.Tensor):
    """``blocked(starts, ends) -> bool [S]`` by Embree over ``triangles`` [T, 3, 3] (the scene built once), for
    torch tensors on any device (traced on the CPU)."""
    scene = embree_scene(triangles.detach().cpu().numpy())

    def blocked(starts: torch.Tensor, ends: torch.Tensor) -> torch.Tensor:
        if starts.shape[0] == 0:
            return torch.zeros(0, dtype=torch.bool, device=starts.device)
        hit = embree_segments_blocked(None, starts.detach().cpu().numpy(), ends.detach().cpu().numpy(), scene)
        return torch.from_numpy(hit).to(starts.device)

    return blocked
