"""The 3D learner's observation (world3d.md §12): per-action look-ahead features read from the visibility
tables, so that nothing in it depends on one mesh, its size or its number of targets.

For every state and each of the A actions, the pose the action leads to is formed exactly as ``World3D.move``
forms it; the action's features are then

- ``gain``: the targets that pose newly sees, over the targets still unseen (R), and over ``GAIN_SCALE``;
- ``collided``, ``blocked``, ``stays``: the move walks into the mesh, would leave the lattice, or keeps the cell;
- ``turn_best``: the most new targets a pose at the same cell sees within one more camera change;
- ``cell_best``: the most new targets any orientation sees from that cell;
- ``near_1``, ``near_2``, ``near_4``: the most new targets any pose sees from the free cells within 1, 2
  and 4 moves of it (cells reachable through free cells; ``distances.cell_steps``);
- ``to_useful``: the moves from that cell to the nearest cell from which some pose sees a new target,
  over ``DISTANCE_SCALE`` (0 there, 1 and beyond when none is within reach).

All look-ahead counts are over R (the unseen targets before the action) and read the state's coverage, not
the coverage after the action. The state-wide features are R over the targets, the steps over max_steps,
and the best gain of any action over R. The observation is flat, [B, G + A * F], laid out by ``layout``
for ``ActionInNet`` (its ``glob`` and ``act`` indices).
"""

from __future__ import annotations

import torch

from deepcov.sim3d import distances
from deepcov.sim3d.config import World3DConfig
from deepcov.sim3d.world import State3D, World3D, count

ACTION_FEATURES = (
    "gain",
    "gain_abs",
    "collided",
    "blocked",
    "stays",
    "turn_best",
    "cell_best",
    "near_1",
    "near_2",
    "near_4",
    "to_useful",
)
STATE_FEATURES = ("unseen", "steps", "best_gain")
NEAR = (1, 2, 4)
GAIN_SCALE = 16.0  # targets: a typical good view of the default world sees about this many new ones
DISTANCE_SCALE = 8.0  # moves


def observation_size(config: World3DConfig) -> int:
    return len(STATE_FEATURES) + config.n_actions * len(ACTION_FEATURES)


def layout(config: World3DConfig) -> dict[str, torch.Tensor]:
    """``glob`` [G] and ``act`` [A, F]: where the state's and each action's features lie in the observation."""
    g = len(STATE_FEATURES)
    act = g + torch.arange(config.n_actions * len(ACTION_FEATURES)).view(config.n_actions, -1)
    return {"glob": torch.arange(g), "act": act}


_M1, _M2, _M4 = 0x5555555555555555, 0x3333333333333333, 0x0F0F0F0F0F0F0F0F
_H01 = 0x0101010101010101


def _popcount(packed: torch.Tensor) -> torch.Tensor:
    """Set bits of uint8 [..., W] as long [...]: eight bytes at a time (SWAR on int64) when W allows, else
    ``world.count``'s byte table. Several times faster than the table on CPU."""
    if packed.shape[-1] % 8:
        return count(packed)
    x = packed.contiguous().view(torch.int64)
    x = x - ((x >> 1) & _M1)  # arithmetic shifts: the masks drop the copied sign bits
    x = (x & _M2) + ((x >> 2) & _M2)
    x = (x + (x >> 4)) & _M4
    return ((x * _H01) >> 56 & 0xFF).sum(-1)


def _rows(table: torch.Tensor, scene: torch.Tensor, row: torch.Tensor) -> torch.Tensor:
    """table [M, R, ...] at (scene, row) for scene [B] and row [B, ...]: [B, ..., ...] (index_select on the
    flat table, several times faster than advanced indexing on CPU)."""
    m, r = table.shape[:2]
    flat = (scene.view(-1, *([1] * (row.dim() - 1))) * r + row).reshape(-1)
    return table.reshape(m * r, *table.shape[2:]).index_select(0, flat).view(*row.shape, *table.shape[2:])


class Lookahead:
    """The per-world tables the features read, built once per ``World3D`` (its scenes are fixed).

    ``cell_sees`` [M, C, W]: the targets some orientation sees from each cell; ``cell_steps`` [M, C, C]
    uint8: moves between cells (255 where unreachable or farther); the orientation each action leads to
    from each orientation [O, A], and the orientations within one camera change of each [O, K]."""

    def __init__(self, world: World3D):
        self.world = world
        c, o, w = world.config.n_cells, world.config.n_orientations, world.visible.shape[-1]
        device = world.device
        self.cell_sees = torch.zeros(world.n_scenes, c, w, dtype=torch.uint8, device=device)
        steps = torch.empty(world.n_scenes, c, c, dtype=torch.uint8, device=device)
        for m in range(world.n_scenes):
            per_cell = world.visible[m].view(c, o, w)
            seen = per_cell[:, 0].clone()
            for k in range(1, o):
                seen |= per_cell[:, k]
            self.cell_sees[m] = seen
            steps[m] = distances.cell_steps(world.next_cell, world.passable[m]).clamp(max=255).to(torch.uint8)
        self.cell_steps = steps
        actions = torch.arange(world.config.n_actions, device=device)
        self.move, dpan, dtilt, self.zoom = world.decode_action(actions)
        pans = torch.arange(o, device=device) // (len(world.config.tilts_deg) * world.config.n_zooms)
        tilts = (torch.arange(o, device=device) // world.config.n_zooms) % len(world.config.tilts_deg)
        pan1 = (pans[:, None] + world.pan_change[dpan]) % world.config.pan_steps
        tilt1 = (tilts[:, None] + world.tilt_change[dtilt]).clamp(0, len(world.config.tilts_deg) - 1)
        self.turned = world.orientation(pan1, tilt1, self.zoom.expand_as(pan1))  # [O, A]
        # the orientations within one camera change of each (itself included), padded by repeating the first
        close = distances.orientation_steps(world.config, device) <= 1  # [O, O]
        k = int(close.sum(-1).max())
        order = torch.sort(close.to(torch.int8), dim=-1, descending=True, stable=True).indices[:, :k]
        self.one_change = torch.where(torch.arange(k, device=device) < close.sum(-1, keepdim=True), order, order[:, :1])

    def action_cells(self, state: State3D) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The cell each action leads to (``World3D.move``, for all actions at once) and whether its move walks
        into the mesh or would leave the lattice: (cell long, collided bool, blocked bool), each [B, A]."""
        world = self.world
        to = world.next_cell[state.cell][:, self.move]  # [B, A]
        blocked = to < 0
        collided = ~blocked & ~world.passable[state.scene, state.cell][:, self.move]
        return torch.where(blocked | collided, state.cell[:, None], to), collided, blocked

    def __call__(self, state: State3D) -> torch.Tensor:
        """The observation of every state: float [B, G + A * F]."""
        world, config = self.world, self.world.config
        o = config.n_orientations
        scene = state.scene
        unseen = world.targets_packed[scene] & ~state.covered  # [B, W]
        remaining = count(unseen).clamp(min=1).float()  # [B]

        cell, collided, blocked = self.action_cells(state)
        orient = self.turned[world.orientation(state.pan, state.tilt, state.zoom)]  # [B, A]
        gain = _popcount(_rows(world.visible, scene, cell * o + orient) & unseen[:, None]).float()  # [B, A]

        # the targets each orientation newly sees from each of the (at most 7) cells the moves lead to
        moved = world.next_cell[state.cell].clamp(min=0)  # [B, 7]; -1 (off the lattice) read as cell 0, unused
        ends = torch.where(world.passable[scene, state.cell], moved, state.cell[:, None])  # [B, 7]
        rows = ends[:, :, None] * o + torch.arange(o, device=world.device)  # [B, 7, O]
        end_gain = _popcount(_rows(world.visible, scene, rows) & unseen[:, None, None])  # [B, 7, O]
        # an action's cell is its move's end (ends already keeps the cell for a move that cannot be made)
        turns = self.one_change[orient]  # [B, A, K]
        per_action = end_gain[:, self.move]  # [B, A, O]
        turn_best = per_action.gather(2, turns).amax(-1).float()

        # what lies further, per move end (an action's cell is its move's end): the cells' gains (any
        # orientation) and the moves to them
        cell_gain = _popcount(self.cell_sees.index_select(0, scene) & unseen[:, None])  # [B, C]
        steps = _rows(self.cell_steps, scene, ends)  # [B, 7, C] uint8
        near = [torch.where(steps <= d, cell_gain[:, None], 0).amax(-1).float()[:, self.move] for d in NEAR]
        useful = torch.where(cell_gain[:, None] > 0, steps, 255).amin(-1).float()[:, self.move]
        cell_best = end_gain.amax(-1).float()[:, self.move]

        r = remaining[:, None]
        feats = [
            gain / r,
            gain / GAIN_SCALE,
            collided.float(),
            blocked.float(),
            (cell == state.cell[:, None]).float(),
            turn_best / r,
            cell_best / r,
            *(n / r for n in near),
            (useful / DISTANCE_SCALE).clamp(max=1.0),
        ]
        per_action_features = torch.stack(feats, -1)  # [B, A, F]
        total = world.targets[scene].sum(-1).clamp(min=1).float()
        glob = torch.stack([remaining / total, state.steps.float() / config.max_steps, gain.amax(-1) / remaining], -1)
        return torch.cat([glob, per_action_features.flatten(1)], -1)


class ContinuousLookahead(Lookahead):
    """The observation of a ``ContinuousWorld3D``'s states (continuous3d.md §6): ``Lookahead``'s features at the
    nearest lattice pose, with the true coverage, then the true pose's offset from that lattice pose
    (``ContinuousWorld3D.pose_offset``, ``OFFSET_FEATURES``): float [B, G + A * F + 5]. The first G + A * F
    columns are laid out as ``layout`` says, so the 3D DQN's network reads them unchanged."""

    def __call__(self, state) -> torch.Tensor:
        return torch.cat([super().__call__(state), self.world.pose_offset(state)], -1)


def continuous_observation_size(config: World3DConfig) -> int:
    from deepcov.sim3d.continuous import OFFSET_FEATURES

    return observation_size(config) + len(OFFSET_FEATURES)
