"""The exact optimum of grid coverage: fewest steps over (cell, coverage mask) (world.md §4, §7, §9).

The state of a grid episode that matters for the future is the agent's cell and the set
of points covered so far, a bitmask ``m`` over the P points (bit k = point k, so 2**P
masks). Everything the agent can see is in the visibility table ``[n, C, K, P]`` of
``World.visibility_table``, so the optimum is a backward dynamic program over
``[n, C, 2**P]``, vectorised over objects, cells, masks and actions:

    D[c, m] = 0                                    when m covers every target,
    D[c, m] = 1 + min_(move, camera) D[c', m | seen(c', camera)]   otherwise,

where c' is the move's destination under world.md §4 (a move off the grid or into the
object stays in c; the step still counts). Each DP iteration is one Bellman backup; the
loop over iterations stops when nothing changes, or after ``max_steps`` iterations (so
distances above the truncation horizon read as unreachable).

Targets are the coverable points (world.md §7): the points covered from some free cell centre
with some camera. ``uncoverable`` reports the others.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from deepcov.sim.world import World, coverable_points, missing_points, warn_uncoverable


def _grid_only(world: World) -> None:
    if world.config.kinematics != "grid":
        raise ValueError("the oracle is exact for grid kinematics only (kinematics: grid)")


def seen_bits(table: torch.Tensor) -> torch.Tensor:
    """Visibility table bool [..., P] as bitmasks long [...] (bit k = point k)."""
    p = table.shape[-1]
    return (table.long() << torch.arange(p, device=table.device)).sum(-1)


def solve(
    world: World,
    table: torch.Tensor,
    free: torch.Tensor,
    targets: torch.Tensor,
    chunk: int = 8,
    next_cells: torch.Tensor | None = None,
) -> torch.Tensor:
    """Fewest steps to go from every (cell, coverage mask) until every target is covered.

    table: bool [n, C, K, P] (``World.visibility_table``); free: bool [n, C]; targets:
    bool [n, P]. Returns int16 [n, C, 2**P]: the distance D (0 where the mask covers the
    targets), -1 where the targets cannot all be covered within ``max_steps`` steps and for
    colliding cells. chunk: objects per batch (memory ~ 12 MB per object for P = 11).
    next_cells: long [n, C, 9], the cell each move leads to (default: the grid's, ``World.next_cells``;
    the continuous-action world's lattice moves give theirs, ``ContinuousWorld.lattice_moves``).
    """
    if next_cells is None:
        _grid_only(world)
        next_cells = world.next_cells(free)
    n = table.shape[0]
    if n == 0:
        return torch.zeros(0, table.shape[1], 1 << table.shape[-1], dtype=torch.int16, device=table.device)
    horizon = world.config.max_steps
    parts = [slice(s, s + chunk) for s in range(0, n, chunk)]  # chunks bound the memory, not a loop over objects
    out = [backward_dp(table[c], free[c], targets[c], next_cells[c], horizon) for c in parts]
    return torch.cat(out)


def backward_dp(
    table: torch.Tensor, free: torch.Tensor, targets: torch.Tensor, next_cells: torch.Tensor, horizon: int
) -> torch.Tensor:
    """The dynamic program of the module docstring on any lattice: poses c of ``table`` bool [n, C, K, P],
    ``free`` [n, C], ``targets`` [n, P] and the pose each of M moves leads to, ``next_cells`` long [n, C, M]
    (a move that is not made leads to its own pose). Returns int16 [n, C, 2**P] as ``solve`` does."""
    n, cells, cams, p = table.shape
    device = table.device
    # Small integers: uint8 is the fastest gather on CPU; a wider type only for long horizons.
    dtype, inf = (torch.uint8, 255) if horizon < 255 else (torch.int32, 2**30)
    masks = torch.arange(1 << p, device=device)  # [M]
    after = masks | seen_bits(table)[..., None]  # [n, C, K, M] mask after looking from (c, k)
    goal = (masks | seen_bits(~targets)[:, None]) == masks[-1]  # [n, M]
    moves = next_cells.shape[-1]
    flat_next = (torch.arange(n, device=device)[:, None, None] * cells + next_cells).reshape(-1)
    settled = goal[:, None, :] | ~free[:, :, None]  # goals stay 0, colliding cells stay unreachable
    fixed = torch.where(goal[:, None, :] & free[:, :, None], 0, inf).to(dtype)
    dist = torch.where(settled, fixed, inf).to(dtype)
    for _ in range(horizon):  # one Bellman backup per iteration
        # Arriving in c' with mask m and looking with camera k leaves mask m | seen(c', k).
        arrive = torch.gather(dist[:, :, None, :].expand(-1, -1, cams, -1), 3, after).amin(2)  # [n, C, M]
        best = arrive.reshape(n * cells, -1).index_select(0, flat_next).reshape(n, cells, moves, -1).amin(2)
        new = torch.where(settled, fixed, (best.to(torch.int32) + 1).clamp_max(inf).to(dtype))
        if torch.equal(new, dist):
            break
        dist = new
    out = dist.to(torch.int32).masked_fill(dist == inf, -1)
    return out.to(torch.int16) if horizon < 2**15 else out


def _object_tables(world: World, shapes: torch.Tensor) -> tuple[dict[str, torch.Tensor], torch.Tensor, torch.Tensor]:
    obj = world.objects(world.as_objects(shapes))
    table = world.visibility_table(obj["points"])  # [n, C, K, P]
    return obj, table, coverable_points(table, obj["free"])


def uncoverable(world: World, shapes: torch.Tensor) -> dict[int, list[int]]:
    """Object index -> indices of its points that no free cell centre covers (only objects that have some)."""
    return missing_points(_object_tables(world, shapes)[2])


def optimal_steps(world: World, shapes: torch.Tensor, chunk: int = 8) -> torch.Tensor:
    """Fewest steps to cover every coverable point from each start cell (world.md §9).

    shapes: [n, 3] (a, b, c) or points [n, P, 2] (``World.as_objects``). Returns long [n, C]: -1 for
    colliding cells and where full coverage is impossible within ``max_steps``. Warns when an object
    has uncoverable points.
    """
    shapes = world.as_objects(shapes)
    obj, table, cover = _object_tables(world, shapes)
    warn_uncoverable(shapes, cover)
    free = obj["free"]
    steps = [
        solve(world, table[s : s + chunk], free[s : s + chunk], cover[s : s + chunk], chunk)[:, :, 0]
        for s in range(0, shapes.shape[0], chunk)  # keeps only mask 0 of each chunk's table
    ]
    return torch.cat(steps).long() if steps else torch.zeros(0, free.shape[1], dtype=torch.long, device=world.device)


SHAPE_CHUNK = 256  # objects whose tables are built at once by case_optimal_steps (about 0.15 MB each)


def case_optimal_steps(world: World, shapes: torch.Tensor, start_cells: torch.Tensor) -> torch.Tensor:
    """Fewest steps of each case (world.md §9): objects ``shapes`` ([n, 3] or points [n, P, 2]) from
    ``start_cells`` [n].

    Returns long [n]: -1 where the coverable points cannot all be covered within ``max_steps``
    (or the start collides). Each distinct object is solved once.
    """
    shapes = world.as_objects(shapes) if torch.as_tensor(shapes).numel() else torch.zeros(0, 3)
    if shapes.shape[0] == 0:
        return torch.zeros(0, dtype=torch.long, device=world.device)
    unique, inverse = torch.unique(shapes, dim=0, return_inverse=True)
    per_shape = torch.cat(  # chunks of objects bound the memory of their visibility tables
        [optimal_steps(world, unique[s : s + SHAPE_CHUNK]) for s in range(0, unique.shape[0], SHAPE_CHUNK)]
    )
    return per_shape[inverse, torch.as_tensor(start_cells, device=world.device).long()]


def _single(world: World, shape) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """One object's free [C], next cells [C, 9], seen bits [C, K], target bits [] and D [C, M]."""
    _grid_only(world)
    shape = world.as_objects(shape)
    if shape.shape[0] != 1:
        raise ValueError("give one object: (a, b, c) or its points [P, 2]")
    obj, table, cover = _object_tables(world, shape)
    warn_uncoverable(shape, cover)
    dist = solve(world, table, obj["free"], cover)
    return obj["free"][0], world.next_cells(obj["free"])[0], seen_bits(table[0]), seen_bits(cover[0]), dist[0]


def optimal_plan(world: World, shape: Sequence[float] | torch.Tensor, start_cell: int) -> list[int]:
    """An optimal action sequence (action = move * K + camera) from ``start_cell`` with nothing covered.

    Deterministic: at each step the lowest action index that lowers the distance by one.
    Replayed through ``World.step`` it covers every coverable point in exactly
    ``optimal_steps`` steps. Raises ValueError for a colliding start or an unreachable goal.
    """
    free, nxt, bits, _, dist = _single(world, shape)
    cams = bits.shape[1]
    if not bool(free[start_cell]):
        raise ValueError(f"start cell {start_cell} collides with the object")
    cell, mask = int(start_cell), 0
    if int(dist[cell, mask]) < 0:
        raise ValueError(f"full coverage is unreachable from cell {start_cell} within max_steps")
    plan: list[int] = []
    while (togo := int(dist[cell, mask])) > 0:  # one iteration per step of the plan
        dest = nxt[cell].repeat_interleave(cams)  # [A] destination of every action
        after = mask | bits[dest, torch.arange(cams, device=dest.device).repeat(9)]  # [A]
        action = int((dist[dest, after] == togo - 1).nonzero()[0, 0])
        plan.append(action)
        cell, mask = int(dest[action]), int(after[action])
    return plan


def optimal_q_values(world: World, shape: Sequence[float] | torch.Tensor, gamma: float = 1.0) -> torch.Tensor:
    """The true optimal action values Q*(cell, mask, action) of one object, in reward units (world.md §7).

    Q*(c, m, a) is the largest return sum_t gamma**t r_t of an episode that takes action
    a = move * K + camera in cell c with covered-mask m (bit k = point k) and acts optimally
    afterwards, under the world's reward r = -w1 - w2 * collided + w3 * (points newly
    covered), until every coverable point is covered (return 0 after that). The time
    limit is not part of the state: values are those of the untruncated problem, computed
    by value iteration over ``max_steps`` sweeps.

    gamma = 1: Q*(c, m, a) = -w1 * (1 + D[c', m']) - w2 * collided + w3 * |targets \\ m|,
    D the fewest steps of ``solve`` and (c', m') the action's successor; -inf where no
    path of at most ``max_steps`` steps (this action included) covers the targets.
    gamma < 1: the iteration starts from -w1 / (1 - gamma), the value of staying forever,
    and its optimal paths may differ from the fewest-steps ones.

    Returns float64 [C, 2**P, 9 * K]: 0 where m already covers the targets (terminal),
    NaN for colliding cells.
    """
    if not 0 < gamma <= 1:
        raise ValueError(f"gamma={gamma} must be in (0, 1]")
    c = world.config
    free, nxt, bits, target_bits, _ = _single(world, shape)
    cells, cams = bits.shape
    p = c.n_points
    device = bits.device
    masks = torch.arange(1 << p, device=device)
    popcount = (masks[:, None] >> torch.arange(p, device=device) & 1).sum(-1)  # [M]
    after = masks | bits[..., None]  # [C, K, M]
    new_points = popcount[after & ~masks]  # [C, K, M] points covered for the first time
    collided = ~world.move_blocked & ~free[world.move_dest]  # [C, 9] the move's destination is in the object
    reward = -c.w1 - c.w2 * collided.double()[:, :, None, None] + c.w3 * new_points[nxt].double()  # [C, 9, K, M]
    goal = (masks | (~target_bits & masks[-1])) == masks[-1]  # [M]
    start = -torch.inf if gamma == 1 else -c.w1 / (1 - gamma)
    value = torch.full((cells, 1 << p), start, dtype=torch.float64, device=device).masked_fill(goal, 0.0)
    for _ in range(c.max_steps):
        arrive = gamma * torch.gather(value[:, None, :].expand(-1, cams, -1), 2, after)  # [C, K, M]
        q = reward + arrive[nxt]  # [C, 9, K, M]
        new = q.amax(dim=(1, 2)).masked_fill(goal, 0.0).masked_fill(~free[:, None], start)
        if torch.allclose(new, value, rtol=0.0, atol=1e-10):
            break
        value = new
    q = q.masked_fill(goal, 0.0).masked_fill(~free[:, None, None, None], torch.nan)
    return q.permute(0, 3, 1, 2).reshape(cells, 1 << p, 9 * cams)
