"""Compact replay storage: observations kept as packed bits, bytes and floats, restored exactly.

Most of the DQN's observation entries are 0/1 flags (which points each action leaves open) or
small counts over a denominator (points newly covered / P); ``deepcov.sim.observations.column_codes``
says which. ``ObservationCodec`` stores flags as packed bits, counts as uint8 and the rest as
they are, and restores the very same float tensor (bit for bit) when a batch is sampled.
``CompactObservations`` is the TorchRL replay-buffer transform that applies it: ``inv`` on
``extend`` (encode), ``forward`` on ``sample`` (decode).
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.envs import Transform

from deepcov.sim.observations import column_codes
from deepcov.sim.world import World

_SHIFTS = torch.arange(8, dtype=torch.uint8)


class ObservationCodec:
    """Exact, compact encoding of observations [N, D] of one kind.

    encode(x) -> {"bits": uint8 [N, ceil(Nb / 8)], "counts": uint8 [N, Nc], "reals": [N, Nr]};
    decode(parts) -> x (the same values, the observation's dtype).
    """

    def __init__(self, codes: dict[str, torch.Tensor], dim: int, dtype: torch.dtype = torch.float32):
        self.dim, self.dtype = dim, dtype
        self.bits = codes["bits"].long()
        self.counts = codes["counts"].long()
        self.denominators = codes["denominators"].to(dtype)
        special = torch.zeros(dim, dtype=torch.bool)
        special[self.bits] = True
        special[self.counts] = True
        self.reals = (~special).nonzero().squeeze(1)
        self._bytes = -(-self.bits.numel() // 8)

    @classmethod
    def for_observation(cls, world: World, kind: str, dim: int) -> ObservationCodec:
        return cls(column_codes(world, kind), dim, world.dtype)

    def bytes_per_observation(self) -> int:
        return self._bytes + self.counts.numel() + self.reals.numel() * self.dtype.itemsize

    def to(self, device) -> ObservationCodec:
        for name in ("bits", "counts", "denominators", "reals"):
            setattr(self, name, getattr(self, name).to(device))
        return self

    def encode(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        n = x.shape[0]
        flags = x.index_select(1, self.bits) != 0
        flags = torch.nn.functional.pad(flags, (0, 8 * self._bytes - flags.shape[1])).view(n, self._bytes, 8)
        packed = (flags.to(torch.uint8) << _SHIFTS.to(x.device)).sum(-1, dtype=torch.uint8)
        counts = torch.round(x.index_select(1, self.counts) * self.denominators).to(torch.uint8)
        return dict(bits=packed, counts=counts, reals=x.index_select(1, self.reals))

    def decode(self, parts: dict[str, torch.Tensor]) -> torch.Tensor:
        packed = parts["bits"]
        n = packed.shape[0]
        out = torch.empty(n, self.dim, dtype=self.dtype, device=packed.device)
        flags = (packed.unsqueeze(-1) >> _SHIFTS.to(packed.device)) & 1
        out.index_copy_(1, self.bits, flags.view(n, -1)[:, : self.bits.numel()].to(self.dtype))
        out.index_copy_(1, self.counts, parts["counts"].to(self.dtype) / self.denominators)
        out.index_copy_(1, self.reals, parts["reals"])
        return out

    def check(self, x: torch.Tensor) -> None:
        """Raise ValueError (one line) unless ``x`` survives a round trip exactly."""
        if not torch.equal(self.decode(self.encode(x)), x):
            raise ValueError("the observation's column codes do not describe it exactly (deepcov.sim.observations)")


class CompactObservations(Transform):
    """Replay-buffer transform: ``observation`` and ``("next", "observation")`` stored by an ``ObservationCodec``.

    Stored keys: ``observation_bits``, ``observation_counts``, ``observation_reals`` (and the same
    under ``next``); sampled batches carry ``observation`` again, exactly as collected.
    """

    KEYS = (("observation",), ("next", "observation"))

    def __init__(self, codec: ObservationCodec):
        super().__init__(in_keys=[], out_keys=[])
        self.codec = codec
        self._checked = False

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        out = tensordict.clone(False)
        for key in self.KEYS:
            x = out.get(key)
            flat = x.reshape(-1, x.shape[-1])
            if not self._checked:
                self.codec.check(flat)
            for name, part in self.codec.encode(flat).items():
                out.set((*key[:-1], f"{key[-1]}_{name}"), part.unflatten(0, x.shape[:-1]))  # a part may be empty
            out.del_(key)
        self._checked = True
        return out

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        for key in self.KEYS:
            names = [(*key[:-1], f"{key[-1]}_{name}") for name in ("bits", "counts", "reals")]
            parts = {name[-1].rsplit("_", 1)[1]: tensordict.get(name) for name in names}
            batch = parts["bits"].shape[:-1]
            flat = {k: v.flatten(0, -2) for k, v in parts.items()}  # not reshape(-1, 0): a part may be empty
            tensordict.set(key, self.codec.decode(flat).unflatten(0, batch))
            for name in names:
                tensordict.del_(name)
        return tensordict
