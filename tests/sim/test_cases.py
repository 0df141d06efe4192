"""deepcov.sim.cases: the one case type, written and read back exactly, and checked once where it comes in."""

import torch

from deepcov.eval.scoring import evaluation_world
from deepcov.sim.cases import Cases, draw_cases, read_cases, write_cases
from deepcov.sim.config import WorldConfig


def test_drawn_point_cases_survive_a_file_exactly(tmp_path):
    config = WorldConfig(families={"bumps": 1.0}, dtype="float64")
    drawn = draw_cases(config, 12, seed=2024)
    assert not drawn.bells and drawn.objects.shape == (12, 11, 2) and drawn.coverable.all()
    write_cases(drawn, tmp_path / "c.json")
    back = read_cases(tmp_path / "c.json", evaluation_world(config))
    assert torch.equal(back.objects, drawn.objects) and torch.equal(back.start_cells, drawn.start_cells)


def test_bell_cases_slice_and_write_as_a_b_c(tmp_path):
    drawn = draw_cases(WorldConfig(), 5, seed=3)
    assert drawn.bells and len(drawn) == 5 and len(drawn[1:3]) == 2
    assert isinstance(drawn[1:3], Cases) and torch.equal(drawn[1:3].objects, drawn.objects[1:3])
    first = drawn.records()[0]
    assert set(first) == {"a", "b", "c", "start_cell"} and first["start_cell"] == int(drawn.start_cells[0])
