"""The torch.compile'd tracer (World(compile=True)) agrees with the eager one."""

import torch

from deepcov.world import TRACE_CHUNK, World


def test_compiled_trace_matches_eager():
    eager, compiled = World(seed=3), World(seed=3, compile=True)
    n = 3 * TRACE_CHUNK  # views with some point in the FOV: a full chunk and a shorter one (dynamic shapes)
    state = eager.reset(batch_size=n)
    gen = torch.Generator().manual_seed(0)
    position = torch.rand(n, 2, generator=gen) * 20.0
    camera = torch.randint(5, (n,), generator=gen)
    want = eager.trace(state.points, position, camera)
    got = compiled.trace(state.points, position, camera)
    assert want.any(-1).sum() > TRACE_CHUNK and (~want).any()
    # Fused arithmetic may round differently on a knife edge: allow a handful of views.
    assert (got != want).any(-1).sum() <= 3
