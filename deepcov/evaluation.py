"""Greedy evaluation of any learner's checkpoint on given cases (objects and start cells).

A case is an object (a, b, c) and a start cell. ``run_episodes`` runs one greedy episode
per case, batched over the cases (the loop is over time only). ``policy_for_checkpoint``
asks the learner module named in the checkpoint (``deepcov.learners.<learner>``) for its
policy, so every learner's checkpoints evaluate the same way. Learned policies are run on a
world in random-object mode with the cases' shapes given at reset (``evaluation_world``), so
any object can be evaluated; the targets are then all P points (SPEC §7).
"""

from __future__ import annotations

import importlib
import json
from pathlib import Path

import torch

from deepcov.config import WorldConfig, check_shape
from deepcov.policies import rollout
from deepcov.runs import CheckpointError, load_checkpoint
from deepcov.world import World, coverable_points

RESULT_KEYS = ("steps", "success", "collisions", "covered")


def load_cases(path: str | Path) -> tuple[torch.Tensor, torch.Tensor]:
    """Read a JSON list of ``{"a", "b", "c", "start_cell"}``.

    Returns shapes float64 [n, 3] and start cells long [n]. Raises ValueError (one line)
    for an unreadable or malformed file; start cells are checked against a world by
    ``check_cases``.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise ValueError(f"cases file {path} does not exist") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ValueError(f"cases file {path} is not valid JSON ({str(err).splitlines()[0]})") from None
    if not isinstance(data, list) or not data:
        raise ValueError(f"cases file {path} must hold a non-empty JSON list of cases")
    shapes, cells = [], []
    for i, case in enumerate(data):
        if not isinstance(case, dict) or set(case) != {"a", "b", "c", "start_cell"}:
            raise ValueError(f"cases file {path}: case {i} must be an object with exactly a, b, c, start_cell")
        values = [case[k] for k in ("a", "b", "c")]
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
            raise ValueError(f"cases file {path}: case {i}: a, b, c must be numbers")
        cell = case["start_cell"]
        if not isinstance(cell, int) or isinstance(cell, bool):
            raise ValueError(f"cases file {path}: case {i}: start_cell must be an integer")
        try:
            check_shape(*map(float, values))
        except ValueError as err:
            raise ValueError(f"cases file {path}: case {i}: {err}") from None
        shapes.append([float(v) for v in values])
        cells.append(cell)
    return torch.tensor(shapes, dtype=torch.float64), torch.tensor(cells, dtype=torch.long)


def evaluation_world(config: WorldConfig, device: str | torch.device = "cpu") -> World:
    """The checkpoint's world in random-object mode, so any shape can be given at reset."""
    return World(config.model_copy(update={"shapes": None}), device=device, seed=0)


def check_cases(world: World, shapes: torch.Tensor, start_cells: torch.Tensor) -> None:
    """Raise ValueError (one line) for a bad shape or a start cell out of range or colliding."""
    c = world.config
    for i, shape in enumerate(shapes.tolist()):
        try:
            check_shape(*shape, workspace=c.workspace)
        except ValueError as err:
            raise ValueError(f"case {i}: {err}") from None
    cells = start_cells.tolist()
    for i, cell in enumerate(cells):
        if not 0 <= cell < c.n_cells:
            raise ValueError(f"case {i}: start_cell {cell} is out of range 0..{c.n_cells - 1}")
    free = world.objects(shapes.to(world.device, world.dtype))["free"]  # [n, C]
    ok = free.gather(1, start_cells.to(world.device)[:, None]).squeeze(1).tolist()
    for i, good in enumerate(ok):
        if not good:
            a, b, cc = shapes[i].tolist()
            raise ValueError(f"case {i}: start_cell {cells[i]} collides with the object ({a:g}, {b:g}, {cc:g})")


def all_start_cases(world: World, shape) -> tuple[torch.Tensor, torch.Tensor]:
    """Every free start cell of one object: shapes [n, 3] float64, start cells [n]."""
    check_shape(*map(float, shape), workspace=world.config.workspace)
    shape = torch.tensor([list(map(float, shape))], dtype=torch.float64)
    free = world.objects(shape.to(world.device, world.dtype))["free"][0]
    cells = free.nonzero().squeeze(1).cpu()
    return shape.expand(cells.numel(), 3).clone(), cells


def validation_set(world: World, size: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """The fixed greedy-evaluation cases: (shapes [n, 3], start cells [n]).

    Fixed objects: every free start cell of every object. Random objects: ``size`` objects
    and start cells drawn with ``seed``, keeping only objects whose points are all coverable
    (SPEC §7: evaluation sets check) and start cells from which they can all be covered: some
    cell the start reaches sees each point (a free pocket walled in by the object and the
    workspace edge is left out; about 1 start in 200). This is where the oracle's fewest steps is -1.
    """
    if world.fixed:
        free = world.fixed_objects["free"]  # [F, C]
        obj, cell = free.nonzero(as_tuple=True)
        return world.fixed_shapes[obj], cell
    draw = World(world.config.model_copy(update={"shapes": None}), device=world.device, seed=seed)
    shapes, cells = [], []
    while sum(len(s) for s in shapes) < size:
        state = draw.reset(batch_size=size)
        table = draw.visibility_table(state.points)  # [n, C, K, P]
        reach = draw.reachable_cells(state.free, state.cell)  # free cells only, so this implies coverable
        keep = coverable_points(table, reach).all(-1)  # every point seen from a cell the start reaches
        shapes.append(state.shape[keep])
        cells.append(state.cell[keep])
    return torch.cat(shapes)[:size], torch.cat(cells)[:size]


def run_episodes(world: World, policy, shapes: torch.Tensor, start_cells: torch.Tensor) -> list[dict]:
    """One episode of ``policy`` per case: objects ``shapes`` [n, 3], ``start_cells`` [n].

    Batched over the cases, the loop runs over time only. Returns, in case order,
    ``{"steps": int, "success": bool, "collisions": int, "covered": int}`` (covered: target
    points covered at the end).
    """
    shapes = torch.as_tensor(shapes).to(world.device, world.dtype)
    state = world.reset(shapes=shapes, start_cell=torch.as_tensor(start_cells).to(world.device))
    out = rollout(world, policy, state)
    cols = [out[k].tolist() for k in RESULT_KEYS]
    rows = zip(*cols, strict=True)
    return [{"steps": int(s), "success": bool(ok), "collisions": int(c), "covered": int(v)} for s, ok, c, v in rows]


def summarize(results: list[dict]) -> dict:
    """Success rate, mean steps (all episodes and successful ones), mean collisions and covered points.

    A mean over no episodes is None (JSON null).
    """
    n = len(results)
    wins = [r["steps"] for r in results if r["success"]]

    def mean(values):
        return sum(values) / len(values) if values else None

    return {
        "episodes": n,
        "success_rate": len(wins) / n if n else None,
        "mean_steps": mean([r["steps"] for r in results]),
        "mean_steps_success": mean(wins),
        "mean_collisions": mean([r["collisions"] for r in results]),
        "mean_covered": mean([r["covered"] for r in results]),
    }


def policy_for_checkpoint(path_or_data: str | Path | dict, world: World):
    """The greedy policy of a checkpoint (a path or loaded dict), from its learner's module.

    Dispatches to ``deepcov.learners.<learner>.policy_from_checkpoint(data, world)``.
    Raises CheckpointError (one line) for a missing, corrupt or unknown checkpoint.
    """
    data = path_or_data if isinstance(path_or_data, dict) else load_checkpoint(path_or_data)
    learner = data.get("learner")
    if not isinstance(learner, str) or not learner.isidentifier():
        raise CheckpointError(f"checkpoint names no usable learner ({learner!r})")
    try:
        module = importlib.import_module(f"deepcov.learners.{learner}")
    except ModuleNotFoundError:
        raise CheckpointError(f"checkpoint was made by unknown learner {learner!r}") from None
    return module.policy_from_checkpoint(data, world)
