"""Greedy evaluation of any learner's checkpoint on given cases (objects and start cells).

A case is an object, a bell (a, b, c) or its boundary points, and a start cell. ``run_episodes`` runs one greedy episode
per case, batched over the cases (the loop is over time only); ``summarize`` is the one
summary of such episodes (success rate, mean steps, ratio to the optimum, collisions) and
``Validation`` runs and summarizes a policy on fixed cases, as every learner validates.
Learned policies are run on a world in random-object mode with the cases' shapes given at
reset (``evaluation_world``), so any object can be evaluated; the targets are then the
object's coverable points (world.md §7). A checkpoint's policy comes from
``deepcov.learners.policy_for_checkpoint``.
"""

from __future__ import annotations

from pathlib import Path

import torch

from deepcov.sim.config import WorldConfig, check_shape
from deepcov.sim.policies import rollout
from deepcov.sim.world import World, coverable_points
from deepcov.util import jsonio

RESULT_KEYS = ("steps", "success", "collisions", "covered")


def load_cases(path: str | Path) -> tuple[torch.Tensor, torch.Tensor]:
    """Read a JSON list of ``{"a", "b", "c", "start_cell"}`` or ``{"points": [[x, y], ...], "start_cell"}``.

    Returns the objects, float64 shapes [n, 3] or points [n, P, 2] (one kind per file), and start
    cells long [n]. Raises ValueError (one line) for an unreadable or malformed file; points and
    start cells are checked against a world by ``check_cases``.
    """
    path = Path(path)
    try:
        data = jsonio.loads(path.read_text())
    except FileNotFoundError:
        raise ValueError(f"cases file {path} does not exist") from None
    except (UnicodeDecodeError, ValueError) as err:
        raise ValueError(f"cases file {path} is not valid JSON ({str(err).splitlines()[0]})") from None
    if not isinstance(data, list) or not data:
        raise ValueError(f"cases file {path} must hold a non-empty JSON list of cases")
    shapes, cells = [], []
    kinds = {"bell": {"a", "b", "c", "start_cell"}, "points": {"points", "start_cell"}}
    first = None
    for i, case in enumerate(data):
        kind = next((k for k, keys in kinds.items() if isinstance(case, dict) and set(case) == keys), None)
        if kind is None:
            raise ValueError(
                f"cases file {path}: case {i} must be an object with exactly a, b, c, start_cell or points, start_cell"
            )
        first = first or kind
        if kind != first:
            raise ValueError(f"cases file {path}: case {i} mixes points and (a, b, c) cases: use one kind per file")
        cell = case["start_cell"]
        if not isinstance(cell, int) or isinstance(cell, bool):
            raise ValueError(f"cases file {path}: case {i}: start_cell must be an integer")
        cells.append(cell)
        if kind == "points":
            pts = case["points"]
            ok = isinstance(pts, list) and all(
                isinstance(p, list) and len(p) == 2 and all(_number(v) for v in p) for p in pts
            )
            if not ok or (shapes and len(pts) != len(shapes[0])):
                raise ValueError(f"cases file {path}: case {i}: points must be [x, y] numbers, as many in every case")
            shapes.append([[float(x), float(y)] for x, y in pts])
            continue
        values = [case[k] for k in ("a", "b", "c")]
        if not all(_number(v) for v in values):
            raise ValueError(f"cases file {path}: case {i}: a, b, c must be numbers")
        try:
            check_shape(*map(float, values))
        except ValueError as err:
            raise ValueError(f"cases file {path}: case {i}: {err}") from None
        shapes.append([float(v) for v in values])
    return torch.tensor(shapes, dtype=torch.float64), torch.tensor(cells, dtype=torch.long)


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def evaluation_world(config: WorldConfig, device: str | torch.device = "cpu") -> World:
    """The checkpoint's world in random-object mode, so any object can be given at reset."""
    return World(config.random_objects(), device=device, seed=0)


CASE_CHUNK = 4096  # cases handled at once: bounds the memory of checks and episodes on any number of cases


def check_cases(
    world: World, shapes: torch.Tensor, start_cells: torch.Tensor, uncoverable: str = "refuse"
) -> torch.Tensor:
    """Check every case; return bool [n], whether all its P points can be covered from its start.

    shapes: objects (a, b, c) [n, 3] or points [n, P, 2]. Raises ValueError (one line, naming the
    case) for a bad object, a start cell out of range or colliding, and, with
    ``uncoverable="refuse"``, for a case whose points cannot all be covered from its start (a point
    no free cell sees, or a start walled in by the object and the workspace edge: success would be
    impossible). ``uncoverable="score"`` keeps such cases; they are then scored as unsuccessful
    (``run_episodes(..., coverable=...)``).
    """
    from deepcov.sim.objects import check_points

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
        seen = world.visibility_table(obj["points"]).any(2)[inverse]  # [m, C, P]: some camera sees the point
        reach = world.reachable_cells(free, chunk_cells) if c.kinematics == "grid" else free
        ok.append((seen & reach[:, :, None]).any(1).all(1).cpu())
    coverable = torch.cat(ok) if ok else torch.zeros(0, dtype=torch.bool)
    if uncoverable == "refuse" and not bool(coverable.all()):
        i = int((~coverable).nonzero()[0])
        raise ValueError(
            f"case {i}: the points of the {world.describe_object(shapes[i])} cannot all be covered from start_cell "
            f"{cells[i]}, so no policy can succeed (--uncoverable score counts such cases as failures)"
        )
    return coverable


def all_start_cases(world: World, shape) -> tuple[torch.Tensor, torch.Tensor]:
    """Every free start cell of one object, (a, b, c) or points [P, 2]: objects [n, 3] or [n, P, 2]
    float64, start cells [n]."""
    shape = torch.as_tensor(shape, dtype=torch.float64)
    if shape.ndim == 1:
        check_shape(*shape.tolist(), workspace=world.config.workspace)
    free = world.objects(world.as_objects(shape))["free"][0]
    cells = free.nonzero().squeeze(1).cpu()
    if not cells.numel():
        raise ValueError(f"the {world.describe_object(shape)} leaves no free start cell")
    return shape[None].expand(cells.numel(), *shape.shape).clone(), cells


def validation_set(world: World, size: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """The fixed greedy-evaluation cases: (objects, start cells [n]); objects are shapes [n, 3], or
    points [n, P, 2] for fixed point objects and for random objects from a mix of families.

    Fixed objects: every free start cell of every object. Random objects: ``size`` objects
    and start cells drawn with ``seed``, keeping only objects whose points are all coverable
    (world.md §7: evaluation sets check) and start cells from which they can all be covered: some
    cell the start reaches sees each point (a free pocket walled in by the object and the
    workspace edge is left out; about 1 start in 200). This is where the oracle's fewest steps is -1.
    """
    if world.fixed:
        free = world.fixed_objects["free"]  # [F, C]
        obj, cell = free.nonzero(as_tuple=True)
        return world.fixed_inputs[obj], cell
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
    return torch.cat(shapes)[:size], torch.cat(cells)[:size]


def run_episodes(
    world: World, policy, shapes: torch.Tensor, start_cells: torch.Tensor, coverable: torch.Tensor | None = None
) -> list[dict]:
    """One episode of ``policy`` per case: objects ``shapes`` ([n, 3] or points [n, P, 2]), ``start_cells`` [n].

    Batched over up to ``CASE_CHUNK`` cases at a time (the loop runs over time only), so any
    number of cases runs in bounded memory. Returns, in case order, ``{"steps": int,
    "success": bool, "collisions": int, "covered": int}`` (covered: target points covered at
    the end). coverable: bool [n] from ``check_cases``; a case whose points cannot all be
    covered is never a success.
    """
    shapes = world.as_objects(shapes)
    start_cells = torch.as_tensor(start_cells)
    cols: dict[str, list] = {k: [] for k in RESULT_KEYS}
    for s in range(0, shapes.shape[0], CASE_CHUNK):
        state = world.reset(
            shapes=shapes[s : s + CASE_CHUNK], start_cell=start_cells[s : s + CASE_CHUNK].to(world.device)
        )
        out = rollout(world, policy, state)
        for k in RESULT_KEYS:
            cols[k] += out[k].tolist()
    if coverable is not None:
        cols["success"] = [ok and can for ok, can in zip(cols["success"], coverable.tolist(), strict=True)]
    rows = zip(*(cols[k] for k in RESULT_KEYS), strict=True)
    return [{"steps": int(s), "success": bool(ok), "collisions": int(c), "covered": int(v)} for s, ok, c, v in rows]


SUMMARY_KEYS = ("success_rate", "mean_steps", "ratio_to_optimal", "collisions")


def summarize(results: list[dict], optimum=None) -> dict:
    """The one summary of greedy episodes, used by validation, checkpoint selection, ``evaluate`` and ``compare``.

    results: one ``{"steps", "success", "collisions", "covered"}`` per case (``run_episodes``);
    optimum: per case, the oracle's fewest steps (None, or a value <= 0, where unknown), or None.
    Returns (docs/metrics.md):

    - ``episodes``: the number of cases;
    - ``success_rate``: successful episodes / episodes (success: every target covered within max_steps);
    - ``mean_steps``: mean steps of the successful episodes; None when none succeeded;
    - ``ratio_to_optimal``: mean over the successful episodes of steps / the oracle's fewest steps
      on the same case (1.0 is optimal; cases without a known optimum left out); None when no
      successful episode has one;
    - ``collisions``: mean moves into the object per episode;
    - ``covered``: mean target points covered at the end of an episode.
    """
    n = len(results)
    optimum = [None] * n if optimum is None else [None if o is None else int(o) for o in optimum]
    if len(optimum) != n:
        raise ValueError(f"{n} episodes but {len(optimum)} optima")
    wins = [(r["steps"], o) for r, o in zip(results, optimum, strict=True) if r["success"]]

    def mean(values):
        return sum(values) / len(values) if values else None

    return {
        "episodes": n,
        "success_rate": len(wins) / n if n else None,
        "mean_steps": mean([s for s, _ in wins]),
        "ratio_to_optimal": mean([s / o for s, o in wins if o is not None and o > 0]),
        "collisions": mean([r["collisions"] for r in results]),
        "covered": mean([r["covered"] for r in results]),
    }


def better(a: dict, b: dict | None) -> bool:
    """Summary ``a`` beats ``b`` (best-checkpoint selection): higher success rate first, then a lower
    ratio to the optimum (an unknown ratio is the worst). Anything beats None."""
    if b is None:
        return True

    def key(s):
        ratio = s["ratio_to_optimal"]
        return (s["success_rate"] or 0.0, -(ratio if ratio is not None else float("inf")))

    return key(a) > key(b)


def reference_world(world: World) -> World:
    """The world the oracle solves for ``world``'s cases: itself on the grid, its grid twin for continuous
    kinematics (where the grid optimum is a reference, not a bound)."""
    if world.config.kinematics == "grid":
        return world
    return World(world.config.model_copy(update={"kinematics": "grid"}), device=world.device, seed=0)


class Validation:
    """Greedy episodes of a policy on fixed cases, summarized (``summarize``) against the oracle.

        world: the world the episodes run on; shapes [n, 3], start_cells [n]: the cases (e.g.
        ``validation_set``'s). The oracle's fewest steps of a case is solved the first time some
        policy succeeds on it and then kept (about 40 ms per object: a poor policy's cases mostly
        never need it). ``optimum`` holds them: long [n], -1 where full coverage is impossible, -2 where not
    solved yet.
    """

    def __init__(
        self, world: World, shapes: torch.Tensor, start_cells: torch.Tensor, coverable: torch.Tensor | None = None
    ):
        self.world = world
        self.coverable = coverable  # bool [n] (``check_cases``): a case that cannot be covered never succeeds
        self.shapes = torch.as_tensor(shapes).cpu().to(torch.float64)
        self.start_cells = torch.as_tensor(start_cells).cpu().long()
        self.optimum = torch.full((len(self.start_cells),), -2, dtype=torch.long)

    def __len__(self) -> int:
        return len(self.start_cells)

    def solve(self, idx: torch.Tensor) -> None:
        """Solve the oracle for the cases ``idx`` [m] not solved yet."""
        from deepcov.sim.oracle import case_optimal_steps

        idx = idx[self.optimum[idx] == -2]
        if idx.numel():
            self.optimum[idx] = case_optimal_steps(
                reference_world(self.world), self.shapes[idx], self.start_cells[idx]
            ).cpu()

    def run(self, policy) -> tuple[list[dict], dict]:
        """One greedy episode of ``policy`` per case: (``run_episodes``'s results, their ``summarize``)."""
        with torch.no_grad():
            results = run_episodes(self.world, policy, self.shapes, self.start_cells, self.coverable)
        self.solve(torch.tensor([i for i, r in enumerate(results) if r["success"]], dtype=torch.long))
        return results, summarize(results, self.optimum.tolist())

    def __call__(self, policy) -> dict:
        """``summarize`` of one greedy episode of ``policy`` per case."""
        return self.run(policy)[1]
