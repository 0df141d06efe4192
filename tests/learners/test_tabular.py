"""The tabular learner (world.md §8): update rule, tabulated dynamics, state indices, targets, policy."""

import pytest
import torch

from deepcov.learners import tabular, validate_run_config
from deepcov.learners.tabular import qlearning
from deepcov.runs.checkpoints import CheckpointError
from deepcov.sim import observations
from deepcov.sim.transitions import TransitionTable
from deepcov.sim.world import World
from deepcov.util.settings import ConfigError

# A world where one step can cover every target: 3 points, a wide camera with a long range.
ONE_STEP = dict(n_points=3, shapes=[[2.0, 10.0, 3.0]], fov_deg=90.0, range_m=20.0, max_steps=1)


def run_config(world: dict, **settings):
    return validate_run_config({"learner": "tabular", "seed": 3, "world": world, "settings": settings})


class NoHooks:
    def after(self, trainer, n):
        pass


def test_q_update_takes_the_mean_td_error_of_duplicates():
    q = torch.zeros(3, 2)
    q[2, 1] = 2.0
    s = torch.tensor([0, 0, 1, 0, 2, 2])
    a = torch.tensor([1, 1, 0, 0, 1, 1])
    target = torch.tensor([1.0, 3.0, 5.0, -2.0, 1.0, 3.0])
    qlearning.q_update(q, s, a, target, alpha=0.5)
    expected = torch.tensor([[-1.0, 1.0], [2.5, 0.0], [0.0, 2.0]])  # (0,1): 0.5 * mean(1, 3); (2,1): mean error 0
    assert torch.equal(q, expected)


def test_q_update_single_entries_are_plain_q_learning():
    q = torch.full((4, 3), 1.0)
    qlearning.q_update(q, torch.tensor([3]), torch.tensor([2]), torch.tensor([-1.0]), alpha=0.1)
    assert q[3, 2].item() == pytest.approx(1.0 + 0.1 * (-1.0 - 1.0))
    assert (q.view(-1)[:-1] == 1.0).all()


def test_exact_index_by_hand():
    world = World(run_config(ONE_STEP).world, seed=0)
    state = world.reset(batch_size=1, start_cell=torch.tensor([23]))
    state = state.replace(covered=torch.tensor([[True, False, True]]))
    assert observations.exact_index(world, state).item() == (0 * 100 + 23) * 8 + 0b101


def test_exact_index_matches_given_shapes_and_refuses_unknown_objects():
    world = World(run_config({"n_points": 3}).world, seed=0)  # random-object world
    known = world.objects(torch.tensor([[2.0, 10.0, 3.0], [5.0, 6.0, 1.4]]))["points"]  # matched by their points
    state = world.reset(shapes=torch.tensor([[5.0, 6.0, 1.4]]), start_cell=torch.tensor([0]))
    assert observations.exact_index(world, state, known).item() == (1 * 100 + 0) * 8
    with pytest.raises(ValueError, match="only knows"):
        observations.exact_index(world, state, known[:1])


def test_transition_table_agrees_with_world_step():
    config = run_config({"n_points": 5, "shapes": [[8.0, 8.0, 2.0]]})
    world = World(config.world, seed=0)
    table = TransitionTable(world)
    g = torch.Generator().manual_seed(0)
    n = 300
    free_cells = world.fixed_objects["free"][0].nonzero().squeeze(1)
    cell = free_cells[torch.randint(len(free_cells), (n,), generator=g)]
    mask = torch.randint(32, (n,), generator=g)
    action = torch.randint(45, (n,), generator=g)
    state = world.reset(batch_size=n, start_cell=cell)
    state = state.replace(covered=((mask[:, None] >> torch.arange(5)) & 1).bool())
    out = world.step(state, action)
    k = ((cell * 32 + mask) * 45 + action).long()
    assert torch.equal(table.next_x[k].long(), observations.exact_index(world, out.state))
    assert torch.equal(table.paper[k].long(), observations.paper_index(world, out.state))
    assert torch.equal(table.reward[k], out.reward)
    assert torch.equal(table.terminated[k], out.terminated)
    assert torch.equal(table.collided[k], out.collided)


@pytest.mark.parametrize("mode", ["sequential", "batched"])
def test_terminal_bootstraps_nothing_and_truncation_bootstraps(mode):
    """max_steps = 1, α = 1, random actions: Q(s0, a) = r + γ Q(s') exactly, Q(s') untouched unless s' is a start."""
    config = run_config(
        ONE_STEP,
        episodes=400,
        alpha=1.0,
        gamma=0.5,
        epsilon0=1.0,
        epsilon_decay=1.0,
        state="exact",
        mode=mode,
        n_envs=16,
        val_every=0,
    )
    trainer = qlearning.Trainer(config, "cpu")
    trainer.q.fill_(4.0)
    trainer.run(NoHooks())
    table = TransitionTable(trainer.world)
    q = trainer.q.view(-1)
    start = torch.arange(100) * 8  # exact index of (cell, mask 0)
    k = (start[:, None] * 45 + torch.arange(45)).reshape(-1)  # every (start, action)
    visited = q[k] != 4.0
    later = table.next_x[k] % 8 != 0  # the successor is no start state: its row never changes
    check = visited & later
    term = table.terminated[k]
    expected = torch.where(term, table.reward[k], table.reward[k] + 0.5 * 4.0)
    assert (check & term).sum() > 5 and (check & ~term).sum() > 100
    assert torch.allclose(q[k][check], expected[check])


def test_sparse_table_round_trip():
    q = torch.zeros(50, 45)
    q[7, 3], q[20] = -1.5, 2.0
    packed = tabular.sparse_table(q)
    assert packed["rows"].tolist() == [7, 20]
    assert torch.equal(tabular.dense_table(packed), q)


def test_policy_from_checkpoint_checks_the_table_shape():
    config = run_config({"n_points": 5, "shapes": None}, episodes=1)
    data = {
        "learner": "tabular",
        "config": config.model_dump(mode="json"),
        "state": "paper",
        "table": tabular.sparse_table(torch.zeros(10, 45)),
    }
    world = World(config.world, seed=0)
    with pytest.raises(CheckpointError, match="table"):
        tabular.policy_from_checkpoint(data, config, world)
    data["table"] = tabular.sparse_table(torch.zeros(observations.n_paper_states(world.config), 45))
    policy = tabular.policy_from_checkpoint(data, config, world)
    state = world.reset(batch_size=4)
    assert policy(world, state).tolist() == [0, 0, 0, 0]  # ties go to the lowest action


def test_exact_state_needs_fixed_objects():
    with pytest.raises(ValueError, match="needs fixed objects"):
        tabular.check_run(run_config({"shapes": None}, state="exact"))


@pytest.mark.parametrize(
    "settings, where",
    [({"alpha": 2.0}, "alpha"), ({"mode": "fast"}, "mode"), ({"episode": 3}, "episode")],
)
def test_bad_settings_are_one_line_config_errors(settings, where):
    with pytest.raises(ConfigError) as err:
        validate_run_config({"learner": "tabular", "settings": settings})
    assert where in str(err.value) and "\n" not in str(err.value)


@pytest.mark.slow
def test_exact_state_converges_to_the_discounted_optimum_on_a_small_object():
    """Deterministic MDP, α = 1, uniform exploration: batched Q-learning is asynchronous value iteration."""
    from deepcov.eval.scoring import evaluation_world, run_episodes, summarize
    from deepcov.sim import oracle
    from deepcov.sim.cases import all_start_cases

    world_cfg = {"n_points": 5, "shapes": [[8.0, 8.0, 2.0]]}
    config = run_config(
        world_cfg,
        episodes=6000,
        state="exact",
        mode="batched",
        n_envs=256,
        alpha=1.0,
        epsilon0=1.0,
        epsilon_decay=1.0,
        val_every=0,
    )
    trainer = qlearning.Trainer(config, "cpu")
    trainer.run(NoHooks())
    ew = evaluation_world(config.world)
    cases = all_start_cases(ew, (8.0, 8.0, 2.0))
    learned = summarize(run_episodes(ew, trainer.policy(), cases))
    qstar = oracle.optimal_q_values(trainer.world, (8.0, 8.0, 2.0), gamma=config.settings.gamma)
    q_best = torch.nan_to_num(qstar, nan=-1e9).float().reshape(-1, 45)
    best = tabular.TabularPolicy(q_best, "exact", trainer.fixed_points)
    optimum = summarize(run_episodes(ew, best, cases))
    assert learned["success_rate"] == 1.0
    assert learned["mean_steps"] <= optimum["mean_steps"] + 0.1
