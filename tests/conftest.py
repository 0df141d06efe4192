"""Shared fixtures of the deepcov test suite.

- ``device``: every test that takes it runs on "cpu" and on "cuda"; the CUDA run is
  skipped where no GPU is present.
- One torch thread for the whole suite (small tensors: faster, and steady on shared cores).
- Hypothesis profiles: "ci" (the default: derandomized and without the example database,
  so the suite gives the same verdict on every run and machine; no deadline, because the
  first torch call of a test is slow) and "dev" (fresh random draws on every run, failures
  replayed from ``.hypothesis/``: ``HYPOTHESIS_PROFILE=dev pytest tests/``).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest
import torch
from hypothesis import HealthCheck, settings

sys.path.insert(0, str(Path(__file__).parent))  # the tests' own helpers (scalar_reference)

settings.register_profile(
    "ci",
    derandomize=True,
    database=None,
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile("dev", deadline=None, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

CUDA = torch.cuda.is_available()


@pytest.fixture(autouse=True, scope="session")
def _one_thread():
    """Many small tensor ops: one thread is up to 10x faster than two on shared cores (STACK.md)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


requires_cuda = pytest.mark.skipif(not CUDA, reason="no CUDA device")


@pytest.fixture(params=["cpu", pytest.param("cuda", marks=requires_cuda)])
def device(request) -> str:
    """The device a test runs on: "cpu", then "cuda" where a GPU is present."""
    return request.param
