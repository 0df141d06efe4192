"""Observation builders for the DQN: functions ``(world, state) -> [B, D]`` float tensors.

Every builder is computed from the known object and the current state only, so the
greedy policy, the TorchRL environment and the evaluation share one definition.

- ``plain``: ``World.observe`` (pose, camera one-hot, coverage mask, (a, b, c) normalised);
  the baseline;
- ``points``: ``plain`` plus every boundary point relative to the agent, from the object's closed
  form (no ray tracing, no look-ahead): the cheapest observation that says where the object is;
- ``rich`` (``Rich``): ``plain`` plus what the world can compute from the object: the uncovered
  points relative to the agent, the centroid, and a one-step look-ahead of all 45 actions
  (points each action would newly cover, whether its move collides or is blocked, how far
  the uncovered points are from where it ends), honouring every rule of SPEC §4.
- ``rich2``: ``rich`` plus a two-step look-ahead (grid kinematics only): for each action, the
  most points it and the best second action would newly cover.
- ``after``: ``rich`` plus each action's afterstate: which targets would still be uncovered after
  it, and where its move ends, so a network can read where the remaining points lie from there.
- ``after_points``: ``after`` without (a, b, c): the object is seen only through its points (relative
  to the agent) and the look-ahead, so one network serves any object (``deepcov.objects``).
"""

from __future__ import annotations

from collections.abc import Callable

import torch

from deepcov.world import N_MOVES, State, World

Builder = Callable[[World, State], torch.Tensor]


def plain(world: World, state: State) -> torch.Tensor:
    """``World.observe``: [B, 2 + K + P + 3], entries in [0, 1]."""
    return world.observe(state)


def points(world: World, state: State) -> torch.Tensor:
    """``plain`` plus the boundary points relative to the agent, (p_k - x) / W: [B, 2 + K + P + 3 + 2P]."""
    rel = (state.points - state.position[:, None]) / world.config.workspace
    return torch.cat([world.observe(state), rel.reshape(state.batch_size, -1)], dim=-1)


def lookahead(world: World, state: State):
    """Every action tried from every entry: ``World.step`` on B * A copies (SPEC §4-§7).

    Returns the Step with fields shaped [B * A, ...], entry b * A + a holding action a of env b.
    """
    b, a = state.batch_size, world.config.n_actions
    env = torch.arange(b, device=world.device).repeat_interleave(a)
    actions = torch.arange(a, device=world.device).repeat(b)
    return world.step(state.index(env), actions)


class Rich:
    """The ``rich`` builders: plain observation plus look-ahead features.

    Layout after the plain part (lengths in metres divided by the workspace W):
    - uncovered points relative to the agent, (p_k - x) / W, zero for covered points [2P];
    - centroid relative to the agent / W [2] and its distance / W [1];
    - points newly covered by each action / P [A = 9 * K];
    - for each move, the points newly covered by at least one camera from its destination [9 * P];
    - for each move, whether it collides [9] and whether it is blocked by the workspace edge [9];
    - for each move, the distance from its destination to the nearest uncovered point / W (2 when
      none is left) [9] and the fraction of points uncovered within the sensing range h there [9];
    - steps taken / max_steps [1] and the fraction of targets still uncovered [1];
    - ``depth=2`` only (grid kinematics): for each action, the most points newly covered by it
      followed by the best second action / P [A] (a two-step look-ahead).
    - ``after=True`` only: for each action, the targets still uncovered after it (0/1) [A * P],
      then for each move, its destination relative to the agent / W [9 * 2].

    Grid kinematics: what a cell centre sees depends on the object only, so each instance keeps
    a lazily filled table of (cell, camera) views [B, C, K, P] per batch entry, keyed by the
    entry's object (``object_key``); rows follow their object when the batch is re-indexed, and only
    destinations not yet seen for that object are traced. Continuous kinematics: ``lookahead``
    (B * 45 steps). ``cache=False`` uses ``lookahead`` for grid too (the tests' reference).
    """

    def __init__(self, depth: int = 1, cache: bool = True, after: bool = False, shape: bool = True):
        self.depth = depth
        self.after = after
        self.shape = shape  # False: the plain part without (a, b, c)
        self.cache = cache
        self._key: torch.Tensor | None = None  # [B, 4] the object each table row belongs to (object_key)
        self._table: torch.Tensor | None = None  # [B, C, K, P] bool
        self._known: torch.Tensor | None = None  # [B, C] bool

    def __call__(self, world: World, state: State) -> torch.Tensor:
        c = world.config
        b, p = state.batch_size, c.n_points
        dt = world.dtype
        if self.depth > 1 and c.kinematics != "grid":
            raise ValueError("the two-step look-ahead observation needs grid kinematics")
        second = None
        if (self.cache or self.depth > 1) and c.kinematics == "grid":
            seen, collided, blocked, dest, second = self._grid_views(world, state)
        else:
            seen, collided, blocked, dest = _stepped_views(world, state)
        new_pts = seen & ~state.covered[:, None, None]  # [B, 9, K, P]
        uncovered = (~state.covered & state.targets).to(dt)  # [B, P]
        rel = (state.points - state.position[:, None]) / c.workspace * uncovered[..., None]  # [B, P, 2]
        centroid = (state.points.mean(1) - state.position) / c.workspace  # [B, 2]
        dist = torch.linalg.vector_norm(centroid, dim=-1, keepdim=True)  # [B, 1]
        gain = new_pts.sum(-1).reshape(b, -1).to(dt) / p  # [B, 9K]
        per_move = new_pts.any(2).reshape(b, -1).to(dt)  # [B, 9P]
        d = torch.linalg.vector_norm(state.points[:, None] - dest[:, :, None], dim=-1)  # [B, 9, P]
        far = torch.where(uncovered[:, None] > 0, d, torch.full_like(d, 2 * c.workspace))
        nearest = far.min(-1).values / c.workspace  # [B, 9]
        in_range = ((far <= c.range_m).to(dt) * uncovered[:, None]).sum(-1) / p  # [B, 9]
        t = (state.t.to(dt) / c.max_steps)[:, None]
        left = uncovered.sum(-1, keepdim=True) / p
        plain = world.observe(state) if self.shape else world.observe(state)[:, :-3]  # (a, b, c) last
        parts = [plain, rel.reshape(b, -1), centroid, dist, gain, per_move]
        parts += [collided.to(dt), blocked.to(dt), nearest, in_range, t, left]
        if self.depth > 1:
            # [B, 9, K, 1, 1, P] | [B, 9, 1, 9, K, P]: first action, then every second action
            both = (seen[:, :, :, None, None] | second[:, :, None]) & ~state.covered[:, None, None, None, None]
            parts.append(both.sum(-1).amax(dim=(3, 4)).reshape(b, -1).to(dt) / p)
        if self.after:
            left = (state.targets & ~state.covered)[:, None, None] & ~seen  # [B, 9, K, P] targets still open
            parts += [left.reshape(b, -1).to(dt), ((dest - state.position[:, None]) / c.workspace).reshape(b, -1)]
        return torch.cat(parts, dim=-1)

    def layout(self, world: World) -> dict[str, torch.Tensor]:
        """Where the state-wide and the per-action features sit in the observation.

        Returns a dict of index tensors: ``glob`` [G] (plain part, relative points, centroid, time,
        what is left) and ``act`` [A, F], for every action a = move * K + camera the indices of
        its own features (its gain, its move's per-point gain, collision, blocked, nearest and
        in-range entries, with ``depth=2`` its two-step gain, with ``after`` its afterstate
        entries), so a network can share weights across actions. With ``after`` also ``rel``
        [P, 2] (uncovered points relative to the agent), ``left`` [A, P] (targets uncovered
        after each action) and ``offset`` [A, 2] (where each action's move ends, relative).
        """
        c = world.config
        p, k, a, m = c.n_points, c.n_cameras, c.n_actions, N_MOVES
        plain = world.observation_size - (0 if self.shape else 3)
        rel_end = plain + 2 * p + 3
        gain, per_move = rel_end, rel_end + a
        flags = per_move + m * p  # collided, blocked, nearest, in_range: 9 each
        tail = flags + 4 * m  # t, left
        glob = torch.cat([torch.arange(rel_end), torch.tensor([tail, tail + 1])])
        act = torch.arange(a)
        move = act // k
        cols = [gain + act[:, None], per_move + move[:, None] * p + torch.arange(p)]
        cols += [flags + i * m + move[:, None] for i in range(4)]
        end = tail + 2
        if self.depth > 1:
            cols.append(end + act[:, None])
            end += a
        out = {"glob": glob}
        if self.after:
            out["rel"] = plain + torch.arange(2 * p).reshape(p, 2)
            out["left"] = end + act[:, None] * p + torch.arange(p)
            out["offset"] = end + a * p + move[:, None] * 2 + torch.arange(2)
            cols += [out["left"], out["offset"]]
        out["act"] = torch.cat(cols, 1)
        return out

    def _grid_views(self, world: World, state: State):
        """Views of each move's destination [B, 9, K, P] (and, depth 2, of each second move [B, 9, 9, K, P]);
        collided, blocked [B, 9]; destination positions [B, 9, 2]. SPEC §3-§4 grid rules."""
        rows = torch.arange(state.batch_size, device=world.device)
        blocked = world.move_blocked[state.cell]  # [B, 9] off the grid: stay
        collided, final = _grid_moves(world, state.free, state.cell)  # into the object: stay
        cells = final
        if self.depth > 1:
            _, final2 = _grid_moves(world, state.free.repeat_interleave(9, 0), final.reshape(-1))
            final2 = final2.reshape(-1, 9, 9)  # [B, 9, 9] cell after move 1 then move 2
            cells = torch.cat([final, final2.reshape(-1, 81)], 1)
        self._refresh(world, state)
        self._fill(world, state, rows, cells)
        seen = self._table[rows[:, None], final]
        second = self._table[rows[:, None, None], final2] if self.depth > 1 else None
        return seen, collided, blocked, world.cell_centres[final], second

    def _fill(self, world: World, state: State, rows: torch.Tensor, cells: torch.Tensor) -> None:
        """Trace every (entry, cell) of ``cells`` [B, M] not in the table yet, with every camera."""
        need = ~self._known[rows[:, None], cells]
        if not bool(need.any()):
            return
        n_cells, k = world.config.n_cells, world.config.n_cameras
        flat = torch.unique((rows[:, None] * n_cells + cells)[need])
        env, cell = flat // n_cells, flat % n_cells
        cams = torch.arange(k, device=world.device).repeat(env.numel())
        points = state.points[env].repeat_interleave(k, 0)
        seen = world.trace(points, world.cell_centres[cell].repeat_interleave(k, 0), cams)
        self._table[env, cell] = seen.reshape(env.numel(), k, -1)
        self._known[env, cell] = True

    def _refresh(self, world: World, state: State) -> None:
        """Re-key the table to ``state``'s objects: each row takes the old row of the same object, if any."""
        c = world.config
        b = state.batch_size
        key = object_key(state)
        fresh = self._key is None or self._key.device != key.device
        if fresh or b * self._key.shape[0] > 1 << 22:  # matching [B, B_old] would be too big: start afresh
            self._key = key
            self._table = torch.zeros(b, c.n_cells, c.n_cameras, c.n_points, dtype=torch.bool, device=world.device)
            self._known = torch.zeros(b, c.n_cells, dtype=torch.bool, device=world.device)
            return
        match = (key[:, None] == self._key[None]).all(-1)  # [B, B_old]
        has = match.any(1)
        src = match.to(torch.uint8).argmax(1)
        self._key = key
        self._table = self._table[src]
        self._known = self._known[src] & has[:, None]


def object_key(state: State) -> torch.Tensor:
    """A key [B, 4] that tells objects apart: (a, b, c) and a fixed weighted sum of the points (point
    objects can share their ``bell_equivalent``). Equal objects give equal keys (same arithmetic)."""
    p = state.points.flatten(1)
    weights = torch.arange(1, p.shape[1] + 1, dtype=p.dtype, device=p.device)
    return torch.cat([state.shape, (p * weights).sum(-1, keepdim=True)], -1)


def _grid_moves(world: World, free: torch.Tensor, cell: torch.Tensor):
    """``World.grid_moves`` from one cell per entry: collided [n, 9], the cell where each move ends [n, 9]."""
    collided, final = world.grid_moves(free, cell[:, None])
    return collided[:, 0], final[:, 0]


def _stepped_views(world: World, state: State):
    """``lookahead`` reshaped: seen [B, 9, K, P] (new coverage only), collided, blocked [B, 9], positions [B, 9, 2]."""
    c = world.config
    b, k = state.batch_size, c.n_cameras
    step = lookahead(world, state)
    seen = step.state.covered.reshape(b, N_MOVES, k, -1)
    collided = step.collided.reshape(b, N_MOVES, k)[:, :, 0]
    blocked = step.blocked.reshape(b, N_MOVES, k)[:, :, 0]
    return seen, collided, blocked, step.state.position.reshape(b, N_MOVES, k, 2)[:, :, 0]


BUILDERS: dict[str, Callable[[], Builder]] = {
    "plain": lambda: plain,
    "points": lambda: points,
    "rich": Rich,
    "rich2": lambda: Rich(depth=2),
    "after": lambda: Rich(after=True),
    "after_points": lambda: Rich(after=True, shape=False),
}


def get_builder(kind: str) -> Builder:
    """A new builder of kind ``kind`` (each holds its own cache); ValueError (one line) for an unknown one."""
    if kind not in BUILDERS:
        raise ValueError(f"unknown observation kind {kind!r} (known: {', '.join(BUILDERS)})")
    return BUILDERS[kind]()


def observation_size(world: World, kind: str) -> int:
    """Length D of the observation ``kind`` for this world."""
    # a probe object (the world's generator is not used)
    shape = world.fixed_inputs[:1] if world.fixed else ((world.shape_low + world.shape_high) / 2)[None]
    start = world.objects(shape)["free"].to(torch.long).argmax(1)
    return get_builder(kind)(world, world.reset(shapes=shape, start_cell=start)).shape[-1]


def observation_bounds(world: World, kind: str) -> tuple[torch.Tensor, torch.Tensor]:
    """(low, high) [D] that hold every observation ``kind`` of this world (a gymnasium ``Box``).

    The plain part is exact (``World.observation_bounds``). The features after it are offsets and
    distances over the workspace, gains and flags: all lie within r = 2 max(1, a_max / W), where
    a_max is the tallest object the world can draw (the points reach up to a).
    """
    low, high = world.observation_bounds()
    if kind == "after_points":  # its plain part leaves out (a, b, c), the last three entries
        low, high = low[:-3], high[:-3]
    size = observation_size(world, kind)
    a_max = float(world.shape_high[0])
    if world.fixed:
        a_max = max(a_max, float(world.fixed_shapes[:, 0].max()))
    r = 2 * max(1.0, a_max / world.config.workspace)
    extra = torch.full((size - low.numel(),), r, dtype=low.dtype, device=low.device)
    return torch.cat([low, -extra]), torch.cat([high, extra])
