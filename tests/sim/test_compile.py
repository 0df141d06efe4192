"""The torch.compile'd tracer (World(compile=True)) agrees with the eager one."""

import pytest
import torch

from deepcov.sim.world import TRACE_CHUNK, World


@pytest.mark.slow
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


@pytest.mark.slow
def test_compiled_object_geometry_matches_eager():
    eager, compiled = World(seed=3), World(seed=3, compile=True)
    for n in (7, 41):  # dynamic shapes: one compiled graph for every batch size
        shapes = eager.sample_shapes(n)
        want, got = eager.objects(shapes), compiled.objects(shapes)
        torch.testing.assert_close(got["points"], want["points"], rtol=0, atol=1e-4)
        torch.testing.assert_close(got["offsets"], want["offsets"], rtol=0, atol=1e-3)
        assert (got["free"] != want["free"]).sum() <= 2  # a cell centre on a hull edge may round either way
    # a compiled world resets and steps like an eager one
    state = compiled.reset(batch_size=64)
    assert state.free.gather(1, state.cell[:, None]).all()
