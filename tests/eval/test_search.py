"""Search at decision time (``deepcov.eval.search``): budget one is the greedy policy, search never scores
below greedy, the same seed gives the same plans, the world's mirror symmetry, and the ``--search`` option."""

from __future__ import annotations

import pytest
import torch
from cli_run import one_line_error, run_json

from deepcov.eval.scoring import run_episodes
from deepcov.eval.search import MIRROR_MOVES, Search, SearchSpec, mirror_actions, mirror_state, q_function
from deepcov.sim import observations
from deepcov.sim.cases import Cases
from deepcov.sim.config import WorldConfig
from deepcov.sim.oracle import case_optimal_steps
from deepcov.sim.policies import rollout
from deepcov.sim.world import World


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
