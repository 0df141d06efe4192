"""K agents in one batched coverage world: shared coverage, simultaneous moves (team.md).

``TeamWorld(world, k)`` wraps a ``World`` and uses its geometry and tables (cell centres, the
grid kinematics' move table, the fixed objects' visibility table, the ray tracer); it adds
only what K agents change: K positions and cameras, one coverage mask shared by the team,
and agent-agent collisions. The single-agent ``World`` is untouched, and K = 1 gives its
states and rewards bit for bit (tests/sim/test_team.py).

Rules (team.md): every agent takes one action (move * n_cameras + camera, world.md §4) per
step, at the same time. A move off the grid or into the object is not made, as for one
agent. Then agent-agent collisions are resolved simultaneously: a move is refused when its
destination is the destination of another agent (moving or staying) or when two agents
would swap cells; a refused agent stays where it was, and other moves into its cell are
then refused too, until nothing changes (at most K rounds). A refused move is a collision
and costs w2, as a move into the object does; the camera still turns. Every agent's view
is evaluated after the moves; what any of them sees is covered for the team.

The team's reward of a step is ``-w1 - w2 * (agents that collided) + w3 * (points newly
covered by the team)``; the episode terminates when every target is covered and is
truncated after ``max_steps`` steps. Grid kinematics only.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import torch

from deepcov.sim.interface import ConfiguredTeam, return_bound
from deepcov.sim.observations import plain, plain_bounds, plain_size
from deepcov.sim.play import play
from deepcov.sim.policies import GreedyPolicy
from deepcov.sim.world import N_MOVES, State, World


@dataclass(frozen=True)
class TeamState:
    """A team's episodes; every field is [B, ...].

    object: the world's ``State`` of agent 0 (the object's fields, and ``covered``/``n_new``/``t``
    are the team's); cell [B, K] long, camera [B, K] long (-1 after reset); covered [B, P] the
    team's coverage; n_new [B]; t [B].
    """

    object: State
    cell: torch.Tensor  # [B, K] long
    camera: torch.Tensor  # [B, K] long
    covered: torch.Tensor  # [B, P] bool, shared
    n_new: torch.Tensor  # [B] long
    t: torch.Tensor  # [B] long

    @property
    def batch_size(self) -> int:
        return self.cell.shape[0]

    @property
    def n_agents(self) -> int:
        return self.cell.shape[1]

    def replace(self, **changes) -> TeamState:
        return dataclasses.replace(self, **changes)

    def agent(self, world: World, k: int) -> State:
        """Agent k's view as a single-agent ``State``: its cell, position and camera, the team's coverage
        (so the single-agent observation builders and policies read it)."""
        cell = self.cell[:, k]
        return self.object.replace(
            cell=cell,
            position=world.cell_centres.index_select(0, cell),
            camera=self.camera[:, k],
            covered=self.covered,
            n_new=self.n_new,
            t=self.t,
        )


@dataclass(frozen=True)
class TeamStep:
    """The outcome of one team step; fields are [B] unless noted."""

    state: TeamState
    reward: torch.Tensor  # float, the team's reward
    terminated: torch.Tensor  # bool
    truncated: torch.Tensor  # bool
    collided: torch.Tensor  # [B, K] bool: the agent's move was not made (object or another agent)
    bumped: torch.Tensor  # [B, K] bool: refused because of another agent
    blocked: torch.Tensor  # [B, K] bool: the move would have left the grid
    seen: torch.Tensor  # [B, K, P] bool: what each agent's view covered

    @property
    def done(self) -> torch.Tensor:
        return self.terminated | self.truncated


def resolve_moves(cell: torch.Tensor, dest: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Agent-agent collisions, resolved simultaneously (team.md).

    cell, dest [B, K] long: where each agent is and where its move would end (after the grid and the
    object). Returns the final cells [B, K] and bumped [B, K] bool (moves refused because of another
    agent). A move is refused when another agent ends in its destination or when two agents would
    swap; refused agents stay, which may refuse further moves (at most K rounds).
    """
    k = cell.shape[1]
    bumped = torch.zeros_like(cell, dtype=torch.bool)
    if k == 1:
        return dest, bumped
    other = ~torch.eye(k, dtype=torch.bool, device=cell.device)
    for _ in range(k):  # each round fixes at least one agent while conflicts remain
        same = dest[:, :, None] == dest[:, None, :]
        swap = (dest[:, :, None] == cell[:, None, :]) & (cell[:, :, None] == dest[:, None, :])
        refused = (dest != cell) & ((same | swap) & other).any(-1)
        bumped |= refused
        dest = torch.where(refused, cell, dest)
    return dest, bumped


class TeamWorld(ConfiguredTeam):
    """K agents in ``world`` (grid kinematics): batched reset and step over ``TeamState``.

    world: the single-agent world whose geometry, tables and generator are used; n_agents: K >= 1 (default: the
    world config's ``agents``).
    """

    def __init__(self, world: World, n_agents: int | None = None):
        n_agents = world.config.agents if n_agents is None else n_agents
        if world.config.kinematics != "grid":
            raise ValueError("a team needs grid kinematics (kinematics: grid)")
        if n_agents < 1:
            raise ValueError(f"n_agents must be at least 1 (got {n_agents})")
        self.world = world
        self.config = world.config
        self.n_agents = n_agents
        self.device = world.device

    def reset(
        self,
        *,
        batch_size: int | None = None,
        shapes: torch.Tensor | None = None,
        start_cells: torch.Tensor | None = None,
    ) -> TeamState:
        """New episodes. shapes as ``World.reset``; start_cells [B, K] distinct free cells, or drawn: agent 0
        by the world's rule (world.md §4), each further agent uniformly among the free cells not taken."""
        k = self.n_agents
        given = None
        if start_cells is not None:
            given = torch.as_tensor(start_cells, dtype=torch.long, device=self.device).reshape(-1, k)
            batch_size = given.shape[0]
        base = self.world.reset(batch_size=batch_size, shapes=shapes, start_cell=None if given is None else given[:, 0])
        n = base.batch_size
        if given is not None:
            if not bool(base.free.gather(1, given).all()):
                raise ValueError("a start cell collides with the object")
            if k > 1 and bool((given[:, :, None] == given[:, None, :]).sum((1, 2)).gt(k).any()):
                raise ValueError("two agents start in the same cell")
            cells = given
        else:
            cells = [base.cell]
            taken = torch.zeros_like(base.free)
            taken.scatter_(1, base.cell[:, None], True)
            for _ in range(1, k):
                gen, dt = self.world.generator, self.world.dtype
                u = torch.rand(base.free.shape, generator=gen, dtype=dt, device=self.device)
                free = base.free & ~taken
                if not bool(free.any(-1).all()):
                    raise ValueError(f"an object leaves fewer than {k} free cells")
                nxt = u.masked_fill_(~free, -1.0).argmax(-1)
                taken.scatter_(1, nxt[:, None], True)
                cells.append(nxt)
            cells = torch.stack(cells, 1)
        return TeamState(
            object=base,
            cell=cells,
            camera=torch.full((n, k), -1, dtype=torch.long, device=self.device),
            covered=base.covered,
            n_new=base.n_new,
            t=base.t,
        )

    def reset_where(self, state: TeamState, mask: torch.Tensor, **given) -> TeamState:
        """``state`` with the entries under ``mask`` [B] re-drawn (``given``: ``reset``'s shapes and start_cells
        for those entries)."""
        idx = mask.reshape(-1).nonzero().squeeze(1)
        if idx.numel() == 0:
            return state
        fresh = self.reset(batch_size=idx.numel(), **given)
        return TeamState(
            object=state.object.scatter(idx, fresh.object),
            **{
                f: getattr(state, f).index_copy(0, idx, getattr(fresh, f))
                for f in ("cell", "camera", "covered", "n_new", "t")
            },
        )

    def seen(self, state: TeamState, cell: torch.Tensor, camera: torch.Tensor) -> torch.Tensor:
        """What each agent covers from cells ``cell`` [B, K] with cameras ``camera`` [B, K] -> bool [B, K, P]."""
        w, c = self.world, self.config
        b, k = cell.shape
        if w.fixed:
            rows = (state.object.object_id[:, None] * c.n_cells + cell) * c.n_cameras + camera
            return w.fixed_table_flat.index_select(0, rows.reshape(-1)).reshape(b, k, -1)
        points = state.object.points.repeat_interleave(k, 0)
        pos = w.cell_centres.index_select(0, cell.reshape(-1))
        return w.trace(points, pos, camera.reshape(-1)).reshape(b, k, -1)

    def step(self, state: TeamState, action: torch.Tensor) -> TeamStep:
        """Apply actions [B, K] (move * n_cameras + camera) of every agent at once (team.md)."""
        w, c = self.world, self.config
        action = action.to(device=self.device, dtype=torch.long).reshape(state.cell.shape)
        move, camera = action // c.n_cameras, action % c.n_cameras
        cell_move = state.cell * N_MOVES + move
        blocked = w.move_blocked.view(-1)[cell_move]
        dest = w.move_dest.view(-1)[cell_move]
        hit = ~state.object.free.gather(1, dest)  # world.md §3: into the object
        dest = torch.where(hit, state.cell, dest)
        cell, bumped = resolve_moves(state.cell, dest)
        collided = hit | bumped
        seen = self.seen(state, cell, camera)  # [B, K, P]
        view = seen.any(1)
        newly = view & ~state.covered
        covered = state.covered | view
        n_new = newly.view(torch.uint8).sum(-1)
        n_collided = collided.sum(-1).to(w.dtype)
        reward = c.w3 * n_new.to(w.dtype) - c.w2 * n_collided - c.w1
        t = state.t + 1
        terminated = (covered >= state.object.targets).view(torch.uint8).amin(-1).bool()
        truncated = (t >= c.max_steps) & ~terminated
        new = state.replace(cell=cell, camera=camera, covered=covered, n_new=n_new, t=t)
        return TeamStep(new, reward, terminated, truncated, collided, bumped, blocked, seen)

    def fraction_covered(self, state: TeamState) -> torch.Tensor:
        """[B]: the share of the episode's target points the team has covered."""
        targets = state.object.targets
        seen = (state.covered & targets).sum(-1)
        return seen.to(self.world.dtype) / targets.sum(-1).clamp(min=1).to(self.world.dtype)

    def return_bound(self, state: TeamState) -> torch.Tensor:
        """float64 [B]: at most the team's return still to come (``deepcov.sim.interface.return_bound``)."""
        return return_bound(self.config, (state.object.targets & ~state.covered).sum(-1))


NEAREST = 3  # "nearest": how many teammates an agent reads


def teammate_size(n_agents: int, teammates: str = "ordered") -> int:
    """Numbers ``observe`` gives about the teammates: 2 (K - 1) ("ordered"), or 3 per nearest teammate
    ("nearest", whatever K is)."""
    return 2 * (n_agents - 1) if teammates == "ordered" else 3 * NEAREST


def observation_size(world: World, n_agents: int, kind: str = "plain", teammates: str = "ordered") -> int:
    """Length of ``observe``'s per-agent vector: the single-agent observation ``kind`` and the teammates'
    (``teammate_size``)."""
    from deepcov.sim.observations import observation_size as single_size

    base = plain_size(world.config) if kind == "plain" else single_size(world, kind)
    return base + teammate_size(n_agents, teammates)


def nearest_teammates(pos: torch.Tensor, m: int = NEAREST) -> torch.Tensor:
    """Each agent's ``m`` nearest teammates [B, K, 3 m] from positions / workspace [B, K, 2]: (dx, dy, 1) of each,
    relative to the agent and nearest first (ties in agent order), then (0, 0, 0) for every absent one, so the
    length does not depend on K (K = 1: all absent)."""
    b, k, _ = pos.shape
    rel = pos[:, None, :, :] - pos[:, :, None, :]  # [B, K (self), K (other), 2]
    dist = rel.square().sum(-1).masked_fill(torch.eye(k, dtype=torch.bool, device=pos.device), float("inf"))
    order = dist.argsort(dim=-1, stable=True)[..., : min(m, k - 1)]  # itself last: never among the k - 1
    near = rel.gather(2, order[..., None].expand(-1, -1, -1, 2))
    feats = torch.cat([near, torch.ones_like(near[..., :1])], -1).flatten(2)
    return torch.nn.functional.pad(feats, (0, 3 * m - feats.shape[-1]))


def observe(world: World, state: TeamState, builder=plain, teammates: str = "ordered") -> torch.Tensor:
    """Each agent's observation [B, K, D]: its single-agent observation (``builder``, a builder of
    ``deepcov.sim.observations``, ``plain`` by default: own position and camera, the team's coverage, the object;
    the look-ahead builders add what each of its actions would newly cover for the team), then its teammates:
    "ordered", the other agents' positions / workspace in agent order (itself left out); "nearest", its
    ``NEAREST`` nearest teammates relative to it (``nearest_teammates``; the same length for every K)."""
    k = state.n_agents
    pos = world.cell_centres.index_select(0, state.cell.reshape(-1)).reshape(-1, k, 2) / world.config.workspace
    pos = pos.to(world.dtype)
    near = nearest_teammates(pos) if teammates == "nearest" else None
    out = []
    for j in range(k):
        if near is not None:
            others = near[:, j]
        else:
            others = torch.cat([pos[:, i] for i in range(k) if i != j], -1) if k > 1 else pos[:, :0].flatten(1)
        out.append(torch.cat([builder(world, state.agent(world, j)), others], -1))
    return torch.stack(out, 1)


def team_starts(world: World, shape, start: int, k: int, seed: int) -> list[int]:
    """``start`` and k - 1 more distinct cells, drawn uniformly (seeded) among the free cells ``start`` reaches: a
    permutation of them, first cells first, so the K-agent starts are the (K-1)-agent starts and one more
    (benchmarks/team_value.py's held-out team cases, the team learner's validation cases)."""
    free = world.objects(world.as_objects(shape))["free"]
    reach = world.reachable_cells(free, torch.tensor([start], device=free.device))[0].clone()
    reach[start] = False
    cells = reach.nonzero().squeeze(1).cpu()
    order = torch.randperm(cells.numel(), generator=torch.Generator().manual_seed(seed))
    return [start] + cells[order[: k - 1]].tolist()


def team_cases(world: World, objects: torch.Tensor, start_cells: torch.Tensor, k: int, seed: int) -> torch.Tensor:
    """Start cells long [n, K] of single-agent cases (objects [n, ...], start cells [n]): case i's start and
    ``team_starts`` seeded with ``seed + i``."""
    return torch.tensor(
        [team_starts(world, objects[i], int(start_cells[i]), k, seed + i) for i in range(len(start_cells))],
        dtype=torch.long,
    )


def observation_bounds(world: World, n_agents: int, teammates: str = "ordered") -> tuple[torch.Tensor, torch.Tensor]:
    """(low, high) [D] of ``observe`` (plain)."""
    low, high = plain_bounds(world)
    extra = teammate_size(n_agents, teammates)
    if teammates == "ordered":
        return torch.cat([low, low.new_zeros(extra)]), torch.cat([high, high.new_ones(extra)])
    mate_low = low.new_tensor([-1.0, -1.0, 0.0]).repeat(NEAREST)  # relative positions, then the present flag
    return torch.cat([low, mate_low]), torch.cat([high, high.new_ones(extra)])


class TeamGreedy:
    """Each agent greedy on the shared coverage (``deepcov.sim.policies.GreedyPolicy``), in agent order: agent j
    acts as if the points its predecessors' chosen views cover this step were covered already, and stays (keeping
    its camera) where its move would end in a cell a teammate holds or has chosen. A teammate refused by another
    rule can still make a move collide (refused, team.md).
    Call ``policy(team, state) -> [B, K]`` actions."""

    def __init__(self, chunk: int = 1024):
        self.greedy = GreedyPolicy(chunk)

    def __call__(self, team: TeamWorld, state: TeamState) -> torch.Tensor:
        w, c = team.world, team.config
        covered, actions, taken = state.covered, [], state.cell.clone()  # taken: cells others hold or will
        for j in range(state.n_agents):
            agent = state.agent(w, j).replace(covered=covered)
            action = self.greedy(w, agent)
            move, camera = action // c.n_cameras, action % c.n_cameras
            dest = w.move_dest.view(-1)[agent.cell * N_MOVES + move]
            dest = torch.where(agent.free.gather(1, dest[:, None]).squeeze(1), dest, agent.cell)
            others = torch.cat([taken[:, :j], taken[:, j + 1 :]], 1)
            clash = (dest[:, None] == others).any(1) & (dest != agent.cell)
            dest = torch.where(clash, agent.cell, dest)  # stay (camera kept) rather than collide with a teammate
            action = torch.where(clash, camera, action)
            taken[:, j] = dest
            actions.append(action)
            covered = covered | team.seen(state, dest[:, None], camera[:, None])[:, 0]
        return torch.stack(actions, 1)


def run_team(team: TeamWorld, state: TeamState, policy) -> dict[str, torch.Tensor]:
    """Run ``policy(team, state) -> [B, K]`` until every episode ends (``deepcov.sim.play.play``); returns "steps"
    [B] (steps taken), "success" [B], "return" [B] (the team's), "collisions" [B], "covered" [B] (targets covered
    when it ended) and "cells" [T + 1, B, K], "cameras" [T, B, K]."""
    played = play(team, policy, state, keep_states=True)
    end = played.state
    return {
        "steps": played.steps,
        "success": played.success,
        "collisions": played.collisions,
        "covered": (end.covered & end.object.targets).sum(-1),
        "cells": torch.stack([s.cell for s in played.states]),
        "cameras": torch.stack([s.camera for s in played.states[1:]]),
        "return": played.reward,
    }


def read_team_cases(path, world: World) -> tuple[torch.Tensor, torch.Tensor]:
    """A team cases file: a JSON list of ``{"a", "b", "c", "start_cells": [k1, ..., kK]}`` (or ``"points"``
    instead of a, b, c), every entry with the same K. Returns the objects (float64 [n, 3] or [n, P, 2]) and
    start cells long [n, K]. Raises ValueError (one line, naming the file and the case) for a malformed
    entry, a start out of range, colliding or shared, or points the team's starts cannot all cover."""
    from deepcov.sim.cases import check_cases
    from deepcov.sim.schema import read_json

    data = read_json(path, "cases file")
    if not isinstance(data, list) or not data:
        raise ValueError(f"cases file {path}: expected a non-empty JSON list")
    starts, singles = [], []
    for i, case in enumerate(data):
        cells = case.get("start_cells") if isinstance(case, dict) else None
        if not isinstance(cells, list) or not cells or not all(isinstance(c, int) for c in cells):
            raise ValueError(f"cases file {path}: case {i}: start_cells must be a list of cell indices")
        if len(set(cells)) != len(cells):
            raise ValueError(f"cases file {path}: case {i}: two agents start in the same cell")
        starts.append(cells)
        singles.append({**{k: v for k, v in case.items() if k != "start_cells"}, "start_cell": cells[0]})
    if len({len(s) for s in starts}) != 1:
        raise ValueError(f"cases file {path}: every case needs the same number of agents")
    starts = torch.tensor(starts, dtype=torch.long)
    objects = torch.tensor(
        [c["points"] if "points" in c else [c["a"], c["b"], c["c"]] for c in singles], dtype=torch.float64
    )
    reach = None
    for j in range(starts.shape[1]):  # each start: in range and free (check_cases' one-line errors)
        try:
            check_cases(world, objects, starts[:, j], uncoverable="score")
        except ValueError as err:
            raise ValueError(f"cases file {path}: {err}") from None
    obj = world.objects(world.as_objects(objects))
    for j in range(starts.shape[1]):
        r = world.reachable_cells(obj["free"], starts[:, j].to(world.device))
        reach = r if reach is None else reach | r
    from deepcov.sim.world import coverable_points

    ok = coverable_points(world.visibility_table(obj["points"]), reach).all(-1)
    if not bool(ok.all()):
        i = int((~ok).nonzero()[0])
        raise ValueError(f"cases file {path}: case {i}: the team's starts cannot cover every point")
    return objects, starts
