"""One seeding scheme: every random stream of a run is named here and derived from the run's seed.

A run config has one ``seed``; each generator a learner uses is one named stream of it
(``stream_seed(seed, name)``), so a run is repeated exactly by its config and two runs differ only
through their seeds. The offsets are those the shipped checkpoints were trained with (so they
retrain bit for bit); a new stream takes a new name and an offset of its own.

Known limit, kept so that documented results reproduce: streams are offsets, and a sweep's trials
use the seeds ``base + i``, so trial i's ``exploration`` stream (offset 1) starts where trial i+1's
``world`` stream does. The two draw different things (ε-greedy coins against objects and start cells).

The fixed case sets have seeds of their own, apart from every training seed (configs use 0-9):
``TABULAR_VALIDATION``, ``DQN_VALIDATION`` (each learner's validation cases, the settings'
``val_seed`` default), ``HELDOUT`` (``deepcov compare --shapes`` and ``deepcov cases``, the shipped
family cases) and ``HELDOUT_BELLS`` (the shipped ``deepcov/cases/heldout.json``); in 3D, ``HELDOUT_3D``
(the shipped ``deepcov/cases/world3d/heldout.json``: mesh seeds and starts) and ``SMALL_3D`` (the small
cases on which the planners meet the exact optimum, ``world3d/small.json``) ``DQN3D_VALIDATION``
(the 3D DQN's validation meshes) and ``TRAIN_3D`` (its training meshes: one library for every run seed).
"""

from __future__ import annotations

STREAMS = {
    "world": 0,  # the training world's generator: objects and start cells
    "torch": 0,  # torch's global generator: network initialisation, ε-greedy, replay sampling
    "exploration": 1,  # the tabular learner's ε-greedy draws (its numpy and torch generators)
    "pretraining": 0,  # the DQN's minibatches of demonstrations (DQfD pretraining and margin loss)
    "demonstrations": 7_919,  # the world whose objects the DQN's expert plays
}

TABULAR_VALIDATION = 12_345
DQN_VALIDATION = 1_000_003
HELDOUT = 2_024
HELDOUT_BELLS = 20_261_214
HELDOUT_3D = 3_000_029
SMALL_3D = 3_000_031
DQN3D_VALIDATION = 3_000_047
TRAIN_3D = 3_000_053


def stream_seed(seed: int, stream: str) -> int:
    """The seed of the named ``stream`` of a run seeded ``seed``."""
    if stream not in STREAMS:
        raise ValueError(f"unknown random stream {stream!r} (known: {', '.join(STREAMS)})")
    return seed + STREAMS[stream]
