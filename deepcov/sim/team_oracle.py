"""The exact joint optimum of a team (team.md): fewest steps for K agents to cover every target.

Three stages, each exact in what it claims:

1. A lower bound that ignores agent-agent collisions. For each agent, a forward search over
   (cell, coverage mask), as the single-agent oracle's (``deepcov.sim.oracle``) but forwards:
   ``R_k[t]`` [C, 2**P] marks the (cell, mask) agent k can be in after t steps. T steps
   suffice without collisions when masks reachable by the K agents at time T OR to the
   targets; with the masks' down-closures ``D_k`` (every subset of a reachable mask) this is
   a subset convolution: ``F_1 = D_1``, ``F_j[m] = any_{s subset m} F_(j-1)[s] & D_j[m \\ s]``,
   feasible when ``F_K[targets]``. The least such T is a lower bound on the joint optimum.
2. Witnesses at that T: masks splitting the targets, and for each agent a path reaching its
   part (back-tracked through ``R_k``), replayed together through ``TeamWorld.step``. A replay
   that covers every target in T steps proves the bound is the optimum. Several witnesses
   are tried (the first deterministic, then seeded random choices).
3. When every witness collides, an exact joint breadth-first search over (K cells, mask)
   with the team's own step rule (``TeamWorld.step``), which gives the optimum directly.

Grid kinematics; the targets are the coverable points (world.md §7).
"""

from __future__ import annotations

import functools
import warnings
from dataclasses import dataclass

import torch

from deepcov.sim.oracle import seen_bits
from deepcov.sim.team import TeamWorld
from deepcov.sim.world import N_MOVES, World, coverable_points
from deepcov.util.limits import check_memory


@dataclass(frozen=True)
class JointPlan:
    """A joint optimum: ``steps`` (-1: unreachable within max_steps; -2, -3: unknown, the search skipped or too
    large), ``actions`` [steps, K] long (one optimal joint plan), ``lower_bound`` (stage 1) and ``method``
    ("witness", "search", "unreachable", "unknown" or "too large")."""

    steps: int
    actions: torch.Tensor
    lower_bound: int
    method: str


class _Object:
    """One object's tables for the search: free [C], next cells [C, 9], seen bits [C, K] (CPU)."""

    def __init__(self, world: World, shape):
        obj = world.objects(world.as_objects(shape))
        table = world.visibility_table(obj["points"])  # [1, C, K, P]
        self.free = obj["free"][0].cpu()
        self.next = world.next_cells(obj["free"])[0].cpu()  # [C, 9]
        self.bits = seen_bits(table[0]).cpu()  # [C, K]
        self.target = int(seen_bits(coverable_points(table, obj["free"])[0]))
        self.p = table.shape[-1]
        cells = self.free.shape[0]
        adj = torch.zeros(cells, cells)
        adj[self.next.reshape(-1), torch.arange(cells).repeat_interleave(N_MOVES)] = 1.0
        self.adjacency = adj  # [C', C] 1 where some move leads from C to C'


def _down_closure(reach: torch.Tensor, p: int) -> torch.Tensor:
    """D[m]: some reachable mask contains m. reach bool [M] -> bool [M]."""
    masks = torch.arange(1 << p)
    d = reach.clone()
    for b in range(p):
        d = d | d[masks | (1 << b)]
    return d


@functools.lru_cache(maxsize=4)
def _submask_pairs(p: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Every (m, s) with s a subset of m, and m \\ s, as three long tensors [3**p]."""
    masks = torch.arange(1 << p)
    ms, ss = [masks], [torch.zeros_like(masks)]
    # enumerate submasks by the standard s = (s - 1) & m walk, for all m at once
    s = masks.clone()
    alive = s > 0
    while bool(alive.any()):
        ms.append(masks[alive])
        ss.append(s[alive])
        s = torch.where(alive, (s - 1) & masks, s)
        alive = alive & (s > 0)
    m, s = torch.cat(ms), torch.cat(ss)
    return m, s, m & ~s


def _convolve(f: torch.Tensor, d: torch.Tensor, pairs) -> torch.Tensor:
    m, s, rest = pairs
    out = torch.zeros_like(f, dtype=torch.uint8)
    return out.scatter_reduce_(0, m, (f[s] & d[rest]).view(torch.uint8), "amax").bool()


def _feasible(downs: list[torch.Tensor], target: int, pairs) -> list[torch.Tensor]:
    """F_1..F_K (see the module docstring); the team is feasible when F_K[target]."""
    fs = [downs[0]]
    for d in downs[1:]:
        fs.append(_convolve(fs[-1], d, pairs))
    return fs


def _split(fs, downs, target: int, pairs, gen: torch.Generator | None) -> list[int] | None:
    """Parts of ``target`` [K] (agent j covers part j), backwards through F."""
    m_all, s_all, _ = pairs
    parts = []
    m = target
    for j in range(len(fs) - 1, 0, -1):
        sel = m_all == m
        s = s_all[sel]
        ok = fs[j - 1][s] & downs[j][m & ~s]
        cand = s[ok]
        if cand.numel() == 0:
            return None
        pick = 0 if gen is None else int(torch.randint(cand.numel(), (1,), generator=gen))
        s = int(cand[pick])
        parts.append(m & ~s)
        m = s
    parts.append(m)
    return parts[::-1]


def _path(obj: _Object, reach: list[torch.Tensor], part: int, gen: torch.Generator | None) -> list[int]:
    """Actions [T] of one agent that end (at time T = len(reach) - 1) with a mask containing ``part``."""
    cams = obj.bits.shape[1]
    masks = torch.arange(1 << obj.p)
    horizon = len(reach) - 1
    end = reach[horizon] & ((masks & part) == part)[None]
    cand = end.nonzero()
    pick = 0 if gen is None else int(torch.randint(cand.shape[0], (1,), generator=gen))
    cell, mask = (int(v) for v in cand[pick])
    actions = []
    for t in range(horizon, 0, -1):
        prev_cells = (obj.next == cell).any(1).nonzero().squeeze(1)  # cells some move brings to ``cell``
        bits = obj.bits[cell]  # [cams]
        fits = (masks[None] | bits[:, None]) == mask  # [cams, M]: looking with camera k from m gives ``mask``
        ok = reach[t - 1][prev_cells][None] & fits[:, None, :]  # [cams, n, M]
        options = ok.nonzero()  # (camera, previous cell's row, previous mask)
        pick = 0 if gen is None else int(torch.randint(options.shape[0], (1,), generator=gen))
        k, row, m_prev = (int(v) for v in options[pick])
        c_prev = int(prev_cells[row])
        move = 0 if c_prev == cell else int((obj.next[c_prev] == cell).nonzero()[0, 0])
        actions.append(move * cams + k)
        cell, mask = c_prev, m_prev
    return actions[::-1]


def _replay(team: TeamWorld, shape, starts, actions: torch.Tensor) -> bool:
    """Whether the joint plan ``actions`` [T, K] covers every target within T steps."""
    state = team.reset(shapes=team.world.as_objects(shape), start_cells=torch.as_tensor(starts)[None])
    for a in actions:
        step = team.step(state, a[None])
        state = step.state
        if bool(step.terminated[0]):
            return True
    return False


def lower_bound(world: World, shape, starts) -> int:
    """Stage 1: fewest steps when agents could pass through each other (-1: beyond max_steps)."""
    obj = _Object(world, shape)
    return _relaxed(world, obj, list(starts))[0]


def _relaxed(world: World, obj: _Object, starts: list[int]):
    """Stage 1: the least T at which the agents' reachable masks OR to the targets (-1 beyond max_steps),
    with each agent's R[0..T] (lists of bool [C, M]), their down-closures and F_1..F_K at T."""
    p, horizon, k = obj.p, world.config.max_steps, len(starts)
    pairs = _submask_pairs(p)
    cells, m = obj.free.shape[0], 1 << p
    after = torch.arange(m) | obj.bits[..., None]  # [C, cams, M]
    r = torch.zeros(k, cells, m, dtype=torch.bool)
    r[torch.arange(k), torch.tensor(starts), 0] = True
    history = [r]
    for t in range(horizon + 1):
        if t:  # one forward step of every agent's search at once
            pre = ((obj.adjacency @ history[-1].float()) > 0).to(torch.uint8)  # [K, C, M]
            nxt = torch.zeros(k, cells, m, dtype=torch.uint8)
            for cam in range(after.shape[1]):
                nxt.scatter_reduce_(2, after[None, :, cam].expand(k, -1, -1), pre, "amax")
            history.append(nxt.bool())
        downs = [_down_closure(history[t][j].any(0), p) for j in range(k)]
        fs = _feasible(downs, obj.target, pairs)
        if bool(fs[-1][obj.target]):
            return t, [[h[j] for h in history] for j in range(k)], downs, fs, pairs
    return -1, None, None, None, pairs


def joint_optimum(world: World, shape, starts, tries: int = 16, seed: int = 0, search: bool = True) -> JointPlan:
    """The fewest steps for agents starting in cells ``starts`` [K] to cover every coverable point of one
    object (bell (a, b, c) or points [P, 2]), with an optimal joint plan (module docstring).

    tries: witnesses tried at the lower bound before the joint search; search=False skips the search
    (then ``steps`` is -2 when no witness worked: unknown).
    """
    if world.config.kinematics != "grid":
        raise ValueError("the joint optimum is exact for grid kinematics only")
    starts = [int(s) for s in starts]
    team = TeamWorld(world, len(starts))
    obj = _Object(world, shape)
    if not all(bool(obj.free[s]) for s in starts) or len(set(starts)) != len(starts):
        raise ValueError("start cells must be distinct free cells")
    bound, reaches, downs, fs, pairs = _relaxed(world, obj, starts)
    if bound < 0:
        return JointPlan(-1, torch.zeros(0, len(starts), dtype=torch.long), -1, "unreachable")
    if bound == 0:
        return JointPlan(0, torch.zeros(0, len(starts), dtype=torch.long), 0, "witness")
    gen = torch.Generator().manual_seed(seed)
    for attempt in range(tries):
        g = None if attempt == 0 else gen
        parts = _split(fs, downs, obj.target, pairs, g)
        paths = [_path(obj, [r[t] for t in range(bound + 1)], part, g) for r, part in zip(reaches, parts, strict=True)]
        actions = torch.tensor(paths, dtype=torch.long).T  # [T, K]
        if _replay(team, shape, starts, actions):
            return JointPlan(bound, actions, bound, "witness")
    if not search:
        return JointPlan(-2, torch.zeros(0, len(starts), dtype=torch.long), bound, "unknown")
    steps, actions = joint_search(team, shape, starts)
    if steps == -3:
        warnings.warn(
            f"the joint optimum of {_describe(shape)} from cells {starts} needs a joint search past "
            f"{SEARCH_CHILDREN} tries: left unknown (its lower bound is {bound} steps)",
            stacklevel=2,
        )
        return JointPlan(-3, actions, bound, "too large")
    return JointPlan(steps, actions, bound, "search" if steps >= 0 else "unreachable")


def _describe(shape) -> str:
    values = torch.as_tensor(shape, dtype=torch.float64).reshape(-1).tolist()
    return (
        f"the bell {tuple(round(v, 3) for v in values)}"
        if len(values) == 3
        else f"an object of {len(values) // 2} points"
    )


SEARCH_CHILDREN = 1 << 30  # joint children the search tries before it gives up (5-10 minutes on one core)


def joint_search(
    team: TeamWorld, shape, starts, chunk: int = 1 << 16, merge_every: int = 1 << 23, max_children: int | None = None
) -> tuple[int, torch.Tensor]:
    """Exact joint breadth-first search over (K cells, coverage mask) with ``TeamWorld.step``.

    Returns the fewest steps (-1 beyond max_steps; -3 when a layer would take the children tried past
    ``max_children``, default ``SEARCH_CHILDREN``: unknown) and an optimal plan [steps, K]. Its cost grows as
    (9 * n_cameras)**K per state: meant for small teams and as the fallback of ``joint_optimum``.

    Memory is bounded by the states found, not by the children tried: each layer's children are expanded
    ``chunk`` at a time and folded into the layer's set of new states (a state's earliest child kept) whenever
    ``merge_every`` children are pending; a layer whose states would not fit in memory is refused
    (``SizeLimitError``, one line) before it is stored.
    """
    team = TeamWorld(fixed_world(team.world, shape), team.n_agents)  # views by table lookup
    c = team.config
    k, a = team.n_agents, c.n_actions
    starts = torch.as_tensor(starts, dtype=torch.long).reshape(1, k)
    root = team.reset(start_cells=starts)
    target = int(seen_bits(root.object.targets[0].cpu()))
    p = c.n_points
    weights = 1 << torch.arange(p)
    joint = torch.cartesian_prod(*[torch.arange(a)] * k).reshape(-1, k) if k > 1 else torch.arange(a)[:, None]
    cells_base = c.n_cells ** torch.arange(k)

    def key(cells: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        return (cells * cells_base).sum(-1) * (1 << p) + mask

    def unkey(keys: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        index = keys >> p
        return (index[:, None] // cells_base) % c.n_cells, keys & ((1 << p) - 1)

    if target == 0:  # nothing to cover
        return 0, torch.zeros(0, k, dtype=torch.long)
    layer_cells, layer_mask = starts.clone(), torch.zeros(1, dtype=torch.long)
    visited = key(layer_cells, layer_mask)  # sorted keys of every state found so far
    parents: list[tuple[torch.Tensor, torch.Tensor]] = []  # per layer: (parent index, joint action) of each state
    tried, limit = 0, SEARCH_CHILDREN if max_children is None else max_children
    for step in range(1, c.max_steps + 1):
        found = (torch.zeros(0, dtype=torch.long),) * 3  # this layer's new states: sorted keys, parent, action
        pending: list[tuple[torch.Tensor, ...]] = []
        n = layer_cells.shape[0]
        tried += n * joint.shape[0]
        if tried > limit:
            return -3, torch.zeros(0, k, dtype=torch.long)
        per = max(1, chunk // joint.shape[0])
        for s in range(0, n, per):
            cells = layer_cells[s : s + per]
            mask = layer_mask[s : s + per]
            m = cells.shape[0]
            reps = joint.shape[0]
            state = root.replace(
                object=root.object.index(torch.zeros(m * reps, dtype=torch.long)),
                cell=cells.repeat_interleave(reps, 0),
                camera=torch.zeros(m * reps, k, dtype=torch.long),
                covered=((mask.repeat_interleave(reps)[:, None] >> torch.arange(p)) & 1).bool(),
                n_new=torch.zeros(m * reps, dtype=torch.long),
                t=torch.zeros(m * reps, dtype=torch.long),
            )
            out = team.step(state, joint.repeat(m, 1))
            keys = key(out.state.cell, (out.state.covered.long() * weights).sum(-1))
            parent = torch.arange(s, s + m).repeat_interleave(reps)
            action = torch.arange(reps).repeat(m)
            fresh = ~torch.isin(keys, visited)
            pending.append((keys[fresh], parent[fresh], action[fresh]))
            if sum(x[0].numel() for x in pending) >= merge_every or s + per >= n:
                found = _fold(found, pending)
                pending = []
                check_memory(found[0].numel() * 3 * 8 * 3, f"the joint search's layer {step}")
        keys, par, act = found
        visited = torch.sort(torch.cat([visited, keys])).values
        layer_cells, layer_mask = unkey(keys)
        parents.append((par, joint[act]))
        done = ((layer_mask & target) == target).nonzero()
        if done.numel():
            i = int(done[0, 0])
            plan = []
            for p_idx, p_act in reversed(parents):
                plan.append(p_act[i])
                i = int(p_idx[i])
            return step, torch.stack(plan[::-1])
        if layer_cells.shape[0] == 0:
            break
    return -1, torch.zeros(0, k, dtype=torch.long)


def _fold(found: tuple[torch.Tensor, ...], pending: list[tuple[torch.Tensor, ...]]) -> tuple[torch.Tensor, ...]:
    """``found`` (sorted unique keys, parent, action) with the ``pending`` children added in order: per key its
    earliest child (the one found first, as one pass over all the layer's children would keep)."""
    keys, par, act = (torch.cat([found[j], *(x[j] for x in pending)]) for j in range(3))
    uniq, first = _first_unique(keys)
    return uniq, par[first], act[first]


def fixed_world(world: World, shape) -> World:
    """A CPU world whose one fixed object is ``shape`` (bell [3] or points [P, 2]): steps by table lookup."""
    given = world.as_objects(shape)[0].cpu().tolist()
    field = "shapes" if len(given) == 3 and not isinstance(given[0], list) else "points"
    return World(world.config.model_copy(update={"shapes": None, "points": None, field: [given]}))


def _first_unique(keys: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Unique keys and the index of each one's first occurrence."""
    uniq, inverse = torch.unique(keys, return_inverse=True)
    first = torch.full((uniq.numel(),), keys.numel(), dtype=torch.long)
    first.scatter_reduce_(0, inverse, torch.arange(keys.numel()), "amin")
    return uniq, first
