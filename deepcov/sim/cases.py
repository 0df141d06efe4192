"""Cases: an object and a start cell, parsed and validated once, where they come in.

A case is an object, a bell (a, b, c) or its P boundary points, and a start cell. Every way cases
enter deepcov gives a ``Cases`` (one type for everything below it):

- ``read_cases(path, world)``: a cases file, a JSON list of ``{"a", "b", "c", "start_cell"}`` or of
  ``{"points": [[x, y], ...], "start_cell"}`` (one kind per file);
- ``check_cases(world, objects, start_cells)``: objects and starts given as tensors;
- ``all_start_cases(world, shape)``: every free start cell of one object;
- ``validation_set(world, size, seed)``: the learners' validation cases;
- ``draw_cases(world_config, n, seed)``: held-out cases, by the one held-out rule (the validation
  rule, with a seed of its own: ``deepcov.util.seeding``).

Validation (world.md §2, §3, §7): a well-formed object inside the workspace, a start cell in range
and free, and every point coverable from the start (some cell the start reaches sees it). A case
that fails one of these is refused in one line naming it; with ``uncoverable="score"`` a case whose
points cannot all be covered is kept and marked (``Cases.coverable``), and every policy scores it as
a failure. Nothing downstream checks a ``Cases`` again.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch

from deepcov.sim import schema
from deepcov.sim.config import WorldConfig, check_shape
from deepcov.sim.objects import check_points
from deepcov.sim.world import World, coverable_points
from deepcov.util import files, jsonio
from deepcov.util.limits import check_memory

CASE_CHUNK = 4096  # cases handled at once: bounds the memory of checks and episodes on any number of cases


@dataclass(frozen=True)
class Cases:
    """Validated cases (see the module docstring).

    objects: float64 shapes (a, b, c) [n, 3] or points [n, P, 2] (CPU); start_cells: long [n] (CPU);
    coverable: bool [n], whether every point can be covered from the start (all True unless the
    cases were kept with ``uncoverable="score"``).
    """

    objects: torch.Tensor
    start_cells: torch.Tensor
    coverable: torch.Tensor

    def __len__(self) -> int:
        return len(self.start_cells)

    def __getitem__(self, index) -> Cases:
        return Cases(self.objects[index], self.start_cells[index], self.coverable[index])

    @property
    def bells(self) -> bool:
        """Whether the objects are bells (a, b, c) rather than points."""
        return self.objects.ndim == 2

    def records(self) -> list[dict]:
        """The cases as a cases file's JSON list (``write_cases``)."""
        cells = self.start_cells.tolist()
        if self.bells:
            return [
                dict(zip("abc", o, strict=True), start_cell=c)
                for o, c in zip(self.objects.tolist(), cells, strict=True)
            ]
        # full precision: a point rounded onto the ground chord would make a valid polygon touch itself
        return [{"points": o, "start_cell": c} for o, c in zip(self.objects.tolist(), cells, strict=True)]


def write_cases(cases: Cases, path: str | Path) -> None:
    """Write ``cases`` as a cases file (read back by ``read_cases``)."""
    files.write_text(path, jsonio.dumps(cases.records()) + "\n")


def parse_cases(path: str | Path) -> tuple[torch.Tensor, torch.Tensor]:
    """The objects and start cells of a cases file, well-formed (``deepcov.sim.schema``) but not yet checked
    against a world.

    Returns float64 shapes [n, 3] or points [n, P, 2] (one kind per file), and start cells long [n].
    Raises ValueError (one line, naming the file and the case) for an unreadable or malformed file.
    """
    data = schema.read_json(path, "cases file")
    try:
        cases = schema.parse_case_list(data)
        for i, case in enumerate(cases):
            if isinstance(case, schema.BellCase):
                try:
                    check_shape(case.a, case.b, case.c)
                except ValueError as err:
                    raise ValueError(f"case {i}: {err}") from None
    except ValueError as err:
        raise ValueError(f"cases file {path}: {err}") from None
    objects = [case.points if isinstance(case, schema.PointsCase) else (case.a, case.b, case.c) for case in cases]
    return torch.tensor(objects, dtype=torch.float64), torch.tensor([c.start_cell for c in cases], dtype=torch.long)


def read_cases(path: str | Path, world: World, uncoverable: str = "refuse") -> Cases:
    """A cases file, parsed (``parse_cases``) and checked against ``world`` (``check_cases``); ValueError
    (one line) naming the file and the case."""
    objects, cells = parse_cases(path)
    try:
        return check_cases(world, objects, cells, uncoverable)
    except ValueError as err:
        raise ValueError(f"cases file {path}: {err}") from None


def check_cases(world: World, objects, start_cells, uncoverable: str = "refuse") -> Cases:
    """Check every case against ``world`` and return them as ``Cases``.

    objects: (a, b, c) [n, 3] or points [n, P, 2]; start_cells [n]. Raises ValueError (one line, naming
    the case) for a bad object, a start cell out of range or colliding, and, with
    ``uncoverable="refuse"``, for a case whose points cannot all be covered from its start (a point
    no free cell sees, or a start walled in by the object and the workspace edge: success would be
    impossible). ``uncoverable="score"`` keeps such cases, marked in ``Cases.coverable``.
    """
    if uncoverable not in ("refuse", "score"):
        raise ValueError(f"uncoverable must be refuse or score, not {uncoverable!r}")
    shapes = torch.as_tensor(objects).cpu().to(torch.float64)
    start_cells = torch.as_tensor(start_cells).cpu().long()
    c = world.config
    for i, shape in enumerate(shapes.tolist()):
        try:
            if shapes.ndim == 2:
                check_shape(*shape, workspace=c.workspace)
            else:
                check_points(shape, c.n_points, c.workspace, world.cell_centres)
        except ValueError as err:
            raise ValueError(f"case {i}: {err}") from None
    cells = start_cells.tolist()
    for i, cell in enumerate(cells):
        if not 0 <= cell < c.n_cells:
            raise ValueError(f"case {i}: start_cell {cell} is out of range 0..{c.n_cells - 1}")
    ok = []
    for s in range(0, len(cells), CASE_CHUNK):
        chunk = world.as_objects(shapes[s : s + CASE_CHUNK])
        chunk_cells = start_cells[s : s + CASE_CHUNK].to(world.device)
        unique, inverse = torch.unique(chunk, dim=0, return_inverse=True)
        obj = world.objects(unique)
        free = obj["free"][inverse]  # [m, C]
        collides = ~free.gather(1, chunk_cells[:, None]).squeeze(1)
        if bool(collides.any()):
            i = s + int(collides.nonzero()[0])
            raise ValueError(f"case {i}: start_cell {cells[i]} collides with the {world.describe_object(shapes[i])}")
        table = world.visibility_table(obj["points"])[inverse]  # [m, C, K, P]
        reach = world.reachable_cells(free, chunk_cells) if c.kinematics == "grid" else free
        ok.append(coverable_points(table, reach).all(1).cpu())  # every point seen from a cell the start reaches
    coverable = torch.cat(ok) if ok else torch.zeros(0, dtype=torch.bool)
    if uncoverable == "refuse" and not bool(coverable.all()):
        i = int((~coverable).nonzero()[0])
        raise ValueError(
            f"case {i}: the points of the {world.describe_object(shapes[i])} cannot all be covered from start_cell "
            f"{cells[i]}, so no policy can succeed (--uncoverable score counts such cases as failures)"
        )
    return Cases(shapes, start_cells, coverable)


def all_start_cases(world: World, shape, uncoverable: str = "refuse") -> Cases:
    """Every free start cell of one object, (a, b, c) or points [P, 2], checked as ``check_cases`` does."""
    shape = torch.as_tensor(shape, dtype=torch.float64)
    if shape.ndim == 1:
        check_shape(*shape.tolist(), workspace=world.config.workspace)
    free = world.objects(world.as_objects(shape))["free"][0]
    cells = free.nonzero().squeeze(1).cpu()
    if not cells.numel():
        raise ValueError(f"the {world.describe_object(shape)} leaves no free start cell")
    return check_cases(world, shape[None].expand(cells.numel(), *shape.shape), cells, uncoverable)


def validation_set(world: World, size: int, seed: int) -> Cases:
    """The fixed greedy-evaluation cases of ``world``; objects are shapes [n, 3], or points [n, P, 2] for
    fixed point objects and for random objects from a mix of families.

    Fixed objects: every free start cell of every object. Random objects: ``size`` objects
    and start cells drawn with ``seed``, keeping only objects whose points are all coverable
    (world.md §7: evaluation sets check) and start cells from which they can all be covered: some
    cell the start reaches sees each point (a free pocket walled in by the object and the
    workspace edge is left out; about 1 start in 200). This is where the oracle's fewest steps is -1.
    """
    if world.fixed:
        free = world.fixed_objects["free"]  # [F, C]
        obj, cell = free.nonzero(as_tuple=True)
        # the world's targets are the coverable points of its fixed objects (world.md §7): all kept
        return Cases(
            world.fixed_inputs[obj].cpu().to(torch.float64), cell.cpu(), torch.ones(len(cell), dtype=torch.bool)
        )
    draw = World(world.config.random_objects(), device=world.device, seed=seed)
    field = "shape" if world.config.bells_only else "points"
    shapes, cells = [], []
    while sum(len(s) for s in shapes) < size:
        state = draw.reset(batch_size=min(size, CASE_CHUNK))  # bounded memory for any size
        table = draw.visibility_table(state.points)  # [n, C, K, P]
        reach = draw.reachable_cells(state.free, state.cell)  # free cells only, so this implies coverable
        keep = coverable_points(table, reach).all(-1)  # every point seen from a cell the start reaches
        shapes.append(getattr(state, field)[keep])
        cells.append(state.cell[keep])
    objects, starts = torch.cat(shapes)[:size], torch.cat(cells)[:size]
    return Cases(objects.cpu().to(torch.float64), starts.cpu(), torch.ones(len(starts), dtype=torch.bool))


def draw_cases(world_config: WorldConfig, n: int, seed: int) -> Cases:
    """n held-out cases drawn with ``seed`` by the learners' validation rule (``validation_set``) on the
    world's random objects: objects whose points are all coverable, and free start cells from which
    every point can be covered. The one held-out rule of deepcov (``deepcov cases``, ``compare --shapes``).

    Choose a seed neither learner trained or validated on (``deepcov.util.seeding``).
    """
    if n < 1:
        raise ValueError(f"need at least one case (got {n})")
    check_memory(n * 16 * (world_config.n_points + 2), f"{n} cases")
    return validation_set(World(world_config.random_objects(), seed=0), n, seed)
