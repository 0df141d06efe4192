"""Property tests: drawn hostile input (cases files, point sets, YAML configs, command-line arguments, unicode,
huge numbers, empty strings) ends cleanly: exit 0, or exit 2 with one line, never a traceback, never a hang.

A small budget (``BUDGET`` examples each, no deadline) keeps them to a few seconds of the suite; each example
must end within ``HANG_S`` seconds."""

from __future__ import annotations

import json
import math
import signal
import tempfile
from contextlib import contextmanager
from pathlib import Path

import pytest
import yaml
from cli_run import run_cli
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from tiny import TINY_DQN, TINY_TABULAR

BUDGET = settings(
    max_examples=10, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
HANG_S = 20
SMALL = settings(BUDGET, max_examples=5)  # the two whose every example validates whole configs

numbers = st.one_of(
    st.integers(-(10**30), 10**30),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, -1, 1e300, -1e300, 1e-300, 3.5e38, 2**63, math.nan]),
)
texts = st.one_of(st.text(max_size=12), st.sampled_from(["", " ", "é", "∞", "NaN", "1e999", "\x00", "🙂", "-0"]))
leaves = st.one_of(st.none(), st.booleans(), numbers, texts)
pairs = st.lists(st.one_of(numbers, texts), min_size=0, max_size=3)
point_sets = st.one_of(
    st.lists(st.tuples(st.floats(-1, 21), st.floats(-1, 21)).map(list), min_size=0, max_size=12),
    st.lists(pairs, max_size=12),
    st.dictionaries(texts, leaves, max_size=2),
    leaves,
)
cases = st.fixed_dictionaries({"start_cell": st.one_of(st.integers(-5, 120), leaves)}).flatmap(
    lambda base: st.one_of(
        st.fixed_dictionaries({**{k: st.just(v) for k, v in base.items()}, "points": point_sets}),
        st.fixed_dictionaries({**{k: st.just(v) for k, v in base.items()}, **{k: numbers for k in "abc"}}),
        st.dictionaries(texts, leaves, max_size=4),
    )
)


@contextmanager
def no_hang():
    def alarm(*_):
        raise AssertionError(f"hung for more than {HANG_S} s")

    old = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(HANG_S)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def clean(capsys, argv) -> int:
    """Run ``deepcov ARGV``: it exits 0, or 2 with one ``deepcov: error:`` line and no traceback."""
    with no_hang():
        code, _, err = run_cli(capsys, argv)
    lines = err.strip().splitlines()
    assert code in (0, 2), (argv, code, err[-2000:])
    assert "Traceback" not in err, err
    if code == 2:
        assert len(lines) >= 1 and lines[-1].startswith("deepcov: error:"), err
        assert not any(line.startswith("deepcov: error:") for line in lines[:-1]), err
    return code


def write(text: str, suffix: str) -> str:
    with tempfile.NamedTemporaryFile("w", suffix=suffix, delete=False, dir=tempfile.gettempdir()) as f:
        f.write(text)
    return f.name


@BUDGET
@given(st.one_of(st.lists(cases, min_size=0, max_size=3), leaves, st.dictionaries(texts, leaves, max_size=2)))
def test_drawn_cases_files_end_cleanly(capsys, data):
    path = write(json.dumps(data), ".json")
    try:
        clean(capsys, ["evaluate", "--checkpoint", "tabular_single", "--cases", path, "--json"])
    finally:
        Path(path).unlink()


@BUDGET
@given(st.one_of(st.fixed_dictionaries({"points": point_sets}), st.dictionaries(texts, leaves, max_size=2)))
def test_drawn_points_files_end_cleanly(capsys, data):
    path = write(json.dumps(data), ".json")
    try:
        clean(capsys, ["inspect", "--points", path, "--json"])
    finally:
        Path(path).unlink()


def _mutate(base: dict, path: list, value):
    out = json.loads(json.dumps(base))
    node = out
    for key in path[:-1]:
        node = node.setdefault(key, {}) if isinstance(node, dict) else node
    if isinstance(node, dict):
        node[path[-1]] = value
    return out


config_keys = st.sampled_from(
    [
        ["seed"],
        ["learner"],
        ["world", "grid"],
        ["world", "shapes"],
        ["world", "points"],
        ["world", "families"],
        ["world", "n_points"],
        ["settings", "episodes"],
        ["settings", "env", "num_envs"],
        ["settings", "nonsense"],
        ["wrld"],
    ]
)


@pytest.mark.slow
@SMALL
@given(st.sampled_from([TINY_TABULAR, TINY_DQN]), config_keys, st.one_of(leaves, point_sets, st.lists(leaves)))
def test_drawn_yaml_configs_are_refused_in_one_line_or_load(base, key, value):
    """A config is validated before anything runs: it loads, or ConfigError/ValueError with one line."""
    from deepcov.learners import get_learner, load_run_config

    path = write(yaml.safe_dump(_mutate(base, key, value), allow_unicode=True), ".yaml")
    try:
        with no_hang():
            config = load_run_config(path)
            get_learner(config.learner).check_run(config)
    except ValueError as err:
        assert "\n" not in str(err).strip(), err
    finally:
        Path(path).unlink()


arg = st.one_of(texts, numbers.map(str), st.sampled_from(["--", "-1", "nan", "inf", "1e400", "8", "2"]))


@BUDGET
@given(st.lists(arg, min_size=0, max_size=4), st.sampled_from(["inspect", "evaluate", "compare", "cases", "stats"]))
def test_drawn_command_line_arguments_end_cleanly(capsys, tmp_path, words, command):
    base = {
        "inspect": ["inspect", "--json", "--a"],
        "evaluate": ["evaluate", "--checkpoint", "tabular_single", "--shape"],
        "compare": ["compare", "--json", "--tabular", "tabular_single", "--dqn", "dqn_plain", "--seed"],
        "cases": ["cases", "--out", str(tmp_path / "c.json"), "--shapes", "2", "--seed"],
        "stats": ["stats", "--cases", "bell_8_8_2", "--json"],
    }[command]
    clean(capsys, [*base, *words])


class Planned(Exception):
    """The sweep was planned (every trial's config valid): the test stops it before Ray starts."""


@pytest.mark.slow
@SMALL
@given(
    st.lists(
        st.one_of(texts, st.sampled_from(["settings.alpha=0.1,0.2", "seed=1", "=", "x=", "world.grid=5,5"])), max_size=3
    ),
    st.one_of(st.integers(-2, 4), st.just(10**9)),
)
def test_drawn_sweep_arguments_end_cleanly(capsys, tmp_path, monkeypatch, grid, seeds):
    import deepcov.experiments.sweep.tune as tune

    def planned():
        raise Planned

    monkeypatch.setattr(tune, "import_tune", planned)
    argv = ["sweep", "paper_single", "--out", str(tmp_path / "s"), "--seeds", str(seeds)]
    argv += [f"--grid={g}" for g in grid]
    try:
        clean(capsys, argv)
    except Planned:
        pass
    assert not (tmp_path / "s").exists()


pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")
