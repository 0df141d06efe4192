"""The classical planners of the 3D world (world3d.md §8): greedy next-best-view and cover-then-tour.

A planner is a policy ``policy(world, state) -> LongTensor [B]`` like the 2D baselines. Both see the
world's own tables (what each pose sees, which cells are free) and nothing a learner could not compute.

- ``GreedyNBV``: the action whose pose sees the most targets not yet seen (ties to the lowest action); when
  no action sees anything new, one step towards the nearest pose that does (ties to the pose seeing most).
- ``CoverThenTour``: at the first step of an episode, view sequences are planned and walked, and the
  shortest walk is kept: a fewest-views cover of the targets (``bound``'s integer program) and the views
  of the best-rate sequence below, each ordered by the shortest open tour from the start pose (exact for
  up to ``EXACT_TOUR`` views, OR-Tools beyond) and improved by substituting views; the best-rate sequence
  itself (always the pose seeing most new targets per step to reach it); and greedy next-best-view's own
  walk, so it is never worse than greedy. Walking: between views the agent takes the step towards the
  next view that sees most new targets, and a view whose targets were all seen on the way is dropped.
"""

from __future__ import annotations

import numpy as np
import torch

from deepcov.sim3d import distances
from deepcov.sim3d.world import State3D, World3D, count, unpack

EXACT_TOUR = 11  # views ordered by exact dynamic programming up to this many, by OR-Tools beyond
TOUR_SECONDS = 0.3  # OR-Tools' time per tour


class Geometry:
    """Per scene, the steps between cells and between orientations (cached: a scene's lattice is fixed)."""

    def __init__(self, world: World3D):
        self.world = world
        self.orients = distances.orientation_steps(world.config, world.device)
        self._cells: dict[int, torch.Tensor] = {}

    def cells(self, scene: int) -> torch.Tensor:
        if scene not in self._cells:
            self._cells[scene] = distances.cell_steps(self.world.next_cell, self.world.passable[scene])
        return self._cells[scene]

    def steps_to(self, scene: int, cell, orient, to_cell, to_orient) -> torch.Tensor:
        """Steps from poses (cell, orient) [K] to the pose (to_cell, to_orient): [K]."""
        return torch.maximum(self.cells(scene)[cell, to_cell], self.orients[orient, to_orient])

    def steps_from(self, scene: int, cell: int, orient: int) -> torch.Tensor:
        """[C * O] steps from one pose to every pose."""
        return distances.pose_steps(self.cells(scene), self.orients, cell, orient).reshape(-1)


def try_actions(world: World3D, state: State3D) -> tuple[State3D, torch.Tensor, torch.Tensor]:
    """Every action from every state: (moved states [B * A], new targets seen [B, A], collided [B, A])."""
    b, a = state.batch_size, world.config.n_actions
    rows = torch.arange(b, device=world.device).repeat_interleave(a)
    tried = state.index(rows)
    moved, collided, _ = world.move(tried, torch.arange(a, device=world.device).repeat(b))
    gain = count(world.seen(moved) & ~tried.covered).view(b, a)
    return moved, gain, collided.view(b, a)


def orientation_of(world: World3D, state: State3D) -> torch.Tensor:
    return world.orientation(state.pan, state.tilt, state.zoom)


def step_towards(world: World3D, geometry: Geometry, state: State3D, row: int, moved, gain, collided, pose: int):
    """The action of ``row`` that brings it one step nearer ``pose`` (seeing most new targets on the way)."""
    o = world.config.n_orientations
    a = world.config.n_actions
    cand = slice(row * a, (row + 1) * a)
    scene = int(state.scene[row])
    left = geometry.steps_to(scene, moved.cell[cand], orientation_of(world, moved.index(cand)), pose // o, pose % o)
    score = torch.where(collided[row], distances.FAR, left) * (world.n_points + 1) - gain[row]
    return int(score.argmin())


class GreedyNBV:
    """Greedy next-best-view (module docstring)."""

    name = "greedy"

    def __init__(self):
        self.geometry: Geometry | None = None

    def __call__(self, world: World3D, state: State3D) -> torch.Tensor:
        if self.geometry is None or self.geometry.world is not world:
            self.geometry = Geometry(world)
        moved, gain, collided = try_actions(world, state)
        gain = torch.where(collided, -1, gain)
        action = gain.argmax(dim=1)
        finished = (state.covered == world.targets_packed[state.scene]).all(-1)
        for row in ((gain.amax(dim=1) <= 0) & ~finished).nonzero().flatten().tolist():
            target = nearest_useful_pose(world, self.geometry, state, row)
            action[row] = step_towards(world, self.geometry, state, row, moved, gain, collided, target)
        return action


def nearest_useful_pose(world: World3D, geometry: Geometry, state: State3D, row: int) -> int:
    """The pose nearest row's pose that sees a target not yet seen (ties to the one seeing most)."""
    scene = int(state.scene[row])
    useful = count(world.visible[scene] & ~state.covered[row])  # [C * O]
    useful = useful * world.free[scene].repeat_interleave(world.config.n_orientations)
    steps = geometry.steps_from(scene, int(state.cell[row]), int(orientation_of(world, state)[row]))
    score = torch.where(useful > 0, steps.clamp(min=1), distances.FAR) * (world.n_points + 1) - useful
    return int(score.argmin())


def open_tour(cost: np.ndarray) -> list[int]:
    """The order of views 1..K that minimises cost[0 -> first] + ... along an open path from node 0.

    cost [K + 1, K + 1] (node 0 the start). Exact for K <= EXACT_TOUR, OR-Tools' guided local search beyond.
    """
    k = cost.shape[0] - 1
    if k <= 1:
        return list(range(1, k + 1))
    if k <= EXACT_TOUR:
        return _held_karp(cost)
    return _ortools_tour(cost)


def _held_karp(cost: np.ndarray) -> list[int]:
    k = cost.shape[0] - 1
    c = cost[1:, 1:]
    full = 1 << k
    best = np.full((full, k), np.inf)
    parent = np.full((full, k), -1, dtype=np.int64)
    for j in range(k):
        best[1 << j, j] = cost[0, j + 1]
    for mask in range(1, full):
        row = best[mask]
        if not np.isfinite(row).any():
            continue
        via = row[:, None] + c  # [last, next]
        nxt = via.min(0)
        arg = via.argmin(0)
        for j in range(k):
            if not mask >> j & 1 and nxt[j] < best[mask | 1 << j, j]:
                best[mask | 1 << j, j] = nxt[j]
                parent[mask | 1 << j, j] = arg[j]
    mask, last = full - 1, int(best[full - 1].argmin())
    order = []
    while last >= 0:
        order.append(last + 1)
        mask, last = mask & ~(1 << last), int(parent[mask, last])
    return order[::-1]


def _ortools_tour(cost: np.ndarray) -> list[int]:
    try:
        from ortools.constraint_solver import pywrapcp, routing_enums_pb2
    except ImportError:
        raise ImportError("cover-then-tour needs OR-Tools for long tours: pip install 'deepcov[3d]'") from None
    n = cost.shape[0]
    matrix = np.zeros((n + 1, n + 1), dtype=np.int64)  # node n: a free end, so the tour is an open path
    matrix[:n, :n] = np.rint(cost).astype(np.int64)
    manager = pywrapcp.RoutingIndexManager(n + 1, 1, [0], [n])
    routing = pywrapcp.RoutingModel(manager)
    transit = routing.RegisterTransitCallback(lambda i, j: int(matrix[manager.IndexToNode(i), manager.IndexToNode(j)]))
    routing.SetArcCostEvaluatorOfAllVehicles(transit)
    params = pywrapcp.DefaultRoutingSearchParameters()
    params.first_solution_strategy = routing_enums_pb2.FirstSolutionStrategy.PATH_CHEAPEST_ARC
    params.local_search_metaheuristic = routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH
    params.time_limit.FromMilliseconds(int(TOUR_SECONDS * 1000))
    solution = routing.SolveWithParameters(params)
    order, index = [], routing.Start(0)
    while not routing.IsEnd(index):
        node = manager.IndexToNode(index)
        if 0 < node < n:
            order.append(node)
        index = solution.Value(routing.NextVar(index))
    return order


class CoverThenTour:
    """Cover-then-tour (module docstring); plans each episode at its first step, then replays the plan."""

    name = "cover-then-tour"

    def __init__(self, time_limit: float = 10.0):
        self.time_limit = time_limit
        self.geometry: Geometry | None = None
        self.plans: dict[int, list[int]] = {}

    def __call__(self, world: World3D, state: State3D) -> torch.Tensor:
        if self.geometry is None or self.geometry.world is not world:
            self.geometry = Geometry(world)
        action = torch.zeros(state.batch_size, dtype=torch.long, device=world.device)
        for row in range(state.batch_size):
            if int(state.steps[row]) == 0 or row not in self.plans:
                self.plans[row] = self.plan(world, state.index(torch.tensor([row], device=world.device)))
            # a finished plan stays put (its episode is over, or it ran out of steps)
            action[row] = self.plans[row].pop(0) if self.plans[row] else int(state.zoom[row])
        return action

    def plan(self, world: World3D, start: State3D) -> list[int]:
        """The actions that cover every target from ``start`` (batch 1): the shorter walk of two view
        sequences, the fewest-views cover in its shortest tour (improved by substituting views) and the
        sequence that always goes to the pose seeing most new targets per step."""
        from deepcov.sim3d.bound import min_views

        scene = int(start.scene[0])
        o = world.config.n_orientations
        here = int(start.cell[0]) * o + int(orientation_of(world, start)[0])
        rate = self.rate_sequence(world, start)
        walks = [self.walk(world, start, rate)]
        for views in (min_views(world, scene, time_limit=self.time_limit).views, rate):
            order = [[here, *views][i] for i in open_tour(self.cost_matrix(scene, [here, *views]))]
            walks.append(self.walk(world, start, self.substitute(world, scene, here, order)))
        walks.append(greedy_walk(world, self.geometry, start))
        return min(walks, key=len)

    def cost_matrix(self, scene: int, nodes: list[int]) -> np.ndarray:
        """[K, K] steps between the poses ``nodes``, at least 1 (a view is taken after a step)."""
        o = self.geometry.world.config.n_orientations
        idx = torch.tensor(nodes, device=self.geometry.world.device)
        cells = self.geometry.cells(scene)
        cost = torch.maximum(cells[idx // o][:, idx // o], self.geometry.orients[idx % o][:, idx % o]).clamp(min=1)
        return cost.cpu().numpy().astype(np.float64)

    def substitute(
        self, world: World3D, scene: int, here: int, order: list[int], fixed: list[int] | None = None
    ) -> list[int]:
        """Replace each view by the pose nearest its neighbours in the tour that still sees the targets no
        other view of the tour (nor of ``fixed``: a teammate's views) sees, until no replacement shortens the
        tour."""
        sees = unpack(world.visible[scene], world.n_points)  # [P, N]
        usable = world.free[scene].repeat_interleave(world.config.n_orientations)
        o = world.config.n_orientations
        order = list(order)
        for _ in range(4):
            changed = False
            for i, view in enumerate(order):
                others = order[:i] + order[i + 1 :] + list(fixed or [])
                own = sees[view] & ~(sees[others].any(0) if others else torch.zeros_like(sees[view]))
                fits = sees[:, own].all(1) & usable
                prev = order[i - 1] if i else here
                cost = self.geometry.steps_from(scene, prev // o, prev % o).clamp(min=1)
                if i + 1 < len(order):
                    nxt = order[i + 1]
                    cost = cost + self.geometry.steps_from(scene, nxt // o, nxt % o).clamp(min=1)
                cost = torch.where(fits, cost, distances.FAR)
                best = int(cost.argmin())
                if cost[best] < cost[view]:
                    order[i], changed = best, True
            if not changed:
                break
        return order

    def rate_sequence(self, world: World3D, start: State3D) -> list[int]:
        """Views chosen one after another: the pose seeing most new targets per step to reach it."""
        scene = int(start.scene[0])
        o = world.config.n_orientations
        sees = world.visible[scene]  # [P, W]
        usable = world.free[scene].repeat_interleave(o)
        covered = start.covered[0].clone()
        here = here_pose(world, start)
        order = []
        while True:
            gain = count(sees & ~covered) * usable
            if int(gain.max()) == 0:
                return order
            steps = self.geometry.steps_from(scene, here // o, here % o).clamp(min=1)
            rate = gain.double() / steps.double()
            best = int(torch.where(rate == rate.max(), -steps, -distances.FAR).argmax())
            order.append(best)
            covered |= sees[best]
            here = best

    def walk(self, world: World3D, state: State3D, order: list[int]) -> list[int]:
        """Go to each view in turn, dropping views whose targets were all seen on the way."""
        actions = []
        goal = world.targets_packed[state.scene]
        pending = list(order)
        while pending and not bool((state.covered == goal).all()) and len(actions) < world.config.max_steps:
            view = pending[0]
            sees = world.visible[state.scene[0], view]
            if not bool((sees & ~state.covered[0]).any()):
                pending.pop(0)
                continue
            moved, gain, collided = try_actions(world, state)
            act = step_towards(world, self.geometry, state, 0, moved, gain, collided, view)  # at the view: stay
            state = world.step(state, torch.tensor([act], device=world.device)).state
            actions.append(act)
            if here_pose(world, state) == view:
                pending.pop(0)
        return actions


def greedy_walk(world: World3D, geometry: Geometry, state: State3D) -> list[int]:
    """The actions of ``GreedyNBV`` from ``state`` (batch 1) until every target is seen."""
    greedy = GreedyNBV()
    greedy.geometry = geometry
    goal = world.targets_packed[state.scene]
    actions = []
    while not bool((state.covered == goal).all()) and len(actions) < world.config.max_steps:
        act = greedy(world, state)
        state = world.step(state, act).state
        actions.append(int(act[0]))
    return actions


def here_pose(world: World3D, state: State3D) -> int:
    return int(world.pose_index(state.cell, state.pan, state.tilt, state.zoom)[0])


PLANNERS = {"greedy": GreedyNBV, "cover-then-tour": CoverThenTour}
