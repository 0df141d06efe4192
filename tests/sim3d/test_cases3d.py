"""3D cases files: parsed and checked once, each bad entry refused in one line naming it."""

from __future__ import annotations

import json

import pytest
import torch
from tiny import tiny_3d

from deepcov.sim3d.cases import Case3D, build_cases, draw_cases, is_3d, parse_cases, read_cases, write_cases
from deepcov.sim3d.families import FAMILIES


@pytest.mark.parametrize(
    ("entry", "match"),
    [
        ({"family": "nope", "seed": 1}, "unknown family 'nope'"),
        ({"family": "house", "mesh": "x.stl"}, 'exactly one of "mesh"'),
        ({"seed": 3}, 'exactly one of "mesh"'),
        ({"family": "house", "seed": -1}, "seed"),
        ({"family": "house", "points": 0}, "points"),
        ({"family": "house", "colour": "red"}, "colour"),
        ({"family": "house", "start": {"cell": "a"}}, "start.cell"),
        ({"family": "house", "seed": True}, "seed"),
    ],
)
def test_bad_entries_are_refused_in_one_line_naming_the_case(entry, match):
    with pytest.raises(ValueError, match=match) as err:
        parse_cases([{"family": "tower", "seed": 0}, entry], "f.json")
    assert str(err.value).startswith("f.json: case 1: ") and "\n" not in str(err.value)


def test_a_file_round_trips_with_its_world_and_mesh_paths_relative_to_it(tmp_path):
    config = tiny_3d()
    cases = [Case3D(family="house", seed=4), Case3D(mesh="m.stl", seed=1, start={"cell": 3})]
    write_cases(cases, tmp_path / "c.json", config)
    back_config, back = read_cases(tmp_path / "c.json")
    assert back_config == config
    assert back[0] == cases[0] and back[1].mesh == str(tmp_path / "m.stl") and back[1].start.cell == 3
    assert is_3d(json.loads((tmp_path / "c.json").read_text()))


def test_held_out_draws_take_every_family_in_turn_and_are_reproducible():
    cases = draw_cases(14, seed=7)
    assert [c.family for c in cases[:7]] == list(FAMILIES)
    assert cases == draw_cases(14, seed=7) and cases != draw_cases(14, seed=8)


def test_starts_are_checked_and_seeded_draws_repeat():
    config = tiny_3d()
    built = build_cases([Case3D(family="house", seed=5), Case3D(family="house", seed=5)], config)
    assert built.world.n_scenes == 1  # one scene per distinct mesh and targets
    assert torch.equal(built.start.cell[0], built.start.cell[1]) and bool(built.coverable.all())
    taken = int((~built.world.free[0]).nonzero()[0])
    with pytest.raises(ValueError, match=f"start cell {taken} collides"):
        build_cases([Case3D(family="house", seed=5, start={"cell": taken})], config)
    with pytest.raises(ValueError, match="start pan 9 is not below 4"):
        build_cases([Case3D(family="house", seed=5, start={"cell": 0, "pan": 9})], config)
    with pytest.raises(ValueError, match="case 0: .*no such mesh file"):
        build_cases([Case3D(mesh="/nowhere.stl")], config)


def test_a_start_walled_off_from_the_targets_is_refused_or_scored(tmp_path):
    import trimesh

    from deepcov.sim3d import camera

    config = tiny_3d(height=3.0)
    # a hollow cube around a lattice cell: the void is free, and from it only the inner walls are seen
    cube = trimesh.creation.box(extents=(1.6, 1.6, 1.6))
    void = trimesh.creation.box(extents=(0.8, 0.8, 0.8))
    void.invert()
    shell = trimesh.util.concatenate([cube, void])
    shell.apply_translation([0.0, 0.0, 1.5])  # a cell centre of the tiny world
    shell.export(tmp_path / "shell.stl")
    cell = int((camera.cell_centres(config) - torch.tensor([0.0, 0.0, 1.5])).norm(dim=1).argmin())
    case = Case3D(mesh=str(tmp_path / "shell.stl"), start={"cell": cell})
    built = build_cases([case], config, uncoverable="score")
    assert bool(built.world.free[0, cell]) and not bool(built.coverable[0])
    with pytest.raises(ValueError, match="cannot reach a view of every target"):
        build_cases([case], config)
