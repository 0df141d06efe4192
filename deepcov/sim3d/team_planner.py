"""Team cover-then-tour: the single camera's cover-then-tour (world3d.md §8) split among K cameras (§13).

At the first step of an episode the team plans on a copy of the episode and keeps the shortest of its walks:

- Routes of two view sets. "cover": the fewest views that see every target (``bound.min_views``'s integer
  program, the single camera's cover). "bound": the views of the team bound's integer program
  (``team_bound``: a cover in which each camera has few views far from its own start, so spread among the
  cameras). Each set is split among the cameras and ordered by OR-Tools' vehicle routing: one vehicle per camera
  from its own start pose, open routes (every vehicle ends at a dummy node at 0 steps from everything), arc costs
  the pose steps between views (``CoverThenTour.cost_matrix``: at least 1, a view is taken after a step), the
  makespan minimised (a "steps" dimension with a global span cost; the total steps break ties), within
  ``ROUTE_SECONDS``. "bound-own": the bound's views as the program assigned them, each camera's in its shortest
  open tour (``planners.open_tour``). Each route is then improved by the single camera's view substitution, a
  view's own targets being those no view of any route sees.
- Walking, the cameras in agent order each step: a camera takes the step towards its next view that sees most
  new targets (the single camera's walking), drops a view whose targets are seen (or claimed this step by a
  teammate's chosen view), and never moves into a cell a teammate holds or has chosen (as the greedy team does),
  so the team never collides with itself. A camera with no views left acts as greedy next-best-view on the
  coverage its teammates claim. If the team makes no progress (nothing new seen, no view reached, no camera
  nearer its next view) for ``PATIENCE`` steps, every camera turns greedy for the rest of the walk, so no
  deadlock lasts.
- The greedy team's own walk (``TeamGreedy3D``), so the planner is never worse than the greedy team.

The kept walk's actions are then replayed (the team world is deterministic). A row whose replay runs out before
its episode ends (it cannot, unless the state was changed under the policy) takes the greedy team's action.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from deepcov.sim3d.bound import min_views
from deepcov.sim3d.planners import (
    CoverThenTour,
    Geometry,
    nearest_useful_pose,
    open_tour,
    orientation_of,
    step_towards,
    try_actions,
)
from deepcov.sim3d.team import TeamGreedy3D, TeamState3D, TeamWorld3D
from deepcov.sim3d.team_bound import team_bound

STATE_FIELDS = tuple(f.name for f in dataclasses.fields(TeamState3D))
ROUTE_SECONDS = 0.3  # OR-Tools' time per team routing
BOUND_SECONDS = 2.0  # HiGHS's time for the team bound's program, whose views the planner also routes
PATIENCE = 3  # steps without progress before the plan gives way to greedy
SPAN_COST = 100  # the makespan's weight against the total steps in the routing objective


def row_of(state: TeamState3D, row: int) -> TeamState3D:
    """Episode ``row`` of ``state`` as a batch of 1."""
    return TeamState3D(*(getattr(state, f)[row : row + 1] for f in STATE_FIELDS))


def team_poses(team: TeamWorld3D, state: TeamState3D) -> list[int]:
    """The pose index (cell * O + orientation) of every camera of ``state`` (batch 1)."""
    w = team.world
    return w.pose_index(state.cell[0], state.pan[0], state.tilt[0], state.zoom[0]).tolist()


def route(cost: np.ndarray, k: int, seconds: float = ROUTE_SECONDS) -> list[list[int]]:
    """Views K .. n - 1 of ``cost`` [n, n] (nodes 0 .. K - 1 the cameras' starts) split among K open routes with
    the makespan minimised (module docstring): per camera, its views in order (node indices)."""
    try:
        from ortools.constraint_solver import pywrapcp, routing_enums_pb2
    except ImportError:
        raise ImportError("team cover-then-tour needs OR-Tools: pip install 'deepcov[3d]'") from None
    n = cost.shape[0]
    if n == k:
        return [[] for _ in range(k)]
    matrix = np.zeros((n + 1, n + 1), dtype=np.int64)  # node n: the free end of every route
    matrix[:n, :n] = np.rint(cost).astype(np.int64)
    manager = pywrapcp.RoutingIndexManager(n + 1, k, list(range(k)), [n] * k)
    routing = pywrapcp.RoutingModel(manager)
    transit = routing.RegisterTransitCallback(lambda i, j: int(matrix[manager.IndexToNode(i), manager.IndexToNode(j)]))
    routing.SetArcCostEvaluatorOfAllVehicles(transit)
    routing.AddDimension(transit, 0, int(matrix.sum()) + 1, True, "steps")
    routing.GetDimensionOrDie("steps").SetGlobalSpanCostCoefficient(SPAN_COST)
    params = pywrapcp.DefaultRoutingSearchParameters()
    params.first_solution_strategy = routing_enums_pb2.FirstSolutionStrategy.PATH_CHEAPEST_ARC
    params.local_search_metaheuristic = routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH
    params.time_limit.FromMilliseconds(int(seconds * 1000))
    solution = routing.SolveWithParameters(params)
    if solution is None:
        raise RuntimeError("team routing: OR-Tools found no routes")
    routes = []
    for vehicle in range(k):
        order, index = [], solution.Value(routing.NextVar(routing.Start(vehicle)))
        while not routing.IsEnd(index):
            order.append(manager.IndexToNode(index))
            index = solution.Value(routing.NextVar(index))
        routes.append(order)
    return routes


class TeamCoverThenTour:
    """Team cover-then-tour (module docstring): ``policy(team, state) -> LongTensor [B, K]``, planning each
    episode at its first step, then replaying the plan.

    time_limit: the set cover's (``min_views``); route_seconds: OR-Tools' per routing; bound_seconds: the team
    bound's program's (its views are the second view set; 0: the cover only); keep_greedy: keep the greedy team's
    walk when it is shorter."""

    name = "team-cover-then-tour"

    def __init__(
        self,
        time_limit: float = 10.0,
        route_seconds: float = ROUTE_SECONDS,
        bound_seconds: float = BOUND_SECONDS,
        keep_greedy: bool = True,
    ):
        self.time_limit = time_limit
        self.route_seconds = route_seconds
        self.bound_seconds = bound_seconds
        self.keep_greedy = keep_greedy
        self.single: CoverThenTour | None = None  # its cost matrix and substitution, on this world's geometry
        self.plans: dict[int, list[list[int]]] = {}
        self.chosen: dict[int, str] = {}  # per row: "plan" or "greedy", the walk kept
        self.last = ""

    def _geometry(self, team: TeamWorld3D) -> Geometry:
        if self.single is None or self.single.geometry.world is not team.world:
            self.single = CoverThenTour(self.time_limit)
            self.single.geometry = Geometry(team.world)
        return self.single.geometry

    def __call__(self, team: TeamWorld3D, state: TeamState3D) -> torch.Tensor:
        self._geometry(team)
        action = torch.zeros(state.batch_size, state.n_agents, dtype=torch.long, device=team.device)
        lost = []
        for row in range(state.batch_size):
            if int(state.steps[row]) == 0 or row not in self.plans:
                self.plans[row] = self.plan(team, row_of(state, row))
                self.chosen[row] = self.last
            if self.plans[row]:
                action[row] = torch.tensor(self.plans[row].pop(0), device=team.device)
            else:
                lost.append(row)
        if lost:  # a replay that ran out (module docstring): the greedy team's action
            rows = torch.tensor(lost, device=team.device)
            action[rows] = TeamGreedy3D()(team, row_of_many(state, rows))
        return action

    def plan(self, team: TeamWorld3D, start: TeamState3D) -> list[list[int]]:
        """The joint actions (a list of K per step) that see every target from ``start`` (batch 1): the shortest
        of the candidate routes' walks and the greedy team's (module docstring)."""
        walks = {name: self.walk(team, start, routes) for name, routes in self.candidates(team, start).items()}
        if self.keep_greedy:
            walks["greedy"] = greedy_team_walk(team, start)
        self.last = min(walks, key=lambda n: len(walks[n]))
        return walks[self.last]

    def candidates(self, team: TeamWorld3D, start: TeamState3D) -> dict[str, list[list[int]]]:
        """Per camera, the poses to visit in order, from two view sets (module docstring): "cover", the fewest
        views routed; "bound", the team bound's views routed; "bound-own", the bound's views as it assigned
        them, each camera's in its shortest open tour."""
        w, scene = team.world, int(start.scene[0])
        cover = min_views(w, scene, time_limit=self.time_limit)
        here = team_poses(team, start)
        out = {"cover": self.routes(scene, here, cover.views)}
        if self.bound_seconds > 0:
            views_of = team_bound(w, start, self.single.geometry, cover, self.bound_seconds).views_of
            if any(views_of):
                out["bound"] = self.routes(scene, here, [v for vs in views_of for v in vs])
                own = []
                for j, views in enumerate(views_of):
                    nodes = [here[j], *views]
                    own.append([nodes[i] for i in open_tour(self.single.cost_matrix(scene, nodes))])
                out["bound-own"] = self.substitute(w, scene, here, own)
        return out

    def routes(self, scene: int, here: list[int], views: list[int]) -> list[list[int]]:
        """``views`` split among the cameras at poses ``here`` and ordered (module docstring): per camera, poses."""
        nodes = here + views
        order = route(self.single.cost_matrix(scene, nodes), len(here), self.route_seconds)
        return self.substitute(self.single.geometry.world, scene, here, [[nodes[i] for i in r] for r in order])

    def substitute(self, world, scene: int, here: list[int], routes: list[list[int]]) -> list[list[int]]:
        """Each route improved by ``CoverThenTour.substitute``, the other routes' views counting as seen."""
        routes = [list(r) for r in routes]
        for j, r in enumerate(routes):
            if r:
                others = [v for i, o in enumerate(routes) if i != j for v in o]
                routes[j] = self.single.substitute(world, scene, here[j], r, fixed=others)
        return routes

    def walk(self, team: TeamWorld3D, state: TeamState3D, routes: list[list[int]]) -> list[list[int]]:
        """Walk the routes from ``state`` (batch 1) until every target is seen (module docstring): the actions."""
        w, geometry = team.world, self.single.geometry
        scene, o, k = int(state.scene[0]), w.config.n_orientations, state.n_agents
        goal = w.targets_packed[state.scene]
        pending = [list(r) for r in routes]
        actions: list[list[int]] = []
        greedy, still = False, 0
        while not bool((state.covered == goal).all()) and len(actions) < w.config.max_steps:
            before, seen = self._left(team, state, pending), state.covered
            covered, taken, joint = state.covered.clone(), state.cell.clone(), []
            for j in range(k):
                agent = state.agent(j).replace(covered=covered)
                while pending[j] and not bool((w.visible[scene, pending[j][0]] & ~covered[0]).any()):
                    pending[j].pop(0)  # seen on the way, or claimed by a teammate this step
                moved, gain, collided = try_actions(w, agent)
                others = torch.cat([taken[0, :j], taken[0, j + 1 :]])
                clash = (moved.cell[:, None] == others[None]).any(1) & (moved.cell != agent.cell)
                blocked = collided | clash[None]
                if bool((covered == goal).all()):
                    act = int(agent.zoom[0])  # nothing left to see: stay
                elif pending[j] and not greedy:
                    act = step_towards(w, geometry, agent, 0, moved, gain, blocked, pending[j][0])
                else:
                    act = greedy_action(w, geometry, agent, moved, gain, blocked)
                taken[0, j] = moved.cell[act]
                pose = int(moved.cell[act]) * o + int(orientation_of(w, moved.index(torch.tensor([act])))[0])
                covered = covered | w.visible[scene, pose]
                joint.append(act)
            state = team.step(state, torch.tensor([joint], device=w.device)).state
            actions.append(joint)
            reached = [bool(p) and here == p[0] for p, here in zip(pending, team_poses(team, state), strict=True)]
            for j in np.flatnonzero(reached):
                pending[j].pop(0)
            progress = any(reached) or bool((state.covered != seen).any()) or self._left(team, state, pending) < before
            still = 0 if progress else still + 1
            greedy |= still >= PATIENCE
        return actions

    def _left(self, team: TeamWorld3D, state: TeamState3D, pending: list[list[int]]) -> int:
        """The steps every camera still has to its next view, summed (the walk's measure of progress)."""
        geometry, o = self.single.geometry, team.world.config.n_orientations
        scene = int(state.scene[0])
        orient = team.world.orientation(state.pan[0], state.tilt[0], state.zoom[0])
        left = 0
        for j, views in enumerate(pending):
            if views:
                cell = state.cell[0, j : j + 1]
                left += int(geometry.steps_to(scene, cell, orient[j : j + 1], views[0] // o, views[0] % o)[0])
        return left


def greedy_action(world, geometry: Geometry, agent, moved, gain, blocked) -> int:
    """``GreedyNBV``'s action for ``agent`` (batch 1), the ``blocked`` [1, A] actions left out."""
    gain = torch.where(blocked, -1, gain)
    if int(gain.max()) > 0:
        return int(gain.argmax())
    target = nearest_useful_pose(world, geometry, agent, 0)
    return step_towards(world, geometry, agent, 0, moved, gain, blocked, target)


def greedy_team_walk(team: TeamWorld3D, state: TeamState3D) -> list[list[int]]:
    """The actions of ``TeamGreedy3D`` from ``state`` (batch 1) until every target is seen."""
    greedy = TeamGreedy3D()
    goal = team.world.targets_packed[state.scene]
    actions = []
    while not bool((state.covered == goal).all()) and len(actions) < team.config.max_steps:
        act = greedy(team, state)
        state = team.step(state, act).state
        actions.append(act[0].tolist())
    return actions


def row_of_many(state: TeamState3D, rows: torch.Tensor) -> TeamState3D:
    """The episodes ``rows`` of ``state``."""
    return TeamState3D(*(getattr(state, f)[rows] for f in STATE_FIELDS))
