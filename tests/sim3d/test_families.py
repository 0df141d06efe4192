"""Mesh families (world3d.md §2): one (family, seed) is one mesh, watertight with outward faces, standing on
the ground inside the workspace; an unknown family is refused in one line."""

from __future__ import annotations

import numpy as np
import pytest

from deepcov.sim3d.config import World3DConfig
from deepcov.sim3d.families import FAMILIES, family_mesh
from deepcov.sim3d.mesh import MeshError, check_mesh

pytest.importorskip("manifold3d")
trimesh = pytest.importorskip("trimesh")

SEEDS = (0, 1, 2)


@pytest.mark.parametrize("family", list(FAMILIES))
def test_a_family_mesh_is_deterministic_per_seed(family):
    a, b, c = family_mesh(family, 5), family_mesh(family, 5), family_mesh(family, 6)
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
    assert a.name == f"{family}:5"
    assert a.vertices.shape != c.vertices.shape or not np.allclose(a.vertices, c.vertices)


@pytest.mark.parametrize("family", list(FAMILIES))
@pytest.mark.parametrize("seed", SEEDS)
def test_a_family_mesh_is_watertight_outward_and_fits_the_workspace(family, seed):
    mesh = family_mesh(family, seed)
    assert mesh.closed
    t = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    assert t.is_watertight and t.is_winding_consistent
    assert t.volume > 0.05  # faces wind counter-clockwise seen from outside: positive volume
    lo, hi = mesh.vertices.min(0), mesh.vertices.max(0)
    assert lo[2] == pytest.approx(0.0, abs=1e-9), "stands on the ground"
    assert abs(lo[0] + hi[0]) < 1e-9 and abs(lo[1] + hi[1]) < 1e-9, "centred in x and y"
    assert np.abs(mesh.vertices[:, :2]).max() <= 1.45 and hi[2] <= 2.05  # the bounds families.py states
    assert len(mesh.faces) <= 5000
    check_mesh(mesh.vertices, mesh.faces, World3DConfig())  # the world's own checks pass again


def test_families_differ_and_turn_with_the_seed():
    shapes = {f: len(family_mesh(f, 0).faces) for f in FAMILIES}
    assert len(FAMILIES) == 7 and sorted(shapes) == sorted(FAMILIES)
    turns = {tuple(np.round(family_mesh("house", s).vertices.max(0)[:2], 6)) for s in range(4)}
    assert len(turns) == 4  # a random turn about z per seed


def test_an_unknown_family_is_refused_in_one_line():
    with pytest.raises(MeshError, match=r"unknown mesh family 'castle' \(known: block, courtyard") as err:
        family_mesh("castle", 0)
    assert "\n" not in str(err.value)


def test_a_workspace_too_small_for_the_family_refuses_it():
    with pytest.raises(MeshError, match=r"tower:0: does not fit the workspace"):
        family_mesh("tower", 0, World3DConfig(height=1.0))
