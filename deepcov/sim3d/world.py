"""The batched 3D world: reset and step over a library of scenes, as table lookups (world3d.md §4-§7).

``World3D`` holds the scenes' visibility tables packed eight targets to a byte ([M, C * O, W] uint8), the
free cells and the lattice's neighbours; every episode datum lives in a ``State3D`` whose tensors share a
batch dimension B. A step gathers one row of bits per environment, so its cost does not depend on the
mesh; the same code serves 1 or 65 536 environments on CPU or CUDA.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import torch

from deepcov.sim.interface import ConfiguredWorld, return_bound
from deepcov.sim3d import camera
from deepcov.sim3d.config import PAN_CHANGES, TILT_CHANGES, World3DConfig
from deepcov.sim3d.scene import Scene

BITS = torch.tensor([1, 2, 4, 8, 16, 32, 64, 128], dtype=torch.uint8)
POPCOUNT = torch.tensor([bin(i).count("1") for i in range(256)], dtype=torch.int16)


def pack(mask: torch.Tensor) -> torch.Tensor:
    """bool [..., N] -> uint8 [..., ceil(N / 8)], target n in bit n % 8 of byte n // 8."""
    n = mask.shape[-1]
    padded = torch.nn.functional.pad(mask.to(torch.uint8), (0, (-n) % 8))
    bits = padded.view(*mask.shape[:-1], -1, 8) * BITS.to(mask.device)
    return bits.sum(-1, dtype=torch.uint8)


def unpack(packed: torch.Tensor, n: int) -> torch.Tensor:
    """uint8 [..., W] -> bool [..., n] (``pack``'s inverse)."""
    bits = (packed[..., None] & BITS.to(packed.device)) != 0
    return bits.flatten(-2)[..., :n]


def count(packed: torch.Tensor) -> torch.Tensor:
    """The number of set bits of uint8 [..., W]: long [...]."""
    return POPCOUNT.to(packed.device)[packed.long()].sum(-1, dtype=torch.long)


@dataclass(frozen=True)
class Pose:
    """A camera pose per environment: every field is long [B]."""

    cell: torch.Tensor
    pan: torch.Tensor
    tilt: torch.Tensor
    zoom: torch.Tensor


@dataclass(frozen=True)
class State3D:
    """Everything that changes between episodes and steps; every field is [B, ...]."""

    scene: torch.Tensor  # [B] long, index into the world's scenes
    cell: torch.Tensor  # [B] long, i + nx * (j + ny * k)
    pan: torch.Tensor  # [B] long, 0 .. pan_steps - 1
    tilt: torch.Tensor  # [B] long, index into tilts_deg
    zoom: torch.Tensor  # [B] long, index into fovs_deg
    covered: torch.Tensor  # [B, W] uint8, the targets seen so far, packed
    steps: torch.Tensor  # [B] long

    @property
    def batch_size(self) -> int:
        return self.scene.shape[0]

    def replace(self, **changes) -> State3D:
        return dataclasses.replace(self, **changes)

    def index(self, idx: torch.Tensor) -> State3D:
        return type(self)(*(getattr(self, f.name)[idx] for f in dataclasses.fields(self)))


STATE_FIELDS = tuple(f.name for f in dataclasses.fields(State3D))  # in State3D's order


@dataclass(frozen=True)
class Step3D:
    """The outcome of one step; every field is [B]."""

    state: State3D
    reward: torch.Tensor  # float
    terminated: torch.Tensor  # bool, every target seen
    truncated: torch.Tensor  # bool, max_steps reached without termination
    collided: torch.Tensor  # bool, the move's destination collides
    blocked: torch.Tensor  # bool, the move would have left the lattice
    new: torch.Tensor  # long, targets seen for the first time

    @property
    def done(self) -> torch.Tensor:
        return self.terminated | self.truncated


class World3D(ConfiguredWorld):
    """A library of scenes on one lattice and camera (world3d.md); all tensors on ``device``."""

    def __init__(self, config: World3DConfig, scenes: list[Scene], device=None, seed: int | None = None):
        if not scenes:
            raise ValueError("a 3D world needs at least one scene")
        self.config = config
        self.scenes = list(scenes)
        self.device = torch.device(device or scenes[0].points.device)
        self.n_points = max(s.points.shape[0] for s in scenes)
        width = (self.n_points + 7) // 8
        c, o = config.n_cells, config.n_orientations
        visible = torch.zeros(len(scenes), c * o, width, dtype=torch.uint8, device=self.device)
        targets = torch.zeros(len(scenes), self.n_points, dtype=torch.bool, device=self.device)
        for m, s in enumerate(scenes):
            n = s.points.shape[0]
            targets[m, :n] = s.coverable.to(self.device)
            # only targets are ever counted: masked once here, not at every step
            visible[m, :, : (n + 7) // 8] = pack(s.visible.to(self.device).reshape(c * o, n) & targets[m, :n])
        self.visible = visible  # [M, C * O, W] uint8: the targets each pose sees
        self.targets = targets  # [M, N] the coverable points: the episode's targets (world3d.md §3)
        self.targets_packed = pack(targets)
        self.free = torch.stack([s.free.to(self.device) for s in scenes])  # [M, C]
        self.passable = torch.stack([s.passable.to(self.device) for s in scenes])  # [M, C, 7]
        self.next_cell = camera.neighbours(config, self.device)  # [C, 7]
        self.centres = camera.cell_centres(config, torch.float32, self.device)  # [C, 3]
        self.pan_change = torch.tensor(PAN_CHANGES, device=self.device)
        self.tilt_change = torch.tensor(TILT_CHANGES, device=self.device)
        self.generator = torch.Generator(device=self.device)
        self.seed(seed)

    def seed(self, seed: int | None) -> None:
        if seed is None:
            self.generator.seed()
        else:
            self.generator.manual_seed(int(seed))

    @property
    def n_scenes(self) -> int:
        return len(self.scenes)

    def orientation(self, pan, tilt, zoom) -> torch.Tensor:
        """The orientation index of (pan, tilt, zoom) (camera.py's order)."""
        return (pan * len(self.config.tilts_deg) + tilt) * self.config.n_zooms + zoom

    def pose_index(self, cell, pan, tilt, zoom) -> torch.Tensor:
        return cell * self.config.n_orientations + self.orientation(pan, tilt, zoom)

    def decode_action(self, action: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """Flat action [B] -> (move, pan change, tilt change, zoom level), each [B] (world3d.md §4)."""
        _, n_pan, n_tilt, n_zoom = self.config.action_dims
        zoom = action % n_zoom
        rest = action // n_zoom
        return rest // (n_pan * n_tilt), (rest // n_tilt) % n_pan, rest % n_tilt, zoom

    def encode_action(self, move, pan_change, tilt_change, zoom) -> torch.Tensor:
        _, n_pan, n_tilt, n_zoom = self.config.action_dims
        return ((move * n_pan + pan_change) * n_tilt + tilt_change) * n_zoom + zoom

    def reset(self, scene: torch.Tensor, start: Pose | None = None) -> State3D:
        """Fresh episodes on the scenes [B]: at ``start``, or a free cell and a pan drawn uniformly, tilt level
        nearest the horizontal, zoom 0 (world3d.md §4). Nothing is seen at reset."""
        scene = torch.as_tensor(scene, dtype=torch.long, device=self.device)
        b = scene.shape[0]
        if start is None:
            weights = self.free[scene].float()
            cell = torch.multinomial(weights, 1, generator=self.generator).squeeze(1)
            pan = torch.randint(self.config.pan_steps, (b,), generator=self.generator, device=self.device)
            level = min(range(len(self.config.tilts_deg)), key=lambda i: abs(self.config.tilts_deg[i]))
            start = Pose(cell, pan, torch.full_like(cell, level), torch.zeros_like(cell))
        width = self.visible.shape[-1]
        return State3D(
            scene,
            start.cell,
            start.pan,
            start.tilt,
            start.zoom,
            torch.zeros(b, width, dtype=torch.uint8, device=self.device),
            torch.zeros_like(scene),
        )

    def move(self, state: State3D, action: torch.Tensor) -> tuple[State3D, torch.Tensor, torch.Tensor]:
        """The pose after ``action`` (no sensing): (state with the new pose, collided [B], blocked [B])."""
        action = torch.as_tensor(action, dtype=torch.long, device=self.device)
        move, dpan, dtilt, zoom = self.decode_action(action)
        target = self.next_cell[state.cell, move]
        blocked = target < 0
        # world3d.md §4: a move into a cell that is not free, or through a triangle, collides
        collided = ~blocked & ~self.passable[state.scene, state.cell, move]
        cell = torch.where(blocked | collided, state.cell, target)
        pan = (state.pan + self.pan_change[dpan]) % self.config.pan_steps
        tilt = (state.tilt + self.tilt_change[dtilt]).clamp(0, len(self.config.tilts_deg) - 1)
        return state.replace(cell=cell, pan=pan, tilt=tilt, zoom=zoom), collided, blocked

    def seen(self, state: State3D) -> torch.Tensor:
        """uint8 [B, W]: the targets the current pose sees, packed."""
        pose = self.pose_index(state.cell, state.pan, state.tilt, state.zoom)
        return self.visible[state.scene, pose]

    def step(self, state: State3D, action: torch.Tensor) -> Step3D:
        """One step of every environment (world3d.md §7); ``state`` is not modified."""
        moved, collided, blocked = self.move(state, action)
        return self.scored(state, moved, self.seen(moved), collided, blocked)

    def scored(self, state: State3D, moved: State3D, seen: torch.Tensor, collided, blocked) -> Step3D:
        """The step from ``state`` to the pose ``moved`` that sees ``seen`` (packed [B, W]): coverage, reward,
        termination and truncation (world3d.md §7)."""
        new_bits = seen & ~state.covered
        covered = state.covered | seen
        new = count(new_bits)
        steps = state.steps + 1
        c = self.config
        reward = -c.w1 - c.w2 * collided.float() + c.w3 * new.float()
        terminated = (covered == self.targets_packed[state.scene]).all(-1)
        truncated = ~terminated & (steps >= c.max_steps)
        return Step3D(
            moved.replace(covered=covered, steps=steps), reward, terminated, truncated, collided, blocked, new
        )

    def position(self, state: State3D) -> torch.Tensor:
        """float32 [B, 3]: where each camera stands, metres (its cell's centre)."""
        return self.centres[state.cell]

    def covered_mask(self, state: State3D) -> torch.Tensor:
        """bool [B, N]: the targets seen so far."""
        return unpack(state.covered, self.n_points)

    def fraction_covered(self, state: State3D) -> torch.Tensor:
        """[B]: the share of the targets seen so far."""
        return count(state.covered).float() / self.targets[state.scene].sum(-1).clamp(min=1).float()

    def return_bound(self, state: State3D) -> torch.Tensor:
        """float64 [B]: at most the return still to come (``deepcov.sim.interface.return_bound``)."""
        return return_bound(self.config, count(self.targets_packed[state.scene] & ~state.covered))
