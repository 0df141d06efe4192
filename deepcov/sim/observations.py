"""Every encoding of a state for a learner: the DQN's observations and the tabular state indices.

The world keeps only the dynamics; how a learner sees a state lives here. The observation
builders are functions ``(world, state) -> [B, D]`` float tensors, computed from the known
object and the current state only, so the greedy policy, the TorchRL and gymnasium
environments and the evaluation share one definition:

- ``plain``: pose, camera one-hot, coverage mask, (a, b, c) normalised; the baseline;
- ``points``: ``plain`` plus every boundary point relative to the agent, from the object's closed
  form (no ray tracing, no look-ahead): the cheapest observation that says where the object is;
- ``rich`` (``Rich``): ``plain`` plus what the world can compute from the object: the uncovered
  points relative to the agent, the centroid, and a one-step look-ahead of all 45 actions
  (points each action would newly cover, whether its move collides or is blocked, how far
  the uncovered points are from where it ends), honouring every rule of world.md §4.
- ``rich2``: ``rich`` plus a two-step look-ahead (grid kinematics only): for each action, the
  most points it and the best second action would newly cover.
- ``after``: ``rich`` plus each action's afterstate: which targets would still be uncovered after
  it, and where its move ends, so a network can read where the remaining points lie from there.
- ``after_points``: ``after`` without (a, b, c): the object is seen only through its points (relative
  to the agent) and the look-ahead, so one network serves any object (``deepcov.sim.objects``).

The ``rich`` layouts are built from named blocks (``Layout``) whose sizes give the offsets. The
tabular learner's indices: ``paper_index`` (the paper's state (cell, n_new, d̂), world.md §8) and
``exact_index`` (the exact MDP of fixed objects: object, cell, coverage mask).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import torch

from deepcov.sim.config import WorldConfig
from deepcov.sim.world import N_MOVES, State, World

Builder = Callable[[World, State], torch.Tensor]
DISTANCE_BIN_M = 0.5  # world.md §8: the paper's state rounds the distance to the centroid to multiples of this


# ----------------------------------------------------------------------------- the plain observation
def plain_size(config: WorldConfig) -> int:
    """Length of ``plain``: 2 + K + P + 3."""
    return 2 + config.n_cameras + config.n_points + 3


def scale_shape(world: World, shape: torch.Tensor) -> torch.Tensor:
    """(a, b, c) [..., 3] scaled so that the world's random ranges map to [0, 1]."""
    return (shape - world.shape_low) / (world.shape_high - world.shape_low).clamp_min(1e-9)


def plain(world: World, state: State) -> torch.Tensor:
    """The DQN's continuous observation [B, 2 + K + P + 3], every entry in [0, 1].

    Layout: position / workspace (x, y); one-hot of the last camera (all zeros after reset);
    coverage mask; (a, b, c) scaled so the random ranges map to [0, 1] (a fixed shape outside
    those ranges maps outside [0, 1]).
    """
    c = world.config
    pos = state.position / c.workspace
    cam = torch.nn.functional.one_hot(state.camera + 1, c.n_cameras + 1)[:, 1:]
    return torch.cat([pos, cam.to(world.dtype), state.covered.to(world.dtype), scale_shape(world, state.shape)], -1)


def plain_bounds(world: World) -> tuple[torch.Tensor, torch.Tensor]:
    """Exact (low, high) [D] of ``plain`` for this world's objects.

    Everything lies in [0, 1] except the scaled shape, which is widened to include every fixed
    shape of the config (these may lie outside the random ranges).
    """
    low = torch.zeros(plain_size(world.config), dtype=world.dtype, device=world.device)
    high = torch.ones_like(low)
    if world.fixed:
        scaled = scale_shape(world, world.fixed_shapes)
        low[-3:] = scaled.amin(0).clamp(max=0.0)
        high[-3:] = scaled.amax(0).clamp(min=1.0)
    return low, high


def points(world: World, state: State) -> torch.Tensor:
    """``plain`` plus the boundary points relative to the agent, (p_k - x) / W: [B, 2 + K + P + 3 + 2P]."""
    rel = (state.points - state.position[:, None]) / world.config.workspace
    return torch.cat([plain(world, state), rel.reshape(state.batch_size, -1)], dim=-1)


def point_layout(config: WorldConfig, kind: str) -> dict[str, torch.Tensor]:
    """Where ``plain`` and ``points`` keep what belongs to each boundary point, for a network that reads the
    points as a set: ``glob`` [2 + K + 3] (position, camera one-hot, scaled (a, b, c)), ``covered`` [P] (the
    coverage mask) and, for ``points``, ``rel`` [P, 2] (each point's offset from the agent)."""
    if kind not in ("plain", "points"):
        raise ValueError(f"observation {kind!r} has no per-point layout (plain or points)")
    k, p = config.n_cameras, config.n_points
    shape = 2 + k + p  # (a, b, c) follow the mask
    out = {
        "glob": torch.cat([torch.arange(2 + k), torch.arange(shape, shape + 3)]),
        "covered": torch.arange(2 + k, shape),
    }
    if kind == "points":
        out["rel"] = plain_size(config) + torch.arange(2 * p).reshape(p, 2)
    return out


# ----------------------------------------------------------------------------- tabular state indices
def n_distance_bins(config: WorldConfig) -> int:
    """|D̂|: multiples of DISTANCE_BIN_M up to ceil(sqrt(2) W) (world.md §8: 59 for W = 20)."""
    return int(math.ceil(math.sqrt(2) * config.workspace) / DISTANCE_BIN_M) + 1


def n_paper_states(config: WorldConfig) -> int:
    """Rows of the paper's state space: C * (P + 1) * |D̂| (70 800 for the paper's world)."""
    return config.n_cells * (config.n_points + 1) * n_distance_bins(config)


def paper_index(world: World, state: State) -> torch.Tensor:
    """The paper's state index (cell * (P + 1) + n_new) * |D̂| + d̂ (world.md §8). Returns [B] long."""
    bins = n_distance_bins(world.config)
    d = torch.linalg.vector_norm(state.position - state.points.mean(dim=1), dim=-1)
    d_hat = torch.round(d / DISTANCE_BIN_M).long().clamp_(0, bins - 1)
    return (state.cell * (world.config.n_points + 1) + state.n_new) * bins + d_hat


def n_exact_states(config: WorldConfig) -> int:
    """Rows of the exact state space of the config's fixed objects: F * C * 2**P."""
    return len(config.shapes or config.points or ()) * config.n_cells * 2**config.n_points


def exact_index(world: World, state: State, points: torch.Tensor | None = None) -> torch.Tensor:
    """Exact-MDP index ``(object * C + cell) * 2**P + mask`` [B] long, bit k of mask = point k covered.

    The object is ``state.object_id``; entries reset with explicit objects (id -1) are matched
    by their points against ``points`` [F, P, 2] (the training world's fixed objects). Raises
    ValueError for an object the table does not know.
    """
    c = world.config
    bits = (state.covered.long() << torch.arange(c.n_points, device=state.covered.device)).sum(-1)
    obj = state.object_id
    if bool((obj < 0).any()):
        known = points.to(state.points) if points is not None else state.points.new_zeros(0, c.n_points, 2)
        match = torch.isclose(state.points[:, None], known[None], rtol=0, atol=1e-4).flatten(2).all(-1)  # [B, F]
        if not bool(match.any(-1).all()):
            raise ValueError(f"the exact-state tabular policy only knows its {known.shape[0]} training objects")
        obj = torch.where(obj < 0, match.long().argmax(-1), obj)
    return (obj * c.n_cells + state.cell) * 2**c.n_points + bits


# ----------------------------------------------------------------------------- named blocks
class Layout:
    """An observation made of named blocks, in order; each block's size gives the next one's offset.

    blocks: (name, count, width): ``count`` rows of ``width`` features each, 1 row for a
    state-wide block, one per action (A) or per move (9) for a look-ahead block.
    """

    def __init__(self, blocks: list[tuple[str, int, int]]):
        self.blocks = blocks
        self.offsets: dict[str, int] = {}
        offset = 0
        for name, count, width in blocks:
            self.offsets[name] = offset
            offset += count * width
        self.size = offset
        self.shapes = {name: (count, width) for name, count, width in blocks}

    def index(self, name: str) -> torch.Tensor:
        """The columns of block ``name``: long [count, width]."""
        count, width = self.shapes[name]
        return self.offsets[name] + torch.arange(count * width).reshape(count, width)

    def concat(self, parts: dict[str, torch.Tensor]) -> torch.Tensor:
        """The observation [B, size] from one tensor [B, count * width] per block (sizes checked)."""
        for name, count, width in self.blocks:
            if parts[name].shape[-1] != count * width:
                raise ValueError(f"block {name}: {parts[name].shape[-1]} features, the layout says {count * width}")
        return torch.cat([parts[name] for name, _, _ in self.blocks], dim=-1)


def lookahead(world: World, state: State):
    """Every action tried from every entry: ``World.step`` on B * A copies (world.md §4-§7).

    Returns the Step with fields shaped [B * A, ...], entry b * A + a holding action a of env b.
    """
    b, a = state.batch_size, world.config.n_actions
    env = torch.arange(b, device=world.device).repeat_interleave(a)
    actions = torch.arange(a, device=world.device).repeat(b)
    return world.step(state.index(env), actions)


class Rich:
    """The ``rich`` builders: plain observation plus look-ahead features.

    The named blocks, in order (``blocks``; lengths in metres divided by the workspace W):
    - ``plain``: the plain observation [2 + K + P + 3];
    - ``rel``: uncovered points relative to the agent, (p_k - x) / W, zero for covered points [P x 2];
    - ``centroid``: the centroid relative to the agent / W [2]; ``centroid_dist``: its distance / W [1];
    - ``gain``: points newly covered by each action / P [A = 9 * K];
    - ``move_gain``: for each move, the points newly covered by at least one camera from its destination [9 x P];
    - ``collided``, ``blocked``: for each move, whether it collides, whether the workspace edge blocks it [9];
    - ``nearest``: for each move, the distance from its destination to the nearest uncovered point / W
      (2 when none is left) [9]; ``in_range``: the fraction of points uncovered within the range h there [9];
    - ``time``: steps taken / max_steps [1]; ``open``: the fraction of targets still uncovered [1];
    - ``gain2``, ``depth=2`` only (grid kinematics): for each action, the most points newly covered by it
      followed by the best second action / P [A] (a two-step look-ahead);
    - ``after=True`` only: ``open_after``, for each action the targets still uncovered after it (0/1)
      [A x P], then ``offset``, for each move its destination relative to the agent / W [9 x 2].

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
        parts = {
            "plain": plain(world, state) if self.shape else plain(world, state)[:, :-3],  # (a, b, c) last
            "rel": rel.reshape(b, -1),
            "centroid": centroid,
            "centroid_dist": dist,
            "gain": gain,
            "move_gain": per_move,
            "collided": collided.to(dt),
            "blocked": blocked.to(dt),
            "nearest": nearest,
            "in_range": in_range,
            "time": (state.t.to(dt) / c.max_steps)[:, None],
            "open": uncovered.sum(-1, keepdim=True) / p,
        }
        if self.depth > 1:
            # [B, 9, K, 1, 1, P] | [B, 9, 1, 9, K, P]: first action, then every second action
            both = (seen[:, :, :, None, None] | second[:, :, None]) & ~state.covered[:, None, None, None, None]
            parts["gain2"] = both.sum(-1).amax(dim=(3, 4)).reshape(b, -1).to(dt) / p
        if self.after:
            left = (state.targets & ~state.covered)[:, None, None] & ~seen  # [B, 9, K, P] targets still open
            parts["open_after"] = left.reshape(b, -1).to(dt)
            parts["offset"] = ((dest - state.position[:, None]) / c.workspace).reshape(b, -1)
        return self.blocks(world.config).concat(parts)

    def blocks(self, config: WorldConfig) -> Layout:
        """The named blocks of this builder's observation, in order (see the class docstring)."""
        p, a, m = config.n_points, config.n_actions, N_MOVES
        width = plain_size(config) - (0 if self.shape else 3)  # after_points leaves out (a, b, c)
        blocks = [("plain", 1, width), ("rel", p, 2), ("centroid", 1, 2), ("centroid_dist", 1, 1)]
        blocks += [("gain", a, 1), ("move_gain", m, p)]
        blocks += [(name, m, 1) for name in ("collided", "blocked", "nearest", "in_range")]
        blocks += [("time", 1, 1), ("open", 1, 1)]
        if self.depth > 1:
            blocks.append(("gain2", a, 1))
        if self.after:
            blocks += [("open_after", a, p), ("offset", m, 2)]
        return Layout(blocks)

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
        blocks = self.blocks(c)
        move = torch.arange(c.n_actions) // c.n_cameras  # the move of each action

        def per_action(name: str) -> torch.Tensor:  # [A, width]: a per-move block read at each action's move
            cols = blocks.index(name)
            return cols if cols.shape[0] == c.n_actions else cols[move]

        state_wide = ("plain", "rel", "centroid", "centroid_dist", "time", "open")
        glob = torch.cat([blocks.index(name).flatten() for name in state_wide])
        own = ["gain", "move_gain", "collided", "blocked", "nearest", "in_range"] + ["gain2"] * (self.depth > 1)
        out = {"glob": glob}
        if self.after:
            out.update(rel=blocks.index("rel"), left=per_action("open_after"), offset=per_action("offset"))
            own += ["open_after", "offset"]
        out["act"] = torch.cat([per_action(name) for name in own], 1)
        return out

    def column_codes(self, world: World) -> dict[str, torch.Tensor]:
        """Which columns hold 0/1 flags and which small counts over a denominator (``column_codes``)."""
        c = world.config
        blocks = self.blocks(c)

        def cols(*names: str) -> torch.Tensor:
            return torch.cat([blocks.index(name).flatten() for name in names if name in blocks.shapes])

        bits = [plain_codes(world)["bits"], cols("move_gain", "collided", "blocked", "open_after")]
        counts = [(cols("gain", "in_range", "open", "gain2"), c.n_points)]  # points / P
        if c.max_steps <= 255:
            counts.append((cols("time"), c.max_steps))
        return _codes(bits, counts)

    def _grid_views(self, world: World, state: State):
        """Views of each move's destination [B, 9, K, P] (and, depth 2, of each second move [B, 9, 9, K, P]);
        collided, blocked [B, 9]; destination positions [B, 9, 2]. world.md §3-§4 grid rules."""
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


def plain_codes(world: World) -> dict[str, torch.Tensor]:
    """``World.observe``'s 0/1 columns: the camera one-hot and the coverage mask."""
    c = world.config
    return _codes([torch.arange(2, 2 + c.n_cameras + c.n_points)], [])


def _codes(bits: list[torch.Tensor], counts: list[tuple[torch.Tensor, int]]) -> dict[str, torch.Tensor]:
    dens = [torch.full((len(idx),), float(d)) for idx, d in counts]
    return dict(
        bits=torch.cat(bits),
        counts=torch.cat([idx for idx, _ in counts]) if counts else torch.zeros(0, dtype=torch.long),
        denominators=torch.cat(dens) if dens else torch.zeros(0),
    )


def column_codes(world: World, kind: str) -> dict[str, torch.Tensor]:
    """How the columns of observation ``kind`` can be stored exactly (``deepcov.learners.dqn.replay``).

    ``bits`` [Nb]: columns that are always 0 or 1; ``counts`` [Nc] with ``denominators`` [Nc]:
    columns k / d for an integer 0 <= k <= 255, computed by the builder as ``k.to(dtype) / d``.
    Every other column is a real number. A kind that declares nothing stores every column as it is.
    """
    builder = get_builder(kind)
    if hasattr(builder, "column_codes"):
        return builder.column_codes(world)
    if kind in ("plain", "points"):  # points: plain's columns first, then real coordinates
        return plain_codes(world)
    return _codes([torch.zeros(0, dtype=torch.long)], [])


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

    The plain part is exact (``plain_bounds``). The features after it are offsets and
    distances over the workspace, gains and flags: all lie within r = 2 max(1, a_max / W), where
    a_max is the tallest object the world can draw (the points reach up to a).
    """
    low, high = plain_bounds(world)
    if kind == "after_points":  # its plain part leaves out (a, b, c), the last three entries
        low, high = low[:-3], high[:-3]
    size = observation_size(world, kind)
    a_max = float(world.shape_high[0])
    if world.fixed:
        a_max = max(a_max, float(world.fixed_shapes[:, 0].max()))
    r = 2 * max(1.0, a_max / world.config.workspace)
    extra = torch.full((size - low.numel(),), r, dtype=low.dtype, device=low.device)
    return torch.cat([low, -extra]), torch.cat([high, extra])
