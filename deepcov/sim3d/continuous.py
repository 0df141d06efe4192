"""The 3D world with continuous actions (continuous3d.md): any displacement in a cube, any pan and tilt change.

``ContinuousWorld3D`` is ``World3D`` (its scenes, targets, free-cell rule, rewards and episodes) with another
action set. An action is six floats: a displacement (dx, dy, dz) in [-s, s]^3 metres (s the cell size), a pan
change in [-p, p] degrees (p = 360 / pan_steps, one lattice pan step), a tilt change in [-t, t] degrees (t the
spacing of the tilt levels), and a zoom coordinate in [0, n_zooms - 1] whose nearest level is the zoom used.
A move whose segment crosses a triangle, or whose end is nearer the mesh than the clearance or inside it, is
not made and costs w2; one that would leave the box the lattice's cells fill (the workspace) is not made
(world3d.md §4's rules at any point).
What the new pose sees is traced there (``camera.in_view`` and ``tracer.segments_blocked``, the functions the
visibility tables are built from), not read from the tables.

A lattice action (long [B], ``World3D.decode_action``'s order) is the continuous action it stands for (its
move times s, its pan and tilt change as one step or level, its zoom level), so lattice plans replay here.
The state keeps the true pose and, in ``State3D``'s fields, the nearest lattice pose, so that the look-ahead
observation and the planners (which read the tables there) run on it unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from deepcov.sim3d import camera, tracer
from deepcov.sim3d.config import MOVES, PAN_CHANGES, TILT_CHANGES, World3DConfig
from deepcov.sim3d.scene import SURFACE_OFFSET, Scene
from deepcov.sim3d.world import Pose, State3D, World3D, pack

ACTION_NAMES = ("dx", "dy", "dz", "pan", "tilt", "zoom")  # metres, metres, metres, degrees, degrees, level
OFFSET_FEATURES = ("dx", "dy", "dz", "pan", "tilt")  # the true pose less the nearest lattice pose, in steps
EPS = 1e-6  # metres: a destination this far beyond the workspace's face still lies in it (rounding)


@dataclass(frozen=True)
class ContinuousState3D(State3D):
    """``State3D`` (its cell, pan and tilt the lattice pose nearest the true one; its zoom the true level) and
    the true pose: ``position`` [B, 3] metres, ``pan_deg`` [B] in [0, 360), ``tilt_deg`` [B] degrees up."""

    position: torch.Tensor
    pan_deg: torch.Tensor
    tilt_deg: torch.Tensor


def tilt_step(config: World3DConfig) -> float:
    """The spacing of the tilt levels; ValueError (one line) unless they are at least two and evenly spaced (a
    tilt change of one spacing is then one lattice level everywhere)."""
    t = config.tilts_deg
    gaps = [b - a for a, b in zip(t, t[1:], strict=False)]
    if not gaps or max(gaps) - min(gaps) > 1e-9:
        raise ValueError(f"tilts_deg {list(t)}: the continuous 3D world needs two or more evenly spaced tilt levels")
    return gaps[0]


class ContinuousWorld3D(World3D):
    """``World3D`` with continuous actions (module docstring); the same constructor."""

    action_shape = (6,)
    action_names = ACTION_NAMES
    lattice_action_shape = ()  # its lattice's long actions [B]: what search at decision time plans in

    def __init__(self, config: World3DConfig, scenes: list[Scene], device=None, seed: int | None = None):
        self.pan_step, self.tilt_step = 360.0 / config.pan_steps, tilt_step(config)  # refused before any table
        super().__init__(config, scenes, device, seed)
        c, s, kw = config, config.cell, dict(dtype=torch.float32, device=self.device)
        self.action_low = torch.tensor([-s, -s, -s, -self.pan_step, -self.tilt_step, 0.0], **kw)
        self.action_high = torch.tensor([s, s, s, self.pan_step, self.tilt_step, c.n_zooms - 1.0], **kw)
        self.tilts = torch.tensor(c.tilts_deg, **kw)
        # the box the lattice's cells fill (the workspace, less what is left of a cell at its far faces)
        low = torch.tensor([-c.half_width, -c.half_width, 0.0], **kw)
        self.workspace_low = low - EPS
        self.workspace_high = low + torch.tensor(c.lattice, **kw) * s + EPS
        # each mesh's triangles in the tracer's cluster order, sorted once (the culling reads them every step)
        self.triangles = [tracer.in_clusters(torch.as_tensor(sc.mesh.triangles, **kw)) for sc in self.scenes]
        self.scene_points = [sc.points.to(**kw) for sc in self.scenes]
        self.scene_normals = [sc.normals.to(**kw) for sc in self.scenes]
        a = torch.arange(c.n_actions, device=self.device)
        move, dpan, dtilt, zoom = self.decode_action(a)
        self.lattice_actions = torch.cat(  # [A, 6]: row a is lattice action a as a continuous action
            [
                torch.tensor(MOVES, **kw)[move] * s,
                torch.tensor(PAN_CHANGES, **kw)[dpan, None] * self.pan_step,
                torch.tensor(TILT_CHANGES, **kw)[dtilt, None] * self.tilt_step,
                zoom[:, None].to(torch.float32),
            ],
            -1,
        )

    # ------------------------------------------------------------------ actions
    def to_unit(self, action: torch.Tensor) -> torch.Tensor:
        """Actions in metres, degrees and zoom coordinates [B, 6] -> the environments' box [-1, 1]^6."""
        return 2 * (action - self.action_low) / (self.action_high - self.action_low) - 1

    def from_unit(self, unit: torch.Tensor) -> torch.Tensor:
        """The environments' box [-1, 1]^6 [B, 6] -> actions (``step`` clips them to the box)."""
        unit = unit.to(device=self.device, dtype=torch.float32)
        return self.action_low + (unit + 1) / 2 * (self.action_high - self.action_low)

    def unit_lattice(self) -> torch.Tensor:
        """Every lattice action in the unit box [A, 6] (row a: action a): the anchors of an anchored actor."""
        return self.to_unit(self.lattice_actions)

    def as_action(self, action: torch.Tensor) -> torch.Tensor:
        """Float actions [B, 6] clipped to the box, or lattice actions [B] as theirs; ValueError for NaN."""
        action = torch.as_tensor(action, device=self.device)
        if not action.is_floating_point():
            return self.lattice_actions[action.long().reshape(-1)]
        action = action.to(torch.float32).reshape(-1, 6)
        if bool(action.isnan().any()):
            raise ValueError("a continuous action is NaN")
        return torch.maximum(torch.minimum(action, self.action_high), self.action_low)

    # ------------------------------------------------------------------ poses
    def lattice_pose(self, position, pan_deg, tilt_deg, zoom) -> dict[str, torch.Tensor]:
        """The nearest lattice pose (cell, pan step, tilt level) of true poses, with the true ones and ``zoom``."""
        c = self.config
        nx, ny, nz = c.lattice
        ijk = ((position - self.workspace_low - EPS) / c.cell).floor().long()
        top = torch.tensor([nx - 1, ny - 1, nz - 1], device=self.device)
        ijk = torch.minimum(ijk.clamp(min=0), top)
        cell = ijk[:, 0] + nx * (ijk[:, 1] + ny * ijk[:, 2])
        pan = torch.round(pan_deg / self.pan_step).long() % c.pan_steps
        tilt = (tilt_deg[:, None] - self.tilts).abs().argmin(-1)
        return dict(cell=cell, pan=pan, tilt=tilt, zoom=zoom, position=position, pan_deg=pan_deg, tilt_deg=tilt_deg)

    def continuous(self, state: State3D) -> ContinuousState3D:
        """A lattice state (``World3D``'s, e.g. a case's start) as this world's: the true pose is its pose."""
        fields = {f: getattr(state, f) for f in State3D.__dataclass_fields__}
        return ContinuousState3D(
            **fields,
            position=self.centres[state.cell],
            pan_deg=state.pan.to(torch.float32) * self.pan_step,
            tilt_deg=self.tilts[state.tilt],
        )

    def reset(self, scene: torch.Tensor, start: Pose | None = None) -> ContinuousState3D:
        """``World3D.reset``'s episodes (a lattice start), the true pose at it."""
        return self.continuous(super().reset(scene, start))

    def pose_offset(self, state: ContinuousState3D) -> torch.Tensor:
        """float [B, 5]: the true pose less its nearest lattice pose, in cells, pan steps and tilt levels
        (each in [-1/2, 1/2]; ``OFFSET_FEATURES``)."""
        d = (state.position - self.centres[state.cell]) / self.config.cell
        dpan = torch.remainder(state.pan_deg - state.pan * self.pan_step + 180.0, 360.0) - 180.0
        dtilt = state.tilt_deg - self.tilts[state.tilt]
        return torch.cat([d, (dpan / self.pan_step)[:, None], (dtilt / self.tilt_step)[:, None]], -1)

    def position(self, state: ContinuousState3D) -> torch.Tensor:
        return state.position

    # ------------------------------------------------------------------ dynamics
    def move(self, state: ContinuousState3D, action: torch.Tensor):
        """The pose after ``action`` (``as_action``; no sensing): (state, collided [B], blocked [B])."""
        action = self.as_action(action)
        dest = state.position + action[:, :3]
        blocked = ((dest < self.workspace_low) | (dest > self.workspace_high)).any(-1)
        moving = ~blocked & (action[:, :3] != 0).any(-1)
        collided = torch.zeros_like(blocked)
        for m, rows in self._by_scene(state.scene, moving):
            tri = self.triangles[m]
            to = dest[rows]
            # world3d.md §4 at any point: the end clear of the mesh by the clearance and outside it, and the
            # segment crossing no triangle (free_cells' and passable_moves' tests)
            bad = tracer.distance_to_surface(to, tri) < self.config.clearance
            bad |= tracer.inside(to, tri)
            bad |= tracer.segments_blocked(state.position[rows], to, tri, clustered=True)
            collided[rows] = bad
        position = torch.where((blocked | collided)[:, None], state.position, dest)
        pan_deg = torch.remainder(state.pan_deg + action[:, 3], 360.0)
        tilt_deg = (state.tilt_deg + action[:, 4]).clamp(self.tilts[0], self.tilts[-1])
        zoom = torch.floor(action[:, 5] + 0.5).long().clamp(0, self.config.n_zooms - 1)
        return state.replace(**self.lattice_pose(position, pan_deg, tilt_deg, zoom)), collided, blocked

    def seen(self, state: ContinuousState3D) -> torch.Tensor:
        """uint8 [B, W]: the targets the true pose sees (world3d.md §6), traced, packed."""
        frames = camera.pose_frames(self.config, state.pan_deg, state.tilt_deg, state.zoom, device=self.device)
        b = state.batch_size
        seen = torch.zeros(b, self.n_points, dtype=torch.bool, device=self.device)
        everyone = torch.ones(b, dtype=torch.bool, device=self.device)
        for m, rows in self._by_scene(state.scene, everyone):
            points, normals = self.scene_points[m], self.scene_normals[m]
            n = points.shape[0]
            own = camera.Orientations(*(getattr(frames, f)[rows] for f in camera.Orientations.__dataclass_fields__))
            view = camera.in_view(state.position[rows], own, points, normals, self.config.max_incidence_deg, True)
            row, target = view.nonzero(as_tuple=True)
            starts = points[target] + SURFACE_OFFSET * normals[target]
            hit = tracer.segments_blocked(starts, state.position[rows][row], self.triangles[m], clustered=True)
            view[row[hit], target[hit]] = False
            seen[rows, :n] = view & self.targets[m, :n]
        return pack(seen)

    def _by_scene(self, scene: torch.Tensor, mask: torch.Tensor):
        """(scene index, rows long [k]) for every scene among the entries ``mask`` [B] (each mesh traced once)."""
        for m in torch.unique(scene[mask]).tolist():
            yield m, ((scene == m) & mask).nonzero().squeeze(1)
