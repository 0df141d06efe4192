"""The one 3D case the tabular reference learns, and its dynamics as tables computed by ``World3D`` itself.

The state of the 3D world on one case is (pose, targets seen): its key is ``pose * 2^n + mask`` with n the
case's targets and bit j of ``mask`` set when its j-th target is seen. ``CaseTables`` holds, for every pose
and action, the pose the action leads to and whether it collided (from ``World3D.move``), and for every pose
the targets it sees as such a mask (``World3D.seen``); a step is then three lookups and a popcount, and a
test checks it against ``World3D.step``.
"""

from __future__ import annotations

import hashlib

import torch

from deepcov.sim3d.cases import Built, Case3D, build_cases, read_cases
from deepcov.sim3d.world import State3D, World3D, unpack


def case_entry(settings) -> Case3D:
    """The cases-file entry the settings name; ValueError (one line) for a missing file or index."""
    if settings.family is not None:
        try:
            return Case3D.from_data({"family": settings.family, "seed": settings.family_seed})
        except ValueError as err:
            raise ValueError(f"settings.family: {str(err).splitlines()[-1].strip()}") from None
    _, cases = _read(settings.cases)
    if settings.case >= len(cases):
        raise ValueError(f"settings.case {settings.case}: {settings.cases} holds {len(cases)} cases")
    return cases[settings.case]


def _read(path: str):
    from deepcov.runs.shipped import resolve_cases

    try:
        return read_cases(resolve_cases(path))
    except ValueError as err:
        raise ValueError(f"settings.cases: {err}") from None


def load_case(config, device="cpu") -> Built:
    """The settings' case on ``config.world3d``, built (one scene, one start)."""
    return build_cases([case_entry(config.settings)], config.world3d, device=device)


def target_bits(world: World3D, scene: int) -> torch.Tensor:
    """The world's point indices of the scene's targets, in mask-bit order: long [n]."""
    return world.targets[scene].nonzero().flatten()


def masks(world: World3D, covered: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
    """Packed covered bits [B, W] -> the mask over ``targets`` [B] long (bit j: target j seen)."""
    seen = unpack(covered, world.n_points)[:, targets].long()
    return (seen << torch.arange(targets.numel(), device=covered.device)).sum(-1)


def popcount(x: torch.Tensor, n: int) -> torch.Tensor:
    """Set bits among the low ``n`` of long [B]: long [B]."""
    return ((x[:, None] >> torch.arange(n, device=x.device)) & 1).sum(-1)


def fingerprint(world: World3D, scene: int) -> str:
    """What decides the dynamics of a scene, hashed: the lattice and camera, the free cells and moves, what
    each pose sees of the targets. Equal fingerprints: the same (pose, mask) states and transitions."""
    c = world.config
    targets = target_bits(world, scene)
    sees = masks(world, world.visible[scene], targets)  # [P]: the same whatever the world's other scenes
    h = hashlib.sha256(repr((c.lattice, c.n_orientations, c.n_actions, targets.numel())).encode())
    for t in (world.free[scene], world.passable[scene], sees):
        h.update(t.to("cpu").contiguous().numpy().tobytes())
    return h.hexdigest()[:16]


def pose_of(world: World3D, state: State3D) -> torch.Tensor:
    return world.pose_index(state.cell, state.pan, state.tilt, state.zoom)


class CaseTables:
    """The dynamics of one scene as lookups (module docstring); every tensor on the world's device.

    next_pose [P, A] long, collided [P, A] bool, sees [P] long (mask of the targets the pose sees)."""

    def __init__(self, world: World3D, scene: int = 0):
        c = world.config
        p, a = c.n_poses, c.n_actions
        self.world, self.scene = world, scene
        self.targets = target_bits(world, scene)
        self.n_targets = int(self.targets.numel())
        device = world.device
        pose = torch.arange(p, device=device)
        orient = pose % c.n_orientations
        n_tilts, n_zoom = len(c.tilts_deg), c.n_zooms
        every = State3D(
            scene=torch.full((p,), scene, device=device),
            cell=pose // c.n_orientations,
            pan=orient // (n_tilts * n_zoom),
            tilt=(orient // n_zoom) % n_tilts,
            zoom=orient % n_zoom,
            covered=torch.zeros(p, world.visible.shape[-1], dtype=torch.uint8, device=device),
            steps=torch.zeros(p, dtype=torch.long, device=device),
        )
        self.sees = masks(world, world.seen(every), self.targets)  # [P]
        rows = pose.repeat_interleave(a)
        moved, collided, _ = world.move(every.index(rows), torch.arange(a, device=device).repeat(p))
        self.next_pose = pose_of(world, moved).view(p, a)
        self.collided = collided.view(p, a)
        self.full = (1 << self.n_targets) - 1

    @property
    def n_keys(self) -> int:
        return self.world.config.n_poses << self.n_targets

    def step(self, pose: torch.Tensor, mask: torch.Tensor, action: torch.Tensor):
        """(next pose, next mask, reward, terminated, collided), each [B], for states (pose, mask) [B]."""
        c = self.world.config
        nxt = self.next_pose[pose, action]
        collided = self.collided[pose, action]
        seen = self.sees[nxt]
        new = popcount(seen & ~mask, self.n_targets)
        after = mask | seen
        reward = -c.w1 - c.w2 * collided.float() + c.w3 * new.float()
        return nxt, after, reward, after == self.full, collided
