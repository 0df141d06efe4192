"""K cameras in the batched 3D world: shared coverage, simultaneous moves (world3d.md §13, team.md §1).

``TeamWorld3D(world, k)`` wraps a ``World3D`` and uses its tables (the packed visibility tables, the free cells,
the lattice's neighbours and the moves that can be made); it adds only what K cameras change: K poses, one
packed coverage shared by the team, and agent-agent collisions, resolved by the 2D team's own
``deepcov.sim.team.resolve_moves`` on lattice cell indices. ``World3D`` is untouched, and K = 1 gives its
states, rewards and flags bit for bit (tests/sim3d/test_team3d.py).

Rules: every camera takes one flat action (world3d.md §5) per step, at the same time. A move off the lattice
or into a cell that is not free (or through a triangle) is not made, as for one camera (world3d.md §4); then
agent-agent collisions are refused as team.md §1 says (the same destination, or a swap; repeated until nothing
changes). A refused move is a collision and costs w2; the camera change is still made. Every camera's view is
evaluated at its new pose; what any of them sees is covered for the team. The team's reward of a step is
``-w1 - w2 * (cameras that collided) + w3 * (targets newly covered by the team)``; terminated when every target
is covered, truncated after ``max_steps`` steps.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import torch

from deepcov.sim.interface import ConfiguredTeam, return_bound
from deepcov.sim.play import play
from deepcov.sim.team import resolve_moves
from deepcov.sim3d import distances
from deepcov.sim3d.planners import GreedyNBV
from deepcov.sim3d.world import Pose, State3D, World3D, count


@dataclass(frozen=True)
class TeamState3D:
    """A team's episodes: scene [B], the K poses (cell, pan, tilt, zoom: long [B, K] each), the team's packed
    coverage covered [B, W] and the steps taken [B]."""

    scene: torch.Tensor  # [B] long
    cell: torch.Tensor  # [B, K] long
    pan: torch.Tensor  # [B, K] long
    tilt: torch.Tensor  # [B, K] long
    zoom: torch.Tensor  # [B, K] long
    covered: torch.Tensor  # [B, W] uint8, shared by the team
    steps: torch.Tensor  # [B] long

    @property
    def batch_size(self) -> int:
        return self.cell.shape[0]

    @property
    def n_agents(self) -> int:
        return self.cell.shape[1]

    def replace(self, **changes) -> TeamState3D:
        return dataclasses.replace(self, **changes)

    def agent(self, k: int) -> State3D:
        """Camera k as a single-camera ``State3D`` with the team's coverage, so the single-camera planners,
        observations and ``World3D.move`` read it."""
        return State3D(
            self.scene, self.cell[:, k], self.pan[:, k], self.tilt[:, k], self.zoom[:, k], self.covered, self.steps
        )

    def flat(self) -> State3D:
        """Every camera as one row of a ``State3D`` [B * K] (agent-major within an episode: row b * K + k)."""
        k = self.n_agents
        return State3D(
            self.scene.repeat_interleave(k),
            self.cell.reshape(-1),
            self.pan.reshape(-1),
            self.tilt.reshape(-1),
            self.zoom.reshape(-1),
            self.covered.repeat_interleave(k, 0),
            self.steps.repeat_interleave(k),
        )


@dataclass(frozen=True)
class TeamStep3D:
    """The outcome of one team step; fields are [B] unless noted."""

    state: TeamState3D
    reward: torch.Tensor  # float, the team's
    terminated: torch.Tensor  # bool, every target seen by the team
    truncated: torch.Tensor  # bool, max_steps reached without termination
    collided: torch.Tensor  # [B, K] bool: the move was not made (not free, through a triangle, or another camera)
    bumped: torch.Tensor  # [B, K] bool: refused because of another camera
    blocked: torch.Tensor  # [B, K] bool: the move would have left the lattice
    new: torch.Tensor  # long, targets newly seen by the team (each counted once)

    @property
    def done(self) -> torch.Tensor:
        return self.terminated | self.truncated


def _as_team_pose(world: World3D, start, b: int, k: int) -> Pose | torch.Tensor:
    """``start`` as long [B, K] tensors on the world's device: a ``Pose`` of [B, K] fields, or cells [B, K]."""
    fields = (start.cell, start.pan, start.tilt, start.zoom) if isinstance(start, Pose) else (start,)
    fields = [torch.as_tensor(v, dtype=torch.long, device=world.device) for v in fields]
    if any(v.numel() != b * k for v in fields):
        raise ValueError(f"starts must give {k} cameras for each of the {b} episodes")
    fields = [v.reshape(b, k) for v in fields]
    return Pose(*fields) if isinstance(start, Pose) else fields[0]


class TeamWorld3D(ConfiguredTeam):
    """K cameras in ``world`` (module docstring): batched reset and step over ``TeamState3D``.

    world: the single-camera world whose tables and generator are used; n_agents: K >= 1.
    """

    def __init__(self, world: World3D, n_agents: int):
        if int(n_agents) != n_agents or n_agents < 1:
            raise ValueError(f"n_agents must be a whole number of at least 1 (got {n_agents})")
        self.world = world
        self.config = world.config
        self.n_agents = int(n_agents)
        self.device = world.device

    def reset(self, scene: torch.Tensor, starts: Pose | torch.Tensor | None = None) -> TeamState3D:
        """Fresh episodes on the scenes [B]. ``starts``: a ``Pose`` of [B, K] fields, or cells long [B, K] (each
        camera then at a pan drawn uniformly, the level tilt, zoom 0), K distinct free cells per episode; or
        None: camera 0 drawn exactly as ``World3D.reset`` draws (so K = 1 is the single-camera world), each
        further camera at a free cell drawn uniformly among those not taken, at a pan drawn uniformly."""
        w, k = self.world, self.n_agents
        scene = torch.as_tensor(scene, dtype=torch.long, device=self.device).reshape(-1)
        b = scene.shape[0]
        if starts is None:
            pose = self._draw(scene)
        else:
            given = _as_team_pose(w, starts, b, k)
            pose = given if isinstance(given, Pose) else self._orient(given)
            self._check(scene, pose)
        first = w.reset(scene, Pose(pose.cell[:, 0], pose.pan[:, 0], pose.tilt[:, 0], pose.zoom[:, 0]))
        return TeamState3D(scene, pose.cell, pose.pan, pose.tilt, pose.zoom, first.covered, first.steps)

    def _level(self) -> int:
        """The tilt level nearest the horizontal (world3d.md §4's start)."""
        tilts = self.config.tilts_deg
        return min(range(len(tilts)), key=lambda i: abs(tilts[i]))

    def _orient(self, cells: torch.Tensor) -> Pose:
        """Given cells [B, K]: pans drawn uniformly, the level tilt, zoom 0."""
        pan = torch.randint(self.config.pan_steps, cells.shape, generator=self.world.generator, device=self.device)
        return Pose(cells, pan, torch.full_like(cells, self._level()), torch.zeros_like(cells))

    def _draw(self, scene: torch.Tensor) -> Pose:
        w = self.world
        first = w.reset(scene)  # camera 0: the world's own draw, from its generator
        cells, pans = [first.cell], [first.pan]
        taken = torch.zeros_like(w.free[scene])
        taken.scatter_(1, first.cell[:, None], True)
        for _ in range(1, self.n_agents):
            free = w.free[scene] & ~taken
            if not bool(free.any(-1).all()):
                raise ValueError(f"a scene has fewer than {self.n_agents} free cells")
            cell = torch.multinomial(free.float(), 1, generator=w.generator).squeeze(1)
            pan = torch.randint(self.config.pan_steps, cell.shape, generator=w.generator, device=self.device)
            taken.scatter_(1, cell[:, None], True)
            cells.append(cell)
            pans.append(pan)
        cell, pan = torch.stack(cells, 1), torch.stack(pans, 1)
        return Pose(cell, pan, torch.full_like(cell, self._level()), torch.zeros_like(cell))

    def _check(self, scene: torch.Tensor, pose: Pose) -> None:
        """Given starts: on the lattice, free, and distinct within an episode (ValueError, one line)."""
        c = self.config
        limits = {"cell": c.n_cells, "pan": c.pan_steps, "tilt": len(c.tilts_deg), "zoom": c.n_zooms}
        for name, limit in limits.items():
            value = getattr(pose, name)
            if bool(((value < 0) | (value >= limit)).any()):
                raise ValueError(f"a start {name} is outside 0 .. {limit - 1}")
        if not bool(self.world.free[scene[:, None], pose.cell].all()):
            raise ValueError("a start cell collides with the mesh")
        cell = pose.cell
        if bool((cell[:, :, None] == cell[:, None, :]).sum((1, 2)).gt(self.n_agents).any()):
            raise ValueError("two agents start in the same cell")

    def seen(self, state: TeamState3D) -> torch.Tensor:
        """uint8 [B, K, W]: the targets each camera's current pose sees, packed."""
        w = self.world
        pose = w.pose_index(state.cell, state.pan, state.tilt, state.zoom)
        return w.visible[state.scene[:, None], pose]

    def move(
        self, state: TeamState3D, action: torch.Tensor
    ) -> tuple[TeamState3D, torch.Tensor, torch.Tensor, torch.Tensor]:
        """The poses after ``action`` [B, K] (no sensing): (state, collided, bumped, blocked), each [B, K]."""
        b, k = state.cell.shape
        moved, hit, blocked = self.world.move(state.flat(), action.reshape(-1))
        cell, bumped = resolve_moves(state.cell, moved.cell.view(b, k))  # team.md §1: agent-agent collisions
        pan, tilt, zoom = (x.view(b, k) for x in (moved.pan, moved.tilt, moved.zoom))
        new = state.replace(cell=cell, pan=pan, tilt=tilt, zoom=zoom)
        return new, hit.view(b, k) | bumped, bumped, blocked.view(b, k)

    def step(self, state: TeamState3D, action: torch.Tensor) -> TeamStep3D:
        """One step of every camera of every episode at once (module docstring); ``state`` is not modified."""
        w, c = self.world, self.config
        action = torch.as_tensor(action, dtype=torch.long, device=self.device).reshape(state.cell.shape)
        moved, collided, bumped, blocked = self.move(state, action)
        seen = self.seen(moved)
        view = seen[:, 0]
        for j in range(1, state.n_agents):  # what any camera sees is seen by the team
            view = view | seen[:, j]
        new_bits = view & ~state.covered
        covered = state.covered | view
        new = count(new_bits)
        steps = state.steps + 1
        # the single camera's expression, term for term, so that K = 1 is World3D.step bit for bit
        reward = -c.w1 - c.w2 * collided.sum(-1).float() + c.w3 * new.float()
        terminated = (covered == w.targets_packed[state.scene]).all(-1)
        truncated = ~terminated & (steps >= c.max_steps)
        out = moved.replace(covered=covered, steps=steps)
        return TeamStep3D(out, reward, terminated, truncated, collided, bumped, blocked, new)

    def fraction_covered(self, state: TeamState3D) -> torch.Tensor:
        """[B]: the share of the targets the team has seen."""
        return count(state.covered).float() / self.world.targets[state.scene].sum(-1).clamp(min=1).float()

    def return_bound(self, state: TeamState3D) -> torch.Tensor:
        """float64 [B]: at most the team's return still to come (``deepcov.sim.interface.return_bound``)."""
        return return_bound(self.config, count(self.world.targets_packed[state.scene] & ~state.covered))


def team_starts(world: World3D, start: State3D, k: int, seed: int) -> Pose:
    """Team starts [B, K] for single-camera starts ``start`` [B]: camera 0 at episode i's start pose, cameras
    1..K-1 at the first cells of a permutation (a generator seeded ``seed + i``) of the free cells episode i's
    start reaches, each at a pan drawn from that generator, the level tilt and zoom 0. So the K-camera starts are
    the (K-1)-camera starts and one more, and no camera starts walled off from the others."""
    if k < 1:
        raise ValueError(f"a team needs at least 1 camera (got {k})")
    config = world.config
    level = min(range(len(config.tilts_deg)), key=lambda i: abs(config.tilts_deg[i]))
    rows, labels = [], {}
    for i in range(start.batch_size):
        scene, cell = int(start.scene[i]), int(start.cell[i])
        if scene not in labels:
            labels[scene] = distances.components(world.next_cell, world.passable[scene]).cpu()
        label = labels[scene]
        reach = label == label[cell]
        reach[cell] = False
        cells = reach.nonzero().squeeze(1)
        if cells.numel() < k - 1:
            raise ValueError(f"episode {i}: its start reaches fewer than {k} free cells")
        gen = torch.Generator().manual_seed(seed + i)
        order = torch.randperm(cells.numel(), generator=gen)[: k - 1]
        pans = torch.randint(config.pan_steps, (k - 1,), generator=gen)
        first = [int(start.pan[i]), int(start.tilt[i]), int(start.zoom[i])]
        rows.append([[cell, *first]] + [[int(cells[o]), int(p), level, 0] for o, p in zip(order, pans, strict=True)])
    poses = torch.tensor(rows, dtype=torch.long, device=world.device)  # [B, K, 4]
    return Pose(*poses.unbind(-1))


class TeamGreedy3D:
    """Each camera greedy next-best-view (``deepcov.sim3d.planners.GreedyNBV``) on the shared coverage, in agent
    order, as ``deepcov.sim.team.TeamGreedy`` in 2D: camera j acts as if the targets its predecessors' chosen views
    see this step were seen already, and stays (its camera change kept) where its move would end in a cell a
    teammate holds or has chosen; so the greedy team never walks into itself (a teammate refused by another rule can
    still make a move collide). Call ``policy(team, state) -> [B, K]`` actions."""

    name = "greedy-team"

    def __init__(self):
        self.greedy = GreedyNBV()

    def __call__(self, team: TeamWorld3D, state: TeamState3D) -> torch.Tensor:
        w = team.world
        covered, actions, taken = state.covered, [], state.cell.clone()  # taken: cells others hold or will
        for j in range(state.n_agents):
            agent = state.agent(j).replace(covered=covered)
            action = self.greedy(w, agent)
            moved, _, _ = w.move(agent, action)
            others = torch.cat([taken[:, :j], taken[:, j + 1 :]], 1)
            clash = (moved.cell[:, None] == others).any(1) & (moved.cell != agent.cell)
            _, dpan, dtilt, zoom = w.decode_action(action)
            action = torch.where(clash, w.encode_action(torch.zeros_like(action), dpan, dtilt, zoom), action)
            moved = moved.replace(cell=torch.where(clash, agent.cell, moved.cell))
            taken[:, j] = moved.cell
            actions.append(action)
            covered = covered | w.seen(moved)
        return torch.stack(actions, 1)


def run_team3d(team: TeamWorld3D, state: TeamState3D, policy) -> dict[str, torch.Tensor]:
    """Run ``policy(team, state) -> [B, K]`` until every episode ends (``deepcov.sim.play.play``); returns, each
    [B]: "steps" (steps taken), "success" (every target seen), "collisions" (cameras that collided, summed over
    the steps), "return" (the team's) and "fraction_covered" (the share of the targets seen when it ended)."""
    played = play(team, policy, state)
    return {
        "steps": played.steps,
        "success": played.success,
        "collisions": played.collisions,
        "return": played.reward,
        "fraction_covered": team.fraction_covered(played.state),
    }
