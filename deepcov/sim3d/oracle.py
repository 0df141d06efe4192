"""The exact optimum of small 3D cases (world3d.md §8): the fewest steps to see every target, by
breadth-first search over (pose, targets seen), as the 2D oracle searches.

The state space is poses x 2^N, so this is for checking the planners on cases of at most ``MAX_TARGETS``
targets. Search is pruned by an upper bound (a planner's steps) and an admissible estimate: a target not
yet seen needs at least the cell steps to the nearest free cell from which some orientation sees it (and
one step at least, since a view is taken after a step).
"""

from __future__ import annotations

import torch

from deepcov.sim3d import distances
from deepcov.sim3d.world import State3D, World3D, unpack

MAX_TARGETS = 20
MAX_FRONTIER = 4_000_000  # states in one layer before the search gives up (returns None)
CHUNK = 32_768  # states expanded at once (each into A successors)


def pose_transitions(world: World3D, scene: int) -> torch.Tensor:
    """[C * O, A] long: the pose each action leads to from each pose (collisions and the lattice's edge
    leave the cell unchanged)."""
    config = world.config
    nxt = world.next_cell  # [C, 7]
    c = nxt.shape[0]
    stay = torch.arange(c, device=world.device)[:, None].expand_as(nxt)
    cell_after = torch.where(world.passable[scene], nxt, stay)  # [C, 7]
    n_move, n_pan, n_tilt, n_zoom = config.action_dims
    o = config.n_orientations
    orient = torch.arange(o, device=world.device)
    n_tilts = len(config.tilts_deg)
    pan, tilt = orient // (n_tilts * n_zoom), (orient // n_zoom) % n_tilts
    camera = torch.arange(n_pan * n_tilt * n_zoom, device=world.device)
    zoom = camera % n_zoom
    dpan, dtilt = world.pan_change[camera // (n_tilt * n_zoom)], world.tilt_change[(camera // n_zoom) % n_tilt]
    new_pan = (pan[:, None] + dpan[None]) % config.pan_steps
    new_tilt = (tilt[:, None] + dtilt[None]).clamp(0, n_tilts - 1)
    orient_after = (new_pan * n_tilts + new_tilt) * n_zoom + zoom[None]  # [O, 18]
    poses = cell_after[:, None, :, None] * o + orient_after[None, :, None, :]  # [C, O, 7, 18]
    return poses.reshape(c * o, n_move * camera.shape[0])


def fewest_steps(world: World3D, start: State3D, upper: int, max_frontier: int = MAX_FRONTIER) -> int | None:
    """The fewest steps from ``start`` (batch 1, nothing seen) to see every target, if at most ``upper``.

    Returns None when the targets cannot all be seen within ``upper`` steps or a layer outgrows
    ``max_frontier`` states.
    """
    scene = int(start.scene[0])
    targets = world.targets[scene].nonzero().flatten()
    n = targets.numel()
    if n > MAX_TARGETS:
        raise ValueError(f"exact search takes at most {MAX_TARGETS} targets, this case has {n}")
    device = world.device
    sees = unpack(world.visible[scene], world.n_points)[:, targets]  # [P, n]
    weights = 1 << torch.arange(n, device=device, dtype=torch.long)
    seen_bits = (sees.long() * weights).sum(-1)  # [P]
    full = (1 << n) - 1
    nxt = pose_transitions(world, scene)
    o = world.config.n_orientations
    # admissible estimate: cell steps to the nearest free cell that sees target j, at least 1
    cells = distances.cell_steps(world.next_cell, world.passable[scene])
    sees_from_cell = sees.view(-1, o, n).any(1) & world.free[scene][:, None]  # [C, n]
    to_target = torch.where(sees_from_cell[None], cells[:, :, None], distances.FAR).amin(1).clamp(min=1)  # [C, n]
    pose = world.pose_index(start.cell, start.pan, start.tilt, start.zoom)
    codes = pose * (1 << n)  # state code = pose * 2^n + mask
    for depth in range(1, upper + 1):
        layer = []
        for c0 in range(0, codes.numel(), CHUNK):
            chunk = codes[c0 : c0 + CHUNK]
            p, mask = chunk // (1 << n), chunk % (1 << n)
            after = nxt[p].reshape(-1)
            new_mask = (mask[:, None] | seen_bits[nxt[p]]).reshape(-1)
            if bool((new_mask == full).any()):
                return depth
            unseen = (new_mask[:, None] & weights) == 0
            estimate = torch.where(unseen, to_target[after // o], 0).amax(1)
            keep = depth + estimate <= upper
            layer.append(torch.unique(after[keep] * (1 << n) + new_mask[keep]))
        codes = torch.unique(torch.cat(layer))
        if codes.numel() == 0 or codes.numel() > max_frontier:
            return None
    return None
