"""The continuous-action coverage world (continuous.md): any displacement in a square, any camera angle.

``ContinuousWorld`` is the 2D world (``deepcov.sim.world.World``: its objects, targets, starts, tracer and
rewards) with another action set. An action is a float triple (dx, dy, θ): a displacement in
[-s, s] x [-s, s] metres, s the cell size (2 m), and a camera angle in degrees between the lowest and the
highest of the world's cameras ([-85, 85]). Positions are continuous (``config.kinematics`` is
``continuous``); a move whose segment meets the object's hull is not made and costs w2, a move that would
leave the workspace is not made and costs nothing beyond the step (world.md §4), and coverage is traced from
the new pose at the action's own angle by the same batched tracer.

Every lattice action is one of these: a long action a = move * K + camera (world.md §4) is read as the grid
offset of its move times s and the angle of its camera, so from a cell centre it reaches the neighbouring
centre, every lattice plan is still a plan (when none of its moves cuts a corner of the hull: continuous.md
§3), and the lattice's look-ahead observations, the greedy heuristic and the oracle's plans run here unchanged.

The interface (``deepcov.sim.interface``): ``action_shape`` (3,), floats in ``action_low``..``action_high``;
``to_unit`` / ``from_unit`` map them to and from [-1, 1]^3, the box the environments expose.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from deepcov.sim import geometry
from deepcov.sim.config import WorldConfig
from deepcov.sim.world import MOVE_OFFSETS, State, Step, World

ACTION_NAMES = ("dx", "dy", "angle")  # metres, metres, degrees


@dataclass(frozen=True)
class ContinuousState(State):
    """``State`` and the angle of the last view, degrees [B] (NaN after reset). ``camera`` holds the lattice
    camera nearest to it, so the lattice's observations read a continuous state unchanged."""

    angle: torch.Tensor


def continuous_config(config: WorldConfig) -> WorldConfig:
    """``config`` with continuous positions: ValueError (one line) for what the continuous world cannot be."""
    if config.agents > 1:
        raise ValueError("world.agents: the continuous-action world has one camera")
    return config.model_copy(update={"kinematics": "continuous"})


class ContinuousWorld(World):
    """The 2D world with continuous actions (module docstring). Same constructor as ``World``; the config's
    kinematics is set to continuous (a grid config is read as its continuous twin)."""

    action_shape = (3,)
    action_names = ACTION_NAMES
    lattice_action_shape = ()  # its lattice's long actions [B]: what search at decision time plans in

    def __init__(self, config: WorldConfig | None = None, device="cpu", seed=None, compile: bool = False):
        super().__init__(continuous_config(config or WorldConfig()), device, seed, compile)
        c = self.config
        s, kw = c.cell_size, dict(dtype=self.dtype, device=self.device)
        self.action_low = torch.tensor([-s, -s, min(c.cameras_deg)], **kw)  # [3]
        self.action_high = torch.tensor([s, s, max(c.cameras_deg)], **kw)
        self.lattice_moves_m = torch.tensor(MOVE_OFFSETS, **kw) * s  # [9, 2] every grid move as a displacement

    # ------------------------------------------------------------------ actions
    def to_unit(self, action: torch.Tensor) -> torch.Tensor:
        """Actions in metres and degrees [B, 3] -> the environments' box [-1, 1]^3."""
        return 2 * (action - self.action_low) / (self.action_high - self.action_low) - 1

    def from_unit(self, unit: torch.Tensor) -> torch.Tensor:
        """The environments' box [-1, 1]^3 [B, 3] -> actions in metres and degrees (``step`` clips them to the box)."""
        unit = unit.to(device=self.device, dtype=self.dtype)
        return self.action_low + (unit + 1) / 2 * (self.action_high - self.action_low)

    def lattice_action(self, action: torch.Tensor) -> torch.Tensor:
        """Lattice actions [B] (move * K + camera) -> the continuous actions [B, 3] they are."""
        k = self.config.n_cameras
        action = action.to(device=self.device, dtype=torch.long).reshape(-1)
        return torch.cat([self.lattice_moves_m[action // k], self.camera_deg[action % k, None]], -1)

    def as_action(self, action: torch.Tensor) -> torch.Tensor:
        """Float actions [B, 3] clipped to the box, or lattice actions [B] as theirs; ValueError for NaN."""
        action = torch.as_tensor(action, device=self.device)
        if not action.is_floating_point():
            return self.lattice_action(action)
        action = action.to(self.dtype).reshape(-1, 3)
        if bool(action.isnan().any()):
            raise ValueError("a continuous action is NaN")
        return torch.maximum(torch.minimum(action, self.action_high), self.action_low)

    def unit_lattice(self) -> torch.Tensor:
        """Every lattice action in the unit box [A, 3] (row a: action a): the anchors of an anchored actor."""
        return self.to_unit(self.lattice_action(torch.arange(self.n_actions, device=self.device)))

    def lattice_transitions(self, obj: dict[str, torch.Tensor], positions: torch.Tensor, moves: torch.Tensor):
        """Every move of ``moves`` [M, 2] from every lattice point ``positions`` [L, 2] of objects ``obj``
        (``objects``' dict) under this world's rules (continuous.md §3): collided [n, L, M] (the segment meets the
        hull) and the point each ends at [n, L, M], its own where the move is not made (collided, or leaving the
        workspace). The moves must lead from lattice points to lattice points."""
        n, points, m = obj["normals"].shape[0], positions.shape[0], moves.shape[0]
        dest = positions[:, None] + moves[None]  # [L, M, 2]
        start = positions[:, None].expand(-1, m, -1)
        collided = geometry.segment_crosses(
            start.reshape(1, -1, 2).expand(n, -1, -1).reshape(-1, 2),
            dest.reshape(1, -1, 2).expand(n, -1, -1).reshape(-1, 2),
            obj["normals"].repeat_interleave(points * m, 0),
            obj["offsets"].repeat_interleave(points * m, 0),
        ).reshape(n, points, m)
        eps = 1e-6 * self.config.workspace
        outside = ((dest < -eps) | (dest > self.config.workspace + eps)).any(-1)  # [L, M]
        target = torch.cdist(dest.reshape(-1, 2).double(), positions.double()).argmin(-1).reshape(points, m)
        own = torch.arange(points, device=self.device)[:, None].expand(-1, m)
        return collided, torch.where(collided | outside, own, target)

    def lattice_moves(self, obj: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """``lattice_transitions`` of the 9 grid moves between the cell centres: collided [n, C, 9] and the cell
        each move ends in [n, C, 9] (``World.lattice_moves`` with this world's segment rule)."""
        return self.lattice_transitions(obj, self.cell_centres, self.lattice_moves_m)

    # ------------------------------------------------------------------ reset and step
    def _fresh(self, n: int, shapes, start_cell) -> ContinuousState:
        base = super()._fresh(n, shapes, start_cell)
        nan = torch.full((n,), torch.nan, dtype=self.dtype, device=self.device)
        return ContinuousState(**{k: getattr(base, k) for k in base.__dataclass_fields__}, angle=nan)

    def step(self, state: ContinuousState, action: torch.Tensor) -> Step:
        """Apply actions (``as_action``) to every episode and score them (continuous.md §3-§5)."""
        c = self.config
        action = self.as_action(action)
        dest = state.position + action[:, :2]
        collided = geometry.segment_crosses(state.position, dest, state.normals, state.offsets)
        blocked = ((dest < 0) | (dest > c.workspace)).any(-1) & ~collided
        position = torch.where((collided | blocked)[:, None], state.position, dest)
        angle = action[:, 2]
        seen = self.trace_at(state.points, position, torch.deg2rad(angle))
        camera = (angle[:, None] - self.camera_deg).abs().argmin(-1)  # the nearest lattice camera
        pose = dict(position=position, cell=self.cell_of(position), camera=camera, angle=angle)
        return self.scored(state, seen, collided, blocked, **pose)
