"""Compact replay storage: observations come back from the buffer exactly as they went in."""

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, RandomSampler, ReplayBuffer

from deepcov.learners.dqn.replay import CompactObservations, ObservationCodec
from deepcov.sim.config import WorldConfig
from deepcov.sim.observations import get_builder, observation_size
from deepcov.sim.world import World


def observations(world: World, kind: str, batch: int = 128, steps: int = 12) -> torch.Tensor:
    """Observations along random episodes (resets included), [steps * batch, D]."""
    build, gen = get_builder(kind), torch.Generator().manual_seed(1)
    state, out = world.reset(batch_size=batch), []
    for _ in range(steps):
        out.append(build(world, state))
        step = world.step(state, torch.randint(world.config.n_actions, (batch,), generator=gen))
        state = world.reset(step.state, step.done)
    return torch.cat(out)


@pytest.mark.parametrize(
    "kinematics, kind",
    [
        ("grid", "plain"),
        ("grid", "points"),
        ("grid", "rich"),
        ("grid", "rich2"),
        ("grid", "after"),
        ("grid", "after_points"),
        ("continuous", "after"),
    ],
)
def test_codec_round_trip_is_exact(kinematics, kind):
    world = World(WorldConfig(kinematics=kinematics, max_steps=10), seed=0)
    x = observations(world, kind)
    codec = ObservationCodec.for_observation(world, kind, x.shape[1])
    assert torch.equal(codec.decode(codec.encode(x)), x)
    assert codec.bytes_per_observation() < x.shape[1] * 4 / (1.4 if kind == "points" else 2.5)


def test_codec_refuses_a_wrong_description():
    world = World(WorldConfig(), seed=0)
    x = observations(world, "plain", steps=2)
    codec = ObservationCodec(
        dict(bits=torch.tensor([0]), counts=torch.zeros(0, dtype=torch.long), denominators=torch.zeros(0)), x.shape[1]
    )  # column 0 is a position, not a flag
    with pytest.raises(ValueError, match="column codes"):
        codec.check(x)


@pytest.mark.parametrize("kind", ["plain", "points", "rich", "after", "after_points"])  # plain has no counts
def test_buffer_stores_compact_and_samples_exact(kind):
    world = World(WorldConfig(), seed=0)
    x = observations(world, kind, batch=64, steps=3)
    n = x.shape[0] - 64
    data = TensorDict(
        observation=x[:n], action=torch.arange(n), next=TensorDict(observation=x[64:], batch_size=[n]), batch_size=[n]
    )
    codec = ObservationCodec.for_observation(world, kind, observation_size(world, kind))
    buffer = ReplayBuffer(
        storage=LazyTensorStorage(n), sampler=RandomSampler(), batch_size=32, transform=CompactObservations(codec)
    )
    buffer.extend(data)
    stored = buffer.storage.get(torch.arange(n))
    assert "observation" not in stored.keys() and stored["observation_bits"].dtype == torch.uint8
    assert stored.bytes() < data.bytes() / (6 if kind.startswith("after") else 1.5)
    sample = buffer.sample()
    i = sample["action"]
    assert torch.equal(sample["observation"], x[i]) and torch.equal(sample["next", "observation"], x[64 + i])
