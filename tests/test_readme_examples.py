"""The README's Python examples run as written."""

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parent.parent / "README.md"


def _block(marker: str) -> str:
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    found = [b for b in blocks if marker in b]
    assert len(found) == 1, f"one README python block with {marker!r}"
    return found[0]


@pytest.mark.slow
def test_stable_baselines3_example_trains_and_plays_an_episode():
    scope: dict = {}
    exec(compile(_block("stable_baselines3"), "README.md", "exec"), scope)
    assert scope["model"].num_timesteps == 500
    assert scope["done"] and "tabular_state" in scope["info"]


@pytest.mark.slow
def test_world_example_runs_with_the_documented_imports():
    scope: dict = {}
    exec(compile(_block("GreedyPolicy"), "README.md", "exec"), scope)
    assert tuple(scope["obs"].shape) == (4096, 21)
    assert tuple(scope["best"].shape) == (1, 100)
    assert set(scope["result"]) >= {"steps", "success", "collisions", "covered"}
