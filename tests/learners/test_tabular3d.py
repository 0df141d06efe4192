"""The 3D tabular reference: its dynamics are World3D's, a tiny run learns the exact optimum, its
checkpoints round-trip and resume, bad settings are refused in one line."""

import shutil

import numpy as np
import pytest
import torch

from deepcov.eval.scoring3d import run_episodes
from deepcov.experiments.training import run_training
from deepcov.learners import policy_for_checkpoint, validate_run_config
from deepcov.learners.tabular3d import case as case3d
from deepcov.learners.tabular3d.policy import dense_values, table_from_rows
from deepcov.learners.tabular3d.qlearning import SparseQ
from deepcov.runs.checkpoints import CheckpointError, load_checkpoint
from deepcov.sim3d.oracle import fewest_steps
from deepcov.sim3d.planners import GreedyNBV
from deepcov.sim3d.world import pack
from deepcov.util.settings import ConfigError

# ring:2 with 5 targets on the coarse lattice: greedy next-best-view takes 6 steps, the optimum is 4.
WORLD = {"cell": 1.0, "n_points": 5, "pan_steps": 4, "tilts_deg": [-45.0, 0.0], "max_steps": 30}
TINY = dict(family="ring", family_seed=2, episodes=2000, epsilon_decay=0.99998, n_envs=64, val_every=1000)


def run_config(world=WORLD, seed=0, **settings):
    return validate_run_config(
        {"learner": "tabular3d", "seed": seed, "world3d": world, "settings": {**TINY, **settings}}
    )


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    root = tmp_path_factory.mktemp("tabular3d")
    config = run_config(checkpoint_every=1000)
    result = run_training(config, root / "run")
    return config, root, result


def test_case_tables_agree_with_world_step():
    built = case3d.load_case(run_config())
    world, tables = built.world, case3d.CaseTables(built.world, 0)
    g = torch.Generator().manual_seed(0)
    n = 500
    free = world.free[0].nonzero().flatten()
    cell = free[torch.randint(free.numel(), (n,), generator=g)]
    orient = torch.randint(world.config.n_orientations, (n,), generator=g)
    pose = cell * world.config.n_orientations + orient
    mask = torch.randint(tables.full + 1, (n,), generator=g)
    action = torch.randint(world.config.n_actions, (n,), generator=g)
    seen = torch.zeros(n, world.n_points, dtype=torch.bool)
    seen[:, tables.targets] = ((mask[:, None] >> torch.arange(tables.n_targets)) & 1).bool()
    start = built.start.index(torch.zeros(n, dtype=torch.long))
    c = world.config
    state = start.replace(
        cell=cell,
        pan=orient // (len(c.tilts_deg) * c.n_zooms),
        tilt=(orient // c.n_zooms) % len(c.tilts_deg),
        zoom=orient % c.n_zooms,
        covered=pack(seen),
    )
    assert torch.equal(case3d.pose_of(world, state), pose)
    out = world.step(state, action)
    nxt, after, reward, terminated, collided = tables.step(pose, mask, action)
    assert torch.equal(nxt, case3d.pose_of(world, out.state))
    assert torch.equal(after, case3d.masks(world, out.state.covered, tables.targets))
    assert torch.equal(reward, out.reward) and torch.equal(terminated, out.terminated)
    assert torch.equal(collided, out.collided) and collided.any() and terminated.any()


def test_sparse_table_round_trip_is_exact():
    table = SparseQ(n_keys=1000, n_actions=6, max_rows=100, device="cpu", capacity=2)
    rows = table.rows_for(torch.tensor([7, 3, 7, 900, 3]))
    assert rows.tolist() == [1, 0, 1, 2, 0] and table.rows == 3 and table.q.shape[0] >= 3  # new keys in order
    table.q[:3] = torch.tensor([[0.0, 1.5, 0, 0, 0, -2], [0] * 6, [3, 0, 0, 0, 0, 0.25]])
    packed = table.table()
    assert packed["keys"].tolist() == [3, 7, 900] and packed["entries"].numel() == 4
    assert torch.equal(dense_values(packed), table.q[:3])
    again = SparseQ(n_keys=1000, n_actions=6, max_rows=100, device="cpu")
    again.load(packed)
    assert torch.equal(again.peek(torch.tensor([3, 7, 900, 5])), torch.tensor([0, 1, 2, -1]))
    assert torch.equal(again.visits[:3], table.visits[:3])
    assert torch.equal(dense_values(again.table()), dense_values(packed))
    with pytest.raises(ValueError, match="max_rows"):
        SparseQ(n_keys=1000, n_actions=6, max_rows=2, device="cpu").rows_for(torch.tensor([1, 2, 3]))
    empty = table_from_rows(torch.zeros(0, dtype=torch.long), torch.zeros(0, 6), torch.zeros(0, dtype=torch.int32))
    assert dense_values(empty).shape == (0, 6)


def test_tiny_run_learns_the_exact_optimum_beyond_greedy(trained):
    config, root, result = trained
    data = load_checkpoint(root / "run" / "checkpoint.pt")
    built = case3d.load_case(config)
    optimum = fewest_steps(built.world, built.start, 30)
    assert data["case"]["optimum"] == optimum == 4 and data["case"]["greedy_steps"] == 6
    policy = policy_for_checkpoint(root / "run" / "checkpoint.pt", built.world)
    episode = run_episodes(built, policy)[0]
    assert episode["success"] and episode["steps"] == optimum
    assert policy.fallbacks == 0 and policy.decisions == optimum
    assert result["validation"] == {"success_rate": 1.0, "mean_steps": 4, "ratio_to_optimal": 1.0, "collisions": 0.0}
    assert data["table_size"]["rows"] == data["table"]["keys"].numel() > 1000


def test_policy_falls_back_to_greedy_off_its_case(trained):
    config, root, _ = trained
    other = case3d.load_case(run_config(family="tower", family_seed=0))
    policy = policy_for_checkpoint(root / "run" / "checkpoint.pt", other.world)
    greedy = run_episodes(other, GreedyNBV())[0]
    assert run_episodes(other, policy)[0] == {**greedy, "seconds": pytest.approx(greedy["seconds"], abs=1.0)}
    assert policy.fallbacks == policy.decisions > 0


def test_resume_ends_as_the_uninterrupted_run(trained, tmp_path):
    config, root, _ = trained
    run = tmp_path / "cut"
    shutil.copytree(root / "run", run)
    (run / "checkpoint.pt").unlink()  # as if stopped after the periodic checkpoint at episode 1000
    run_training(config, run, resume=True)
    full, resumed = load_checkpoint(root / "run" / "checkpoint.pt"), load_checkpoint(run / "checkpoint.pt")
    assert torch.equal(full["table"]["keys"], resumed["table"]["keys"])
    assert torch.equal(dense_values(full["table"]), dense_values(resumed["table"]))
    assert (full["epsilon"], full["env_steps"]) == (resumed["epsilon"], resumed["env_steps"])
    a, b = np.load(root / "run" / "episodes.npz"), np.load(run / "episodes.npz")
    assert all(np.array_equal(a[k], b[k]) for k in a)


def test_a_checkpoint_of_another_kind_or_world_is_refused(trained):
    _, root, _ = trained
    data = load_checkpoint(root / "run" / "checkpoint.pt")
    world = case3d.load_case(run_config()).world
    with pytest.raises(CheckpointError, match="malformed"):
        policy_for_checkpoint({**data, "table": {**data["table"], "entries": data["table"]["entries"][:-1]}}, world)
    coarse = case3d.load_case(run_config(world={**WORLD, "fovs_deg": [80.0], "ranges_m": [2.5]})).world
    with pytest.raises(CheckpointError, match="126 actions; this 3D world has 63"):
        policy_for_checkpoint(data, coarse)


@pytest.mark.parametrize(
    "world, settings, words",
    [
        (WORLD, {"family": "ring", "cases": "world3d/small"}, "exactly one of cases"),
        (WORLD, {"alpha": 0.0}, "settings.alpha"),
        ({**WORLD, "n_points": 40}, {}, "exceed 67108864: the tabular reference is for small cases"),
        (WORLD, {"family": None, "cases": "world3d/small", "case": 99}, "settings.case 99: world3d/small holds 28"),
        (None, {}, "learner tabular3d needs world3d"),
    ],
)
def test_bad_settings_are_refused_in_one_line(world, settings, words, tmp_path):
    with pytest.raises((ConfigError, ValueError)) as err:
        run_training(run_config(world=world, **settings), tmp_path / "run")
    assert words in str(err.value) and "\n" not in str(err.value)
    assert not (tmp_path / "run").exists()
