"""Shared fixtures of the deepcov test suite.

- ``device``: every test that takes it runs on "cpu" and on "cuda"; the CUDA run is
  skipped where no GPU is present.
- One torch thread for the whole suite (small tensors: faster, and steady on shared cores).
- Hypothesis profiles: "ci" (the default: derandomized and without the example database,
  so the suite gives the same verdict on every run and machine; no deadline, because the
  first torch call of a test is slow) and "dev" (fresh random draws on every run, failures
  replayed from ``.hypothesis/``: ``HYPOTHESIS_PROFILE=dev pytest tests/``).
- The order modules run in (``pytest_collection_modifyitems``): the longest first, so that xdist
  (``--dist loadgroup --no-loadscope-reorder``, pyproject.toml) hands the heaviest groups to different
  workers at the start and both workers end together on the short tests.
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


# The xdist groups with a costly module fixture, longest first (2-core CI: the sweeps' Ray session and its
# sweeps about 4 min, the notebooks about 2 min, the two-node cluster about 2.5 min). They start first, one per
# worker as a worker frees up; every other group follows, then the modules without a group, those with
# slow tests first, so that the last tests handed out are short ones.
HEAVY_GROUPS = ("test_sweep", "test_notebooks", "test_sweep_cluster")


def _group(item) -> str | None:
    mark = item.get_closest_marker("xdist_group")
    return None if mark is None else str(mark.args[0] if mark.args else mark.kwargs.get("name", "default"))


def pytest_collection_modifyitems(config, items):
    """Order modules longest first; a module's tests keep their order and stay together (module fixtures)."""
    modules: dict[str, list] = {}
    for item in items:
        modules.setdefault(item.nodeid.split("::", 1)[0], []).append(item)

    def rank(tests) -> tuple[int, int]:
        group = _group(tests[0])
        if group in HEAVY_GROUPS:
            return (0, HEAVY_GROUPS.index(group))
        if group is not None:
            return (1, 0)
        return (2, 0) if any(t.get_closest_marker("slow") for t in tests) else (3, 0)

    items[:] = [t for tests in sorted(modules.values(), key=rank) for t in tests]  # sorted is stable


requires_cuda = pytest.mark.skipif(not CUDA, reason="no CUDA device")


@pytest.fixture(params=["cpu", pytest.param("cuda", marks=requires_cuda)])
def device(request) -> str:
    """The device a test runs on: "cpu", then "cuda" where a GPU is present."""
    return request.param
