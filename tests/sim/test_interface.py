"""The generic state helpers of ``deepcov.sim.interface`` that every world's search and scoring lean on."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from deepcov.sim.interface import index_state, join_states, state_fingerprints


@dataclass
class Inner:
    seen: torch.Tensor  # bool [B, N]


@dataclass
class Outer:
    cell: torch.Tensor  # long [B]
    pose: torch.Tensor  # float [B, 2]
    inner: Inner


def _state() -> Outer:
    return Outer(
        cell=torch.tensor([3, 3, 5]),
        pose=torch.tensor([[0.5, 1.0], [0.5, 1.0], [0.5, 1.0]]),
        inner=Inner(seen=torch.tensor([[True, False], [True, False], [True, True]])),
    )


def test_fingerprints_are_equal_exactly_when_every_field_is():
    keys = state_fingerprints(_state())
    assert keys[0] == keys[1]  # same in every field, nested ones included
    assert keys[2] != keys[0]
    other = _state()
    other.inner.seen[1, 1] = True  # differs only in a nested bool
    assert state_fingerprints(other)[1] != keys[0]
    other.pose[0, 0] = -0.5
    assert state_fingerprints(other)[0] != keys[0]


def test_fingerprints_of_a_batch_of_one_with_strided_fields():
    """A one-case batch cut out of a wider tensor keeps strides that ``.contiguous()`` leaves alone (a size-1
    dimension's stride does not count); the fingerprint must still read it (a team compare on one case)."""
    wide = torch.arange(8).reshape(1, 8)
    state = Outer(cell=wide[:, ::2][:, 0], pose=wide[:, ::4].double(), inner=Inner(seen=wide[:, ::2][:, :1] > 0))
    plain = Outer(
        cell=torch.tensor([0]),
        pose=torch.tensor([[0.0, 4.0]], dtype=torch.float64),
        inner=Inner(seen=torch.tensor([[False]])),
    )
    assert state_fingerprints(state) == state_fingerprints(plain)


def test_index_and_join_are_inverse():
    s = _state()
    parts = [index_state(s, torch.tensor([i])) for i in range(3)]
    joined = join_states(parts)
    assert state_fingerprints(joined) == state_fingerprints(s)
    assert torch.equal(index_state(s, torch.tensor([2, 0])).cell, torch.tensor([5, 3]))
