"""The batched coverage world: state, masked reset and step (world.md §1-§8).

``World`` holds only constants (the config, the camera's rays, the cell centres, the
tables of fixed objects) and a random generator; every episode datum lives in a
``State`` whose tensors share a leading batch dimension B. ``reset`` and ``step`` return
new states and never modify their inputs, so the same code serves 1 or 65 536
environments, on CPU or CUDA. The gymnasium and TorchRL adapters in ``deepcov.envs``
only translate this API.
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass

import torch

from deepcov.sim import geometry, objects
from deepcov.sim.config import WorldConfig
from deepcov.sim.interface import ConfiguredWorld, return_bound
from deepcov.util.limits import check_memory

# world.md §4: move 0 stays, move m = 1..8 heads (m - 1) * 45 degrees; grid offsets in cells.
MOVE_OFFSETS = ((0, 0), (1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1))
N_MOVES = len(MOVE_OFFSETS)
TRACE_CHUNK = 4096  # views traced at once (bounds temporaries, not a loop over environments)


def coverable_points(table: torch.Tensor, free: torch.Tensor) -> torch.Tensor:
    """The coverable-points rule (world.md §7): points some free cell centre covers with some camera.

    table [n, C, K, P] (``World.visibility_table``), free [n, C] -> bool [n, P]. Every other
    notion of "coverable" (targets, the oracle, validation sets, drawings) goes through this.
    """
    return (table & free[:, :, None, None]).any(dim=(1, 2))


def missing_points(cover: torch.Tensor) -> dict[int, list[int]]:
    """Object index -> the indices of its points ``cover`` [n, P] marks uncoverable (objects that have some)."""
    return {i: ks for i, row in enumerate(cover.tolist()) if (ks := [k for k, ok in enumerate(row) if not ok])}


def warn_uncoverable(given, cover: torch.Tensor, stacklevel: int = 3) -> None:
    """The one warning for objects with uncoverable points (``cover`` [n, P] False), if any.

    given: the objects as bells (a, b, c) [n, 3] or boundary points [n, P, 2] (``World.as_objects``).
    """
    missing = missing_points(cover)
    if not missing:
        return
    given = torch.as_tensor(given)

    def name(i: int) -> str:
        values = tuple(round(v, 3) for v in given[i].reshape(-1).tolist())
        return f"object {i} {values}" if given.ndim == 2 else f"object {i} (points from {values[:2]})"

    shown = "; ".join(f"{name(i)}: points {ks}" for i, ks in list(missing.items())[:5])
    more = f" (and {len(missing) - 5} more objects)" if len(missing) > 5 else ""
    warnings.warn(
        f"points that cannot be covered from any free cell, left out of the targets: {shown}{more}",
        stacklevel=stacklevel,
    )


# The State fields that describe the object (the rest describe the agent and the episode).
OBJECT_FIELDS = frozenset({"shape", "points", "normals", "offsets", "free", "targets", "object_id"})


def bytes_per_env(config: WorldConfig) -> int:
    """About the peak memory of one environment's reset and step, bytes (measured: 32 kB each at batch 65 536
    with the paper's settings in float32; the bell's arc-length samples dominate)."""
    itemsize = 8 if config.dtype == "float64" else 4
    return 4 * itemsize * (config.n_samples + config.n_cells * config.n_points)


@dataclass(frozen=True)
class State:
    """Everything that changes between episodes and steps; every field is [B, ...]."""

    shape: torch.Tensor  # [B, 3] (a, b, c): the bell's, or ``objects.bell_equivalent`` of any other object
    points: torch.Tensor  # [B, P, 2] boundary points, metres: the object itself
    normals: torch.Tensor  # [B, H, 2] hull half-planes (world.md §3)
    offsets: torch.Tensor  # [B, H]
    free: torch.Tensor  # [B, C] bool, cell centre outside the hull
    targets: torch.Tensor  # [B, P] bool, points that must be covered
    object_id: torch.Tensor  # [B] long, index into the world's fixed shapes, -1 for random
    position: torch.Tensor  # [B, 2] metres
    cell: torch.Tensor  # [B] long, cell containing the position (i + grid * j)
    camera: torch.Tensor  # [B] long, camera of the last action, -1 after reset
    covered: torch.Tensor  # [B, P] bool
    n_new: torch.Tensor  # [B] long, points covered for the first time by the last step
    t: torch.Tensor  # [B] long, steps taken

    @property
    def batch_size(self) -> int:
        return self.shape.shape[0]

    def replace(self, **changes) -> State:
        return dataclasses.replace(self, **changes)

    def index(self, idx: torch.Tensor) -> State:
        """The sub-batch at indices ``idx`` [n]."""
        return type(self)(**{f.name: getattr(self, f.name)[idx] for f in dataclasses.fields(self)})

    def scatter(self, idx: torch.Tensor, sub: State, skip: frozenset[str] = frozenset()) -> State:
        """A copy with entries ``idx`` replaced by the sub-batch ``sub``; fields named in
        ``skip`` (equal in both by construction) are shared with ``self``, not copied."""
        fields = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        return type(self)(**{k: v if k in skip else v.index_copy(0, idx, getattr(sub, k)) for k, v in fields.items()})

    def to(self, device) -> State:
        return type(self)(**{f.name: getattr(self, f.name).to(device) for f in dataclasses.fields(self)})


@dataclass(frozen=True)
class Step:
    """The outcome of one step; every field is [B] unless noted."""

    state: State
    reward: torch.Tensor  # float
    terminated: torch.Tensor  # bool, every target covered
    truncated: torch.Tensor  # bool, max_steps reached without termination
    collided: torch.Tensor  # bool, the move's destination was in the object
    blocked: torch.Tensor  # bool, the move would have left the workspace
    seen: torch.Tensor  # [B, P] bool, the points this step's view covered (new or not): no need to trace again

    @property
    def done(self) -> torch.Tensor:
        return self.terminated | self.truncated


class World(ConfiguredWorld):
    """Constants of the coverage world and its pure batched dynamics.

    config: the world settings; device: where every tensor lives; seed: seeds the
    world's generator, which draws objects and start cells.
    """

    def __init__(
        self,
        config: WorldConfig | None = None,
        device: str | torch.device = "cpu",
        seed: int | None = None,
        compile: bool = False,
    ):
        self.config = config = config or WorldConfig()
        # torch.compile fuses the ray tracer (about 2x on a CPU; the first call compiles for
        # 10-30 s). Dynamic shapes: one compiled kernel serves every number of views.
        self._visible = torch.compile(geometry.visible_local, dynamic=True) if compile else geometry.visible_local
        # Object generation (a reset's cost) is fused too: about 1.4x on a CPU.
        self._geometry = torch.compile(geometry.object_geometry, dynamic=True) if compile else geometry.object_geometry
        self._points_geometry = (
            torch.compile(geometry.points_geometry, dynamic=True) if compile else geometry.points_geometry
        )
        self.device = torch.device(device)
        self.dtype = getattr(torch, config.dtype)
        self.generator = torch.Generator(device=self.device)
        self.seed(seed)
        kw = dict(dtype=self.dtype, device=self.device)
        self.camera_deg = torch.tensor(config.cameras_deg, **kw)  # [K]
        self.camera_theta = torch.deg2rad(self.camera_deg)  # [K] radians
        self.ray_offsets = geometry.ray_offsets(config.fov_deg, config.range_m, config.n_rays, **kw)  # [R]
        g = config.grid
        ij = torch.stack(torch.meshgrid(torch.arange(g), torch.arange(g), indexing="xy"), -1).reshape(-1, 2)
        self.cell_ij = ij.to(self.device)  # [C, 2] (i, j) with cell = i + grid * j
        self.cell_centres = (self.cell_ij.to(self.dtype) + 0.5) * config.cell_size  # [C, 2]
        self.move_offsets = torch.tensor(MOVE_OFFSETS, device=self.device)  # [9, 2]
        # Grid kinematics as a table: destination cell of every (cell, move), blocked moves stay.
        ij = self.cell_ij[:, None, :] + self.move_offsets[None]  # [C, 9, 2]
        self.move_blocked = ((ij < 0) | (ij >= g)).any(-1)  # [C, 9]
        own = torch.arange(g * g, device=self.device)[:, None].expand(-1, N_MOVES)
        self.move_dest = torch.where(self.move_blocked, own, ij[..., 0] + g * ij[..., 1])  # [C, 9]
        headings = torch.deg2rad(torch.arange(N_MOVES - 1, **kw) * 45.0)
        step = config.step_m * torch.stack([torch.cos(headings), torch.sin(headings)], -1)
        self.move_steps = torch.cat([torch.zeros(1, 2, **kw), step])  # [9, 2] continuous moves
        lo_hi = torch.tensor([config.shape_ranges.a, config.shape_ranges.b, config.shape_ranges.c], **kw)
        self.shape_low, self.shape_high = lo_hi[:, 0], lo_hi[:, 1]  # [3]
        self._init_fixed_objects()

    # ------------------------------------------------------------------ objects
    def seed(self, seed: int | None) -> None:
        if seed is None:
            self.generator.seed()
        else:
            self.generator.manual_seed(int(seed))

    @property
    def fixed(self) -> bool:
        """True when objects come from the config's fixed list (stepping by table lookup)."""
        return self.config.fixed

    def _init_fixed_objects(self) -> None:
        if not self.fixed:
            return
        given = self.config.shapes if self.config.shapes is not None else self.config.points
        inputs = torch.tensor(given, dtype=self.dtype, device=self.device)
        obj = self.objects(inputs)
        self.fixed_inputs = inputs  # [F, 3] bells or [F, P, 2] points: how the config gives them
        self.fixed_shapes = obj["shape"]  # [F, 3]
        self.fixed_objects = obj
        # world.md §7: the visibility of every (cell, camera) pair, computed once.
        self.fixed_table = self.visibility_table(obj["points"])  # [F, C, K, P]
        self.fixed_table_flat = self.fixed_table.reshape(-1, self.config.n_points)  # [F * C * K, P]
        self.fixed_coverable = coverable_points(self.fixed_table, obj["free"])  # [F, P]
        warn_uncoverable(inputs, self.fixed_coverable, stacklevel=4)

    def as_objects(self, given) -> torch.Tensor:
        """A batch of objects in this world's dtype and device: bells (a, b, c) [n, 3] or boundary
        points [n, P, 2]; one object ([3] or [P, 2], any array-like) becomes a batch of one."""
        t = torch.as_tensor(given).to(dtype=self.dtype, device=self.device)
        if t.ndim == 1 or (t.ndim == 2 and t.shape[-1] == 2 and t.shape[0] == self.config.n_points):
            t = t[None]
        if not ((t.ndim == 2 and t.shape[1] == 3) or (t.ndim == 3 and t.shape[1:] == (self.config.n_points, 2))):
            raise ValueError(f"objects must be (a, b, c) [n, 3] or points [n, {self.config.n_points}, 2]")
        return t

    def describe_object(self, given) -> str:
        """A short name of one object for messages: its (a, b, c), or its first point for point objects."""
        t = torch.as_tensor(given).reshape(-1).tolist()
        if len(t) == 3:
            return "object (" + ", ".join(f"{v:g}" for v in t) + ")"
        return f"object with points ({t[0]:g}, {t[1]:g}), ..."

    def objects(self, given: torch.Tensor, shape: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
        """Shape, points, hull and free cells of objects (world.md §2, §3).

        given: bells (a, b, c) [n, 3] or boundary points [n, P, 2] (see ``as_objects``; points are
        assumed valid, ``objects.check_points``). shape: the (a, b, c) to record for point objects
        (default ``objects.bell_equivalent``).
        """
        c = self.config
        if given.ndim == 2:
            points, normals, offsets, free = self._geometry(
                given, self.cell_centres, c.n_points, c.n_samples, c.workspace
            )
            return dict(shape=given, points=points, normals=normals, offsets=offsets, free=free)
        normals, offsets, free = self._points_geometry(given, self.cell_centres)
        shape = objects.bell_equivalent(given, c.shape_ranges) if shape is None else shape
        return dict(shape=shape, points=given, normals=normals, offsets=offsets, free=free)

    def sample_objects(self, n: int) -> dict[str, torch.Tensor]:
        """n random objects from the config's family mix (``objects.draw``; bells only: ``sample_shapes``)."""
        if self.config.bells_only:
            return self.objects(self.sample_shapes(n))
        shape, points, _ = objects.draw(self.config, n, self.generator, self.dtype, self.device, self.cell_centres)
        return self.objects(points, shape=shape)

    def sample_shapes(self, n: int) -> torch.Tensor:
        """n random objects, uniform in the config's ranges (world.md §2). Returns [n, 3]."""
        u = torch.rand(n, 3, generator=self.generator, dtype=self.dtype, device=self.device)
        return self.shape_low + (self.shape_high - self.shape_low) * u

    def visibility_table(self, points: torch.Tensor, chunk: int = 128) -> torch.Tensor:
        """Points covered from every cell centre with every camera (world.md §6).

        points: [n, P, 2]. Returns bool [n, C, K, P]. Colliding cells are included: the
        table says what would be seen from the centre, whether or not it can be reached.
        """
        n, p = points.shape[:2]
        cells, cams = self.cell_centres.shape[0], self.camera_deg.shape[0]
        out = []
        for start in range(0, n, chunk):  # chunks bound the memory, not a loop over envs
            pts = points[start : start + chunk]
            m = pts.shape[0]
            views = m * cells * cams
            view_points = pts[:, None, None].expand(m, cells, cams, p, 2).reshape(views, p, 2)
            pos = self.cell_centres[None, :, None].expand(m, cells, cams, 2).reshape(views, 2)
            cam = torch.arange(cams, device=self.device).repeat(m * cells)
            seen = self.trace(view_points, pos, cam)
            out.append(seen.reshape(m, cells, cams, p))
        return torch.cat(out) if out else torch.zeros(0, cells, cams, p, dtype=torch.bool, device=self.device)

    def coverable(self, points: torch.Tensor, free: torch.Tensor) -> torch.Tensor:
        """``coverable_points`` of objects with ``points`` [n, P, 2] and ``free`` cells [n, C] -> bool [n, P]."""
        return coverable_points(self.visibility_table(points), free)

    def trace(self, points: torch.Tensor, position: torch.Tensor, camera: torch.Tensor) -> torch.Tensor:
        """Points covered from one view per entry. points [B, P, 2], position [B, 2], camera [B] -> bool [B, P]."""
        return self.trace_at(points, position, self.camera_theta[camera])

    def trace_at(self, points: torch.Tensor, position: torch.Tensor, theta: torch.Tensor) -> torch.Tensor:
        """``trace`` at any camera angle ``theta`` [B] (radians), not only the world's cameras'."""
        c = self.config
        return geometry.covered_points(
            points, position, theta, c.fov_deg, c.range_m, self.ray_offsets, visible=self._visible_chunked
        )

    def _visible_chunked(self, lx: torch.Tensor, ly: torch.Tensor, *args) -> torch.Tensor:
        """``geometry.visible_local`` of camera-frame points [n, P], in chunks of TRACE_CHUNK views
        (they keep the [chunk, R, P] temporaries in cache), compiled with ``compile=True``."""
        chunks = range(0, lx.shape[0], TRACE_CHUNK)
        return torch.cat([self._visible(lx[i : i + TRACE_CHUNK], ly[i : i + TRACE_CHUNK], *args) for i in chunks])

    # ------------------------------------------------------------------ reset
    def reset(
        self,
        state: State | None = None,
        mask: torch.Tensor | None = None,
        *,
        batch_size: int | None = None,
        shapes: torch.Tensor | None = None,
        start_cell: torch.Tensor | None = None,
    ) -> State:
        """A new state, or ``state`` with the entries under ``mask`` [B] re-drawn.

        shapes and start_cell [n] (n = number of re-drawn entries) fix the objects and start
        cells instead of drawing them: shapes are bells (a, b, c) [n, 3] or boundary points
        [n, P, 2] (``as_objects``); a given start cell must be free.
        """
        if state is None:
            if batch_size is None:
                batch_size = self.as_objects(shapes).shape[0] if shapes is not None else 1
            return self._fresh(batch_size, shapes, start_cell)
        if mask is None:
            return self._fresh(state.batch_size, shapes, start_cell)
        idx = mask.nonzero().squeeze(1)  # the one host sync of a masked reset
        if idx.numel() == 0:
            return state
        # One fixed object: every entry holds the same object, so its tensors need no copy.
        same = OBJECT_FIELDS if self.fixed and self.fixed_shapes.shape[0] == 1 else frozenset()
        return state.scatter(idx, self._fresh(idx.numel(), shapes, start_cell), skip=same)

    def _fresh(self, n: int, shapes: torch.Tensor | None, start_cell: torch.Tensor | None) -> State:
        check_memory(n * bytes_per_env(self.config), f"a batch of {n} environments", self.device)
        kw = dict(device=self.device)
        if shapes is not None:
            shapes = self.as_objects(shapes)
            if shapes.shape[0] != n:
                raise ValueError(f"{shapes.shape[0]} objects given for {n} entries")
        if shapes is not None and self.fixed:
            # A fixed world steps by table lookup: a given object must be one of its objects.
            fixed = self.fixed_inputs
            same_kind = shapes.ndim == fixed.ndim
            close = torch.isclose(shapes[:, None], fixed[None], rtol=0, atol=1e-6) if same_kind else None
            match = close.flatten(2).all(-1) if same_kind else torch.zeros(n, 1, dtype=torch.bool)  # [n, F]
            if not bool(match.any(-1).all()):
                raise ValueError("a given object is not one of the fixed objects (use a world with random objects)")
            object_id = match.to(torch.int8).argmax(-1)
            obj = {k: v[object_id] for k, v in self.fixed_objects.items()}
            targets = self.fixed_coverable[object_id]
        elif shapes is not None:
            obj = self.objects(shapes)
            object_id = torch.full((n,), -1, dtype=torch.long, **kw)
            # world.md §7: a user-given object's targets are its coverable points.
            targets = self.coverable(obj["points"], obj["free"])
        elif self.fixed:
            object_id = torch.randint(self.fixed_shapes.shape[0], (n,), generator=self.generator, **kw)
            obj = {k: v[object_id] for k, v in self.fixed_objects.items()}
            targets = self.fixed_coverable[object_id]
        else:
            obj = self.sample_objects(n)
            object_id = torch.full((n,), -1, dtype=torch.long, **kw)
            targets = torch.ones(n, self.config.n_points, dtype=torch.bool, **kw)
        free = obj["free"]
        if start_cell is None:
            # world.md §4: uniform among free cells (an object covering every cell cannot be drawn).
            # The argmax of iid uniforms over the free cells is uniform among them.
            u = torch.rand(free.shape, generator=self.generator, dtype=self.dtype, device=self.device)
            cell = u.masked_fill_(~free, -1.0).argmax(-1)
        else:
            cell = torch.as_tensor(start_cell, dtype=torch.long, device=self.device).reshape(n)
            if not bool(free.gather(1, cell[:, None]).all()):
                raise ValueError("a start cell collides with the object")
        return State(
            shape=obj["shape"],
            points=obj["points"],
            normals=obj["normals"],
            offsets=obj["offsets"],
            free=free,
            targets=targets,
            object_id=object_id,
            position=self.cell_centres[cell],
            cell=cell,
            camera=torch.full((n,), -1, dtype=torch.long, **kw),
            covered=torch.zeros(n, self.config.n_points, dtype=torch.bool, **kw),  # world.md §7
            n_new=torch.zeros(n, dtype=torch.long, **kw),
            t=torch.zeros(n, dtype=torch.long, **kw),
        )

    # ------------------------------------------------------------------ step
    def step(self, state: State, action: torch.Tensor) -> Step:
        """Apply actions [B] (move * K + camera, world.md §4) and score them (world.md §7)."""
        c = self.config
        action = action.to(device=self.device, dtype=torch.long).reshape(-1)
        move, camera = action // c.n_cameras, action % c.n_cameras
        if c.kinematics == "grid":
            # index_select, not advanced indexing: several times faster on a CPU.
            cell_move = state.cell * N_MOVES + move
            blocked = self.move_blocked.view(-1).index_select(0, cell_move)
            dest = self.move_dest.view(-1).index_select(0, cell_move)
            collided = ~state.free.gather(1, dest[:, None]).squeeze(1)
            cell = torch.where(collided, state.cell, dest)
            position = self.cell_centres.index_select(0, cell)
        else:  # world.md §4 option: eq. 14 exactly
            dest = state.position + self.move_steps[move]
            blocked = ((dest < 0) | (dest > c.workspace)).any(-1)
            dest = torch.where(blocked[:, None], state.position, dest)
            collided = geometry.collides(dest, state.normals, state.offsets)
            position = torch.where(collided[:, None], state.position, dest)
            cell = self.cell_of(position)
        seen = self._seen(state, position, cell, camera)
        return self.scored(state, seen, collided, blocked, position=position, cell=cell, camera=camera)

    def scored(self, state: State, seen, collided, blocked, **pose) -> Step:
        """A step's outcome from what its move did (``collided``, ``blocked`` [B]) and what its view saw (``seen``
        [B, P]): the coverage, the reward and the flags of world.md §7; ``pose``: the state's new fields (position,
        cell, camera, and any a world adds). Every world of this module scores its steps here."""
        c = self.config
        newly = seen & ~state.covered
        covered = state.covered | seen
        # Reductions over P as uint8 views of the bool masks: faster than bool reductions.
        n_new = newly.view(torch.uint8).sum(-1)
        reward = c.w3 * n_new.to(self.dtype) - c.w2 * collided.to(self.dtype) - c.w1
        t = state.t + 1
        terminated = (covered >= state.targets).view(torch.uint8).amin(-1).bool()  # every target covered
        truncated = (t >= c.max_steps) & ~terminated
        new = state.replace(covered=covered, n_new=n_new, t=t, **pose)
        return Step(new, reward, terminated, truncated, collided, blocked, seen)

    def _seen(self, state: State, position: torch.Tensor, cell: torch.Tensor, camera: torch.Tensor) -> torch.Tensor:
        if self.fixed and self.config.kinematics == "grid":  # world.md §7: a lookup in the cached table
            cells, cams = self.config.n_cells, self.config.n_cameras
            return self.fixed_table_flat.index_select(0, (state.object_id * cells + cell) * cams + camera)
        return self.trace(state.points, position, camera)

    def grid_moves(self, free: torch.Tensor, cell: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Every move from cells ``cell`` [n, M] of objects with free cells ``free`` [n, C] (world.md §4).

        Returns collided [n, M, 9] and the cell where each move ends [n, M, 9]: a move off the
        grid or into the object stays. ``step`` applies the same rule to one move per entry.
        """
        dest = self.move_dest[cell]  # [n, M, 9], off the grid: the own cell
        collided = ~free.gather(1, dest.flatten(1)).view_as(dest)
        return collided, torch.where(collided, cell[..., None], dest)

    def lattice_moves(self, obj: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """Every move from every cell of objects ``obj`` (``objects``' dict): collided [n, C, 9] and the cell each
        ends in [n, C, 9] (``grid_moves`` of all cells; the continuous-action world checks the moves' segments)."""
        free = obj["free"]
        cells = torch.arange(free.shape[1], device=free.device).expand(free.shape[0], -1)
        return self.grid_moves(free, cells)

    def next_cells(self, free: torch.Tensor) -> torch.Tensor:
        """The cell each move leads to from every cell (``grid_moves`` of all cells). free [n, C] -> long [n, C, 9]."""
        cells = torch.arange(free.shape[1], device=free.device).expand(free.shape[0], -1)
        return self.grid_moves(free, cells)[1]

    def reachable_cells(self, free: torch.Tensor, start: torch.Tensor) -> torch.Tensor:
        """Cells the agent can reach from ``start`` [n] by grid moves (world.md §4), free [n, C] -> bool [n, C].

        A flood fill over ``next_cells``: a start in a pocket walled in by the object and the
        workspace edge reaches only the pocket. Every reached cell is free.
        """
        n, cells = free.shape
        final = self.next_cells(free).flatten(1)  # [n, C * 9]
        reach = torch.zeros(n, cells, dtype=torch.uint8, device=free.device)
        reach[torch.arange(n, device=free.device), start] = 1
        while True:  # at most C rounds; a handful in practice
            grown = reach.scatter_reduce(1, final, reach.repeat_interleave(9, dim=1), "amax")
            if torch.equal(grown, reach):
                return reach.bool()
            reach = grown

    def fraction_covered(self, state: State) -> torch.Tensor:
        """[B]: the share of the episode's target points covered so far."""
        seen = (state.covered & state.targets).sum(-1)
        return seen.to(self.dtype) / state.targets.sum(-1).clamp(min=1).to(self.dtype)

    def return_bound(self, state: State) -> torch.Tensor:
        """float64 [B]: at most the return still to come (``deepcov.sim.interface.return_bound``)."""
        return return_bound(self.config, (state.targets & ~state.covered).sum(-1))

    def cell_of(self, position: torch.Tensor) -> torch.Tensor:
        """Index of the cell containing each position [B, 2] -> [B] (boundaries to the upper cell, clamped)."""
        g = self.config.grid
        ij = torch.floor(position / self.config.cell_size).long().clamp_(0, g - 1)
        return ij[..., 0] + g * ij[..., 1]
