"""Meshes (world3d.md §2): a good file is used as given, in every format; every bad mesh is refused in one
line that names the file and what is wrong with it.

Bad meshes are written as plain-text OBJ files (trimesh would repair some defects on export), so each
reaches deepcov's checks as written; the rest go to ``check_mesh`` as arrays.
"""

from __future__ import annotations

import numpy as np
import pytest

from deepcov.sim3d import mesh as mesh_module
from deepcov.sim3d.config import World3DConfig
from deepcov.sim3d.mesh import MeshError, check_mesh, load_mesh

trimesh = pytest.importorskip("trimesh")

CONFIG = World3DConfig()  # x, y in [-2.5, 2.5], z in [0, 2.5]

# A unit tetrahedron standing on the ground, faces counter-clockwise seen from outside.
TETRA_V = [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)]
TETRA_F = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]


def write_obj(path, vertices, faces) -> str:
    lines = [f"v {x} {y} {z}" for x, y, z in vertices] + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")
    return str(path)


def refused(call, match: str) -> str:
    with pytest.raises(MeshError, match=match) as err:
        call()
    message = str(err.value)
    assert "\n" not in message, f"not one line: {message!r}"
    return message


@pytest.mark.parametrize("suffix", ["obj", "stl", "ply", "off", "glb"])
def test_a_good_file_is_used_as_given_and_closed_in_every_format(tmp_path, suffix):
    box = trimesh.creation.box((1.0, 0.6, 0.8))
    box.apply_translation((1.2, -0.7, 0.4))  # off the origin: deepcov must not move it back
    path = tmp_path / f"box.{suffix}"
    box.export(path)
    mesh = load_mesh(path, CONFIG)
    assert len(mesh.faces) == 12
    np.testing.assert_allclose(mesh.vertices.min(0), [0.7, -1.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(mesh.vertices.max(0), [1.7, -0.4, 0.8], atol=1e-6)
    # STL keeps each triangle's corners apart; loading joins them, so the box is known to be closed
    assert mesh.closed
    np.testing.assert_allclose(mesh.areas.sum(), box.area, rtol=1e-6)
    assert (mesh.face_normals * (mesh.triangles.mean(1) - [1.2, -0.7, 0.4])).sum(1).min() > 0  # outward


def test_a_hand_written_obj_loads_and_an_open_surface_is_not_closed(tmp_path):
    mesh = load_mesh(write_obj(tmp_path / "tetra.obj", TETRA_V, TETRA_F), CONFIG)
    assert mesh.closed and len(mesh.faces) == 4
    np.testing.assert_allclose(mesh.areas, [0.5, 0.5, 0.5, np.sqrt(3) / 2])
    open_mesh = load_mesh(write_obj(tmp_path / "open.obj", TETRA_V, TETRA_F[:3]), CONFIG)
    assert not open_mesh.closed


def test_a_mesh_standing_exactly_at_the_workspace_bounds_fits():
    v = [(-2.5, -2.5, 0.0), (2.5, -2.5, 0.0), (0.0, 2.5, 2.5)]
    assert len(check_mesh(v, [(0, 1, 2)], CONFIG).faces) == 1


BAD_FILES = {
    "nan vertex": (TETRA_V[:3] + [(0.0, "nan", 1.0)], TETRA_F, r"tetra\.obj: 1 vertices are not finite"),
    "infinite vertex": (TETRA_V[:3] + [(0.0, "inf", 1.0)], TETRA_F, r"not finite \(first: vertex 3\)"),
    "degenerate triangle": (
        TETRA_V + [(0.5, 0.0, 0.0)],
        [*TETRA_F, (0, 1, 4)],
        r"1 degenerate triangles \(first: face 4\)",
    ),
    "outside the workspace": ([(x + 2.0, y, z) for x, y, z in TETRA_V], TETRA_F, r"does not fit the workspace"),
    "too tall": ([(x, y, 3.0 * z) for x, y, z in TETRA_V], TETRA_F, r"does not fit the workspace .*0\.\.3"),
    "below the ground": (
        [(x, y, z - 0.1) for x, y, z in TETRA_V],
        TETRA_F,
        r"below the ground plane \(lowest z = -0\.1 m\)",
    ),
}


@pytest.mark.parametrize("case", list(BAD_FILES))
def test_every_bad_mesh_file_is_refused_in_one_line(tmp_path, case):
    vertices, faces, match = BAD_FILES[case]
    path = write_obj(tmp_path / "tetra.obj", vertices, faces)
    assert path in refused(lambda: load_mesh(path, CONFIG), match)


def test_bad_files_that_are_not_meshes_are_refused_in_one_line(tmp_path):
    missing = tmp_path / "nothing.obj"
    refused(lambda: load_mesh(missing, CONFIG), r"nothing\.obj: no such mesh file")
    notes = tmp_path / "notes.txt"
    notes.write_text("v 0 0 0\n")
    refused(lambda: load_mesh(notes, CONFIG), r"notes\.txt: not a mesh file \(expected one of \.obj")
    folder = tmp_path / "folder.obj"
    folder.mkdir()
    refused(lambda: load_mesh(folder, CONFIG), "no such mesh file")
    for name in ("empty.obj", "empty.stl", "empty.ply"):
        (tmp_path / name).write_bytes(b"")
        refused(lambda name=name: load_mesh(tmp_path / name, CONFIG), rf"{name}: (holds no triangles|cannot be read)")
    garbage = tmp_path / "garbage.ply"
    garbage.write_text("hello world\n1 2 3\n")
    refused(lambda: load_mesh(garbage, CONFIG), r"garbage\.ply: cannot be read as a mesh \(")
    ply = tmp_path / "index.ply"  # a face naming vertex 7 of 3: PLY reaches deepcov's check as written
    header = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
    header += "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
    ply.write_text(header + "0 0 0\n1 0 0\n0 1 1\n3 0 1 7\n")
    refused(lambda: load_mesh(ply, CONFIG), r"index\.ply: face indices must be in \[0, 2\], found 0\.\.7")
    obj = write_obj(tmp_path / "index.obj", TETRA_V, [*TETRA_F, (0, 1, 8)])  # trimesh's OBJ reader fails on it
    refused(lambda: load_mesh(obj, CONFIG), r"index\.obj: cannot be read as a mesh \(IndexError: index 8")
    points_only = tmp_path / "points.obj"
    points_only.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")
    refused(lambda: load_mesh(points_only, CONFIG), "holds no triangles")


def test_bad_arrays_are_refused_in_one_line():
    v, f = np.array(TETRA_V), np.array(TETRA_F)
    refused(lambda: check_mesh(v, [(0, 1, 4)], CONFIG), r"face indices must be in \[0, 3\], found 0\.\.4")
    refused(lambda: check_mesh(v, [(-1, 1, 2)], CONFIG), r"face indices must be in \[0, 3\], found -1\.\.2")
    refused(lambda: check_mesh(v, f.astype(float), CONFIG), "face indices must be integers")
    refused(lambda: check_mesh(v[:, :2], f, CONFIG), r"vertices must be \[V, 3\]")
    refused(lambda: check_mesh(v[:2], [(0, 1, 1)], CONFIG), r"vertices must be \[V, 3\] with V >= 3")
    refused(lambda: check_mesh(v, np.zeros((0, 3), int), CONFIG), r"faces must be triangles \[F, 3\] with F >= 1")
    refused(lambda: check_mesh(v, f[:, :2], CONFIG), r"faces must be triangles")
    refused(lambda: check_mesh([["a", "b", "c"]] * 3, f, CONFIG), "vertices and faces must be numeric arrays")
    many = np.zeros((mesh_module.MAX_TRIANGLES + 1, 3), dtype=np.int64)
    refused(
        lambda: check_mesh(v, many, CONFIG, name="big"), rf"big: {mesh_module.MAX_TRIANGLES + 1} triangles; at most"
    )
    tiny = v * 1e-6  # every triangle's area is about 1e-12 square metres
    refused(lambda: check_mesh(tiny, f, CONFIG), "4 degenerate triangles")


def test_the_ground_tolerance_accepts_rounding_below_zero():
    v = [(x, y, z - 0.5 * mesh_module.GROUND_TOLERANCE) for x, y, z in TETRA_V]
    assert check_mesh(v, TETRA_F, CONFIG).vertices[:, 2].min() < 0
