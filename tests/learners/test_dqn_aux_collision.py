"""The collision auxiliary loss: a head on the dueling trunk predicts which of the 9 moves walk into the object."""

import sys
from pathlib import Path

import pytest
import torch
from test_dqn import tiny
from torchrl.envs.utils import check_env_specs

from deepcov.envs.torchrl_env import CoverageTorchRLEnv
from deepcov.eval.scoring import evaluation_world, run_episodes
from deepcov.figures.render import read_scalars
from deepcov.learners import dqn, policy_for_checkpoint
from deepcov.learners.dqn.builders import make_network, predict_collision
from deepcov.learners.dqn.settings import DQNSettings, check_run
from deepcov.runs.checkpoints import load_checkpoint
from deepcov.runs.rundir import RunDir
from deepcov.sim.cases import validation_set
from deepcov.sim.world import N_MOVES, World, WorldConfig

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "configs" / "experiments" / "probes"))  # not the package
import collision_probe  # noqa: E402


def test_env_collision_is_what_stepping_each_move_reports():
    """Against the world's own step: move m (any camera) collides exactly where the label says."""
    world = World(WorldConfig(), seed=3)
    env = CoverageTorchRLEnv(world, 64, "plain", collision=True)
    td = env.reset()
    state = env.state
    cameras = world.config.n_cameras
    for move in range(N_MOVES):
        step = world.step(state, torch.full((64,), move * cameras + 2))
        assert torch.equal(td["collision"][:, move], step.collided)
    assert bool(td["collision"].any()) and not bool(td["collision"].all())  # both kinds occur in 64 random starts
    assert "collision" not in CoverageTorchRLEnv(world, 4, "plain").reset().keys()
    check_env_specs(CoverageTorchRLEnv(world, 4, "plain", collision=True))  # the extra key is in the specs


def test_collision_next_to_the_object_by_hand():
    """A cell whose right-hand neighbour lies inside the object: the move east collides, staying put does not."""
    world = World(WorldConfig(), seed=0)
    state = world.reset(batch_size=1)
    free = state.free[0]
    g = world.config.grid
    # a free cell whose east neighbour (i + 1, j) is not free: the first one along the object's left edge
    cell = next(c for c in range(free.numel()) if c % g < g - 1 and free[c] and not free[c + 1])
    env = CoverageTorchRLEnv(world, 1, "plain", collision=True)
    env.state = state.replace(cell=torch.tensor([cell]), position=world.cell_centres[cell][None])
    labels = env._observation()["collision"][0]
    assert labels[1] and not labels[0]  # MOVE_OFFSETS[1] = (1, 0) is east (cell + 1), [0] stays


@pytest.mark.parametrize("normalize", [False, True])
def test_collision_head_reads_the_trunk(normalize):
    world = World(WorldConfig(), seed=0)
    net = make_network(world, "plain", "dueling", [32], 8, normalize=normalize, collision_head=True)
    obs = torch.rand(4, 21)
    assert predict_collision(net, obs).shape == (4, N_MOVES) and net(obs).shape == (4, 45)
    plain = make_network(world, "plain", "dueling", [32], 8, normalize=normalize)
    assert not any("collision" in name for name in plain.state_dict())


def test_aux_collision_refused_without_a_dueling_trunk_or_the_grid():
    with pytest.raises(ValueError, match="aux_collision_weight needs model.network dueling"):
        DQNSettings.model_validate({"env": {"observation": "after"}, "loss": {"aux_collision_weight": 1.0}})
    config = tiny(model={"network": "dueling"}, loss={"aux_collision_weight": 1.0})
    config = config.model_copy(update={"world": config.world.model_copy(update={"kinematics": "continuous"})})
    with pytest.raises(ValueError, match="aux_collision_weight needs world.kinematics grid"):
        check_run(config)


@pytest.mark.slow
def test_training_with_the_collision_loss_and_gate_learns_it_and_loads(tmp_path):
    run = RunDir(tmp_path / "run")
    config = tiny(
        env={"observation": "plain", "num_envs": 8},
        model={"hidden": [32], "network": "dueling", "normalize": True, "collision_gate": True},
        loss={"aux_collision_weight": 1.0},
        collector={"total_frames": 2048, "init_random_frames": 128},
        logger={"val_every_frames": 2048, "val_cases": 4, "checkpoint_every_frames": 2048, "log_every_frames": 256},
    )
    dqn.train(config, run)
    steps, values = read_scalars(run.root)["losses/aux_collision_loss"]
    assert len(steps) >= 4 and all(v >= 0 for v in values)
    assert values[-1] < values[0]  # the head learns (from ~log 2 at its random start)
    data = load_checkpoint(run.final_checkpoint)
    assert any(name.endswith("collision.weight") for name in data["model"])
    assert any(name.endswith("gate") for name in data["model"])
    world = World(config.world, seed=0)
    actions = policy_for_checkpoint(data, world)(world, world.reset(batch_size=3))
    assert actions.shape == (3,)


def test_collision_probe_counts_by_hand():
    """Two episodes, 3 moves shown of 9: one wrong pair, one missed collision, one greedy collision (called)."""
    truth = torch.zeros(3, N_MOVES, dtype=torch.bool)
    guess = torch.zeros(3, N_MOVES, dtype=torch.bool)
    truth[0, 1] = guess[0, 1] = True  # episode 0's greedy move 1 collides, and the head called it
    truth[1, 2] = True  # episode 1: move 2 collides, the head missed it (not chosen)
    truth[2, :] = True  # episode 2 has ended: not counted
    counts = collision_probe.tally(truth, guess, torch.tensor([1, 0, 3]), torch.tensor([True, True, False]))
    assert counts.tolist() == [1, 18, 1, 2, 1, 1]
    assert collision_probe.rates(counts) == dict(error=1 / 18, miss=0.5, greedy_collisions=1, called=1.0)


@pytest.mark.slow
def test_collision_probe_sees_the_collisions_evaluate_counts(tmp_path):
    """End to end on a tiny run: the probe's greedy collisions are those ``run_episodes`` reports."""
    run = RunDir(tmp_path / "run")
    config = tiny(
        env={"observation": "plain", "num_envs": 8},
        model={"hidden": [16], "network": "dueling", "normalize": True},
        loss={"aux_collision_weight": 1.0},
        collector={"total_frames": 512, "init_random_frames": 128},
        logger={"val_every_frames": 512, "val_cases": 4, "checkpoint_every_frames": 512, "log_every_frames": 256},
    )
    dqn.train(config, run)
    world = evaluation_world(config.world)
    cases = validation_set(world, 16, 7)
    data = load_checkpoint(run.final_checkpoint)
    episodes = run_episodes(world, policy_for_checkpoint(data, world), cases)
    out = collision_probe.probe(str(run.final_checkpoint), cases.objects, cases.start_cells)
    assert out["greedy_collisions"] == sum(e["collisions"] for e in episodes) > 0  # 512 frames: it still collides
    assert 0 <= out["error"] <= 1 and 0 <= out["miss"] <= 1


def test_collision_gate_lowers_every_action_of_a_predicted_move():
    """Q = the dueling Q - g sigmoid(c_m): with the head's logit for move 3 made large, actions 15-19 (move 3's five
    cameras) drop by g, the others by g sigmoid(their logit)."""
    world = World(WorldConfig(), seed=0)
    net = make_network(world, "plain", "dueling", [16], 8, collision_gate=True)
    obs = torch.rand(2, 21)
    with torch.no_grad():
        net.collision.weight.zero_()
        net.collision.bias.fill_(-30.0)  # no move predicted to collide: Q is the dueling one
        plain_q = net(obs)
        net.collision.bias[3] = 30.0
        net.gate.fill_(torch.tensor(10.0).log())
        gated = net(obs)
    drop = plain_q - gated
    cameras = world.config.n_cameras
    assert torch.allclose(drop[:, 3 * cameras : 4 * cameras], torch.full((2, cameras), 10.0), atol=1e-4)
    assert torch.allclose(drop[:, : 3 * cameras], torch.zeros(2, 3 * cameras), atol=1e-4)
    with pytest.raises(ValueError, match="collision_gate needs model.network dueling"):
        DQNSettings.model_validate({"model": {"network": "dueling", "collision_gate": True}})
