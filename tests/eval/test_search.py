"""Search at decision time (``deepcov.eval.search``): budget one is the greedy policy, search never scores
below greedy, the same seed gives the same plans, the world's mirror symmetry, and the ``--search`` option; the
same in the 3D world and for teams (2D and 3D), the joint expansion, and what is refused (planners, mirror
outside the 2D world)."""

from __future__ import annotations

import pytest
import torch
from cli_run import one_line_error, run_json
from tiny import tiny_3d

from deepcov.eval import scoring3d
from deepcov.eval.scoring import run_episodes
from deepcov.eval.search import (
    MIRROR_MOVES,
    Actions,
    Search,
    SearchSpec,
    mirror_actions,
    mirror_state,
    q_function,
)
from deepcov.sim import observations
from deepcov.sim.cases import Cases
from deepcov.sim.config import WorldConfig
from deepcov.sim.interface import flat_to_joint
from deepcov.sim.oracle import case_optimal_steps
from deepcov.sim.policies import GreedyPolicy, rollout
from deepcov.sim.team import TeamWorld, observation_size, observe, run_team
from deepcov.sim.world import World
from deepcov.sim3d.cases import Case3D, build_cases
from deepcov.sim3d.planners import GreedyNBV
from deepcov.sim3d.team import TeamWorld3D, run_team3d


class LinearQ:
    """A fixed random linear Q-function on the plain observation: a poor greedy policy, so search has work."""

    def __init__(self, world: World, seed: int = 0):
        g = torch.Generator().manual_seed(seed)
        self.w = torch.randn(observations.plain_size(world.config), world.config.n_actions, generator=g)

    def q_values(self, world, state):
        return observations.plain(world, state) @ self.w

    def __call__(self, world, state):
        return self.q_values(world, state).argmax(-1)


@pytest.fixture(scope="module")
def setup():
    world = World(WorldConfig(max_steps=12, n_points=5), seed=0)
    state = world.reset(batch_size=4)
    cases = Cases(state.shape.double(), state.cell, torch.ones(4, dtype=torch.bool))
    return world, LinearQ(world), cases


def _returns(world, policy, cases):
    state = world.reset(shapes=cases.objects, start_cell=cases.start_cells)
    with torch.no_grad():
        return rollout(world, policy, state)


def test_specs_parse_and_bad_ones_are_refused():
    assert SearchSpec.parse("beam:8") == SearchSpec(beam=8)
    assert SearchSpec.parse("beam:8,depth:4,mirror") == SearchSpec(beam=8, depth=4, mirror=True)
    assert str(SearchSpec.parse("sample:32, temperature:2")) == "sample:32,temperature:2"
    for bad in ["", "beam", "beam:x", "beam:0", "foo:1", "beam:2,beam:3", "sample:4,depth:2", "sample:2,temperature:0"]:
        with pytest.raises(ValueError, match="search"):
            SearchSpec.parse(bad)
    with pytest.raises(ValueError, match="Q-values"):
        q_function(lambda world, state: None)


@pytest.mark.parametrize("spec", ["beam:1", "sample:1"])
def test_budget_one_is_the_greedy_policy(setup, spec):
    world, q, cases = setup
    assert run_episodes(world, Search(q.q_values, spec), cases) == run_episodes(world, q, cases)


@pytest.mark.parametrize("spec", ["beam:3,expand:2", "beam:2,depth:1", "sample:4", "beam:2,mirror"])
def test_search_never_scores_below_greedy(setup, spec):
    world, q, cases = setup
    greedy, search = _returns(world, q, cases), _returns(world, Search(q.q_values, spec), cases)
    better = search["success"] > greedy["success"]
    same = search["success"] == greedy["success"]
    assert bool((better | (same & (search["return"] >= greedy["return"]))).all())


def test_same_seed_same_results(setup):
    world, q, cases = setup
    runs = [run_episodes(world, Search(q.q_values, "sample:4,seed:3"), cases) for _ in range(2)]
    assert runs[0] == runs[1]
    state = world.reset(shapes=cases.objects, start_cell=cases.start_cells)
    a, b = (Search(q.q_values, "beam:2").plan(world, state) for _ in range(2))
    assert torch.equal(a.actions, b.actions) and torch.equal(a.score, b.score)
    assert bool((a.score >= a.greedy_score).all())


def test_the_world_is_mirror_symmetric(setup):
    world, _, cases = setup
    w, g, k = world.config.workspace, world.config.grid, world.config.n_cameras
    assert MIRROR_MOVES[MIRROR_MOVES[3]] == 3 and MIRROR_MOVES[1] == 5 and MIRROR_MOVES[3] == 3
    acts = torch.arange(world.config.n_actions)
    assert torch.equal(mirror_actions(world, mirror_actions(world, acts)), acts)
    state = world.reset(shapes=cases.objects, start_cell=cases.start_cells)
    mirrored = mirror_state(world, state)
    bells = cases.objects * torch.tensor([1.0, -1.0, 1.0]) + torch.tensor([0.0, w, 0.0])
    cells = (g - 1 - cases.start_cells % g) + g * (cases.start_cells // g)
    direct = world.reset(shapes=bells, start_cell=cells)
    assert torch.allclose(mirrored.points, direct.points, atol=1e-4) and torch.equal(mirrored.free, direct.free)
    # The same actions, mirrored, see the mirrored points; the oracle's optimum is the same.
    a = torch.randint(world.config.n_actions, (len(cases),), generator=torch.Generator().manual_seed(1))
    one, two = world.step(state, a), world.step(direct, mirror_actions(world, a))
    assert torch.equal(one.state.covered.flip(1), two.state.covered) and torch.equal(one.collided, two.collided)
    assert k == 5
    assert torch.equal(
        case_optimal_steps(world, cases.objects, cases.start_cells), case_optimal_steps(world, bells, cells)
    )


def test_evaluate_with_search_and_bad_specs(capsys):
    argv = ["evaluate", "--checkpoint", "tabular_single", "--shape", "8", "8", "2", "--start-cell", "95"]
    greedy = run_json(capsys, argv)["summary"]
    out = run_json(capsys, [*argv, "--search", "beam:2"])["summary"]
    assert out["search"] == "beam:2" and out["ms_per_case"] > 0 and out["oracle_ms_per_case"] > 0
    assert out["success_rate"] >= greedy["success_rate"] and out["mean_steps"] <= greedy["mean_steps"]
    one_line_error(capsys, [*argv, "--search", "beam:zero"], "beam needs a number")
    one_line_error(
        capsys,
        [
            "render",
            "--greedy",
            "--search",
            "beam:2",
            "--a",
            "8",
            "--b",
            "8",
            "--c",
            "2",
            "--start-cell",
            "95",
            "--out",
            "x.png",
        ],
        "--search goes with --checkpoint",
    )


# ----------------------------------------------------------------------------- any world: 3D, teams
def _no_worse(greedy: dict, search: dict) -> bool:
    """Per case: search succeeds where greedy does, and its return is no lower when both succeed or fail."""
    g_ok, s_ok = torch.as_tensor(greedy["success"]), torch.as_tensor(search["success"])
    g_ret, s_ret = torch.as_tensor(greedy["return"]), torch.as_tensor(search["return"])
    return bool(((s_ok & ~g_ok) | ((s_ok == g_ok) & (s_ret >= g_ret - 1e-6))).all())


class NoisyNBV3D:
    """A 3D Q-function: the targets each action newly sees plus random noise per pose and action (a poor
    greedy policy, so search has work); per camera of a team, [B, K, A], each camera alone."""

    def __init__(self, world, seed: int = 0, noise: float = 3.0):
        g = torch.Generator().manual_seed(seed)
        c = world.config
        self.noise = noise * torch.rand(c.n_cells * c.n_orientations, c.n_actions, generator=g)

    def single(self, world, state):
        a = world.config.n_actions
        b = state.batch_size
        rep = torch.arange(b).repeat_interleave(a)
        out = world.step(state.index(rep), torch.arange(a).repeat(b))
        new = out.new.reshape(b, a).float() - 100.0 * out.collided.reshape(b, a).float()
        return new + self.noise[world.pose_index(state.cell, state.pan, state.tilt, state.zoom)]

    def q_values(self, world, state):
        if isinstance(world, TeamWorld3D):
            return torch.stack([self.single(world.world, state.agent(k)) for k in range(world.n_agents)], 1)
        return self.single(world, state)

    def __call__(self, world, state):
        return self.q_values(world, state).argmax(-1)


class TeamLinearQ:
    """A fixed random linear Q-function per agent on the team's plain observation: [B, K, A]."""

    def __init__(self, world: World, k: int, seed: int = 0):
        g = torch.Generator().manual_seed(seed)
        self.w = torch.randn(observation_size(world, k), world.config.n_actions, generator=g, dtype=world.dtype)

    def q_values(self, team, state):
        return observe(team.world, state) @ self.w

    def __call__(self, team, state):
        return self.q_values(team, state).argmax(-1)


@pytest.fixture(scope="module")
def built3d():
    cases = [Case3D(family=f, seed=s) for f, s in [("house", 1), ("block", 3)]]
    return build_cases(cases, tiny_3d(max_steps=16))


def _episodes3d(built, policy):
    rows = scoring3d.run_episodes(built, policy)
    return [(r["steps"], r["success"], r["collisions"], r["fraction_covered"]) for r in rows]


def _play3d(world, state, policy) -> dict:
    """One episode per state: success and return [B]."""
    done = torch.zeros(state.batch_size, dtype=torch.bool)
    ok, ret = torch.zeros_like(done), torch.zeros(state.batch_size, dtype=torch.float64)
    while not bool(done.all()):
        out = world.step(state, policy(world, state))
        ret += torch.where(done, 0.0, out.reward.double())
        ok |= ~done & out.terminated
        done |= out.done
        state = out.state
    return {"success": ok, "return": ret}


def test_search_in_3d_beam_one_is_greedy_and_never_worse(built3d):
    world, start = built3d.world, built3d.start
    q = NoisyNBV3D(world)
    greedy = _episodes3d(built3d, q)
    assert _episodes3d(built3d, Search(q_function(q), "beam:1")) == greedy
    search = Search(q.q_values, "beam:2,expand:3")
    plans = search.plan(world, start)
    assert bool((plans.score >= plans.greedy_score).all())
    assert _no_worse(_play3d(world, start, q), _play3d(world, start, search))
    assert search.times()["ms_per_decision"] > 0
    with pytest.raises(ValueError, match="mirror: only the 2D world"):
        Search(q.q_values, "beam:2,mirror").plan(world, start)


def test_search_plans_each_3d_case_once():
    # The 3D scorer steps finished episodes on with the rest of the batch: they are not planned again, so the
    # planning time per case is per case.
    built = build_cases([Case3D(family=f, seed=s) for f, s in [("house", 1), ("block", 3)]], tiny_3d(max_steps=40))
    search = Search(q_function(NoisyNBV3D(built.world)), "beam:2")
    results = scoring3d.run_episodes(built, search)
    assert all(r["success"] for r in results) and len({r["steps"] for r in results}) > 1  # one finishes first
    assert search.timing["cases"] == len(built)
    assert search.timing["decisions"] == sum(r["steps"] for r in results)


def test_search_for_a_3d_team(built3d):
    q = NoisyNBV3D(built3d.world, seed=1)
    team = TeamWorld3D(built3d.world, 2)
    team.world.seed(0)
    state = team.reset(built3d.start.scene)
    greedy = run_team3d(team, state, q)
    assert {k: v.tolist() for k, v in run_team3d(team, state, Search(q.q_values, "beam:1")).items()} == {
        k: v.tolist() for k, v in greedy.items()
    }
    search = Search(q.q_values, "beam:2")
    plans = search.plan(team, state)
    assert bool((plans.score >= plans.greedy_score).all())
    assert _no_worse(greedy, run_team3d(team, state, search))


@pytest.fixture(scope="module")
def team_setup():
    world = World(WorldConfig(max_steps=8, n_points=5), seed=0)
    team = TeamWorld(world, 2)
    state = team.reset(batch_size=3)
    return team, state, TeamLinearQ(world, 2)


def test_search_for_a_2d_team(team_setup):
    team, state, q = team_setup
    greedy = run_team(team, state, q)
    one = run_team(team, state, Search(q_function(q), "beam:1"))
    assert all(torch.equal(one[k], greedy[k]) for k in greedy)
    for spec in ["beam:2", "sample:3"]:
        assert _no_worse(greedy, run_team(team, state, Search(q.q_values, spec))), spec
    with pytest.raises(ValueError, match="mirror: only the 2D world"):
        Search(q.q_values, "beam:2,mirror").plan(team, state)


def test_joint_expansion_is_the_best_sums():
    """A team node expands the E best joint actions by the sum of the agents' Q: as full enumeration does."""
    n, k, a, e = 5, 3, 6, 7
    q = torch.randn(n, k, a, generator=torch.Generator().manual_seed(0), dtype=torch.float64)

    class Team:
        n_actions, action_shape = a, (k,)

    best = Actions(Team()).best(q, e)  # [n, e] flat joint actions
    joint = flat_to_joint(torch.arange(a**k), a, k)  # [A^K, K]
    sums = q[:, torch.arange(k), joint].sum(-1)  # [n, A^K]
    top = torch.sort(sums, -1, descending=True).values[:, :e]
    got = sums.gather(1, best)
    assert best.shape == (n, e) and torch.allclose(got, top)


def test_planners_cannot_be_searched():
    for planner in (GreedyPolicy(), GreedyNBV()):
        with pytest.raises(ValueError, match="planners") as err:
            q_function(planner)
        assert "\n" not in str(err.value)
