"""Typed settings (deepcov.config): docs/world.md defaults, one-line ConfigErrors, dotted overrides."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from pydantic import Field

from deepcov import learners
from deepcov.learners.registry import LearnerParts, load_run_config
from deepcov.runs.config import RunConfig, dump_config
from deepcov.sim.config import WorldConfig, check_shape
from deepcov.util.settings import ConfigError, Strict

CONFIGS = sorted((Path(__file__).resolve().parents[2] / "configs").glob("*.yaml"))


class NullSettings(Strict):
    """A learner's settings model for these tests only."""

    lr: float = Field(0.1, gt=0)
    hidden: list[int] = [64]


@pytest.fixture(autouse=True)
def null_learner(monkeypatch):
    """A learner ``test-null`` in the registry, for these tests only (a learner is one entry)."""
    monkeypatch.setitem(learners.LEARNERS, "test-null", lambda: LearnerParts(NullSettings, None, None))


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "run.yaml"
    path.write_text(text)
    return path


def load(tmp_path: Path, text: str, overrides=()) -> RunConfig:
    return load_run_config(write(tmp_path, text), list(overrides))


def config_error(tmp_path: Path, text: str, overrides=()) -> str:
    with pytest.raises(ConfigError) as info:
        load(tmp_path, text, overrides)
    message = str(info.value)
    assert "\n" not in message and message  # one line, never a traceback's worth
    return message


BASE = "learner: test-null\n"


def test_defaults_are_the_spec_numbers():
    c = WorldConfig()
    assert (c.workspace, c.grid, c.cell_size, c.n_cells) == (20.0, 10, 2.0, 100)  # §1
    assert (c.n_points, c.n_samples, c.shapes) == (11, 2001, None)  # §2
    assert (c.shape_ranges.a, c.shape_ranges.b, c.shape_ranges.c) == ((1.0, 18.0), (5.0, 15.0), (1.0, 4.0))
    assert (c.step_m, c.kinematics, c.n_actions) == (2.0, "grid", 45)  # §4
    assert c.cameras_deg == (-85.0, -42.5, 0.0, 42.5, 85.0) and c.n_cameras == 5
    assert (c.fov_deg, c.range_m, c.n_rays) == (40.0, 10.0, 5)  # §5, §6
    assert (c.w1, c.w2, c.w3, c.max_steps) == (1.0, 100.0, 2.0, 100)  # §7
    assert c.dtype == "float32"


def test_a_minimal_run_config_loads(tmp_path):
    config = load(tmp_path, BASE)
    assert config.learner == "test-null" and config.seed == 0
    assert config.world == WorldConfig()
    assert isinstance(config.settings, NullSettings) and config.settings.lr == 0.1


@pytest.mark.parametrize(
    "text, where",
    [
        (BASE + "colour: red\n", "colour"),  # unknown top-level key
        (BASE + "world:\n  fov: 40\n", "world.fov"),  # unknown world key (the field is fov_deg)
        (BASE + "world:\n  shape_ranges:\n    d: [1, 2]\n", "world.shape_ranges.d"),
        (BASE + "settings:\n  learning_rate: 0.1\n", "learning_rate"),  # unknown learner setting
    ],
)
def test_unknown_keys_are_refused(tmp_path, text, where):
    assert where in config_error(tmp_path, text)


@pytest.mark.parametrize(
    "text, where",
    [
        (BASE + "world:\n  grid: ten\n", "world.grid"),
        (BASE + "world:\n  kinematics: teleport\n", "world.kinematics"),
        (BASE + "world:\n  dtype: float16\n", "world.dtype"),
        (BASE + "world:\n  shapes: [[8, 8]]\n", "world.shapes"),
        (BASE + "world:\n  cameras_deg: zero\n", "world.cameras_deg"),
        (BASE + "seed: [1]\n", "seed"),
        (BASE + "settings:\n  lr: fast\n", "lr"),
    ],
)
def test_wrong_types_are_refused(tmp_path, text, where):
    assert where in config_error(tmp_path, text)


@pytest.mark.parametrize(
    "text, where",
    [
        (BASE + "world:\n  fov_deg: 200\n", "world.fov_deg"),
        (BASE + "world:\n  fov_deg: 0\n", "world.fov_deg"),
        (BASE + "world:\n  range_m: 0\n", "world.range_m"),
        (BASE + "world:\n  grid: 1\n", "world.grid"),
        (BASE + "world:\n  n_rays: 1\n", "world.n_rays"),
        (BASE + "world:\n  max_steps: 0\n", "world.max_steps"),
        (BASE + "world:\n  workspace: -20\n", "world.workspace"),
        (BASE + "world:\n  step_m: 0\n", "world.step_m"),
        (BASE + "world:\n  cameras_deg: []\n", "world.cameras_deg"),
        (BASE + "settings:\n  lr: 0\n", "lr"),
    ],
)
def test_out_of_range_values_are_refused(tmp_path, text, where):
    assert where in config_error(tmp_path, text)


@pytest.mark.parametrize(
    "shapes, reason",
    [
        ("[[-1, 8, 2]]", "a=-1"),  # a must be positive
        ("[[8, 8, 0]]", "c=0"),  # c must be positive
        ("[[8, 8, .nan]]", "finite"),
        ("[[8, .inf, 2]]", "finite"),
        ("[[8, 30, 1]]", "misses the workspace"),  # x-range [27, 33] misses [0, 20]
        ("[[8, 8, 2], [8, -9, 3]]", "misses the workspace"),  # [-18, 0]: empty after clamping
    ],
)
def test_bad_fixed_shapes_are_refused(tmp_path, shapes, reason):
    message = config_error(tmp_path, BASE + f"world:\n  shapes: {shapes}\n")
    assert "world" in message and reason in message


def test_shape_ranges_must_be_ordered_and_positive(tmp_path):
    assert "above" in config_error(tmp_path, BASE + "world:\n  shape_ranges:\n    a: [18, 1]\n")
    assert "positive" in config_error(tmp_path, BASE + "world:\n  shape_ranges:\n    c: [0, 4]\n")


def test_unknown_learner_is_refused(tmp_path):
    message = config_error(tmp_path, "learner: simulated-annealing\n")
    assert "simulated-annealing" in message and "test-null" in message  # names the known ones


@pytest.mark.parametrize(
    "text, reason",
    [
        (None, "does not exist"),
        ("- learner: test-null\n", "not a mapping"),
        ("learner: [test-null\n", "cannot be read"),
    ],
)
def test_unreadable_files_are_refused(tmp_path, text, reason):
    path = tmp_path / "missing.yaml" if text is None else write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        load_run_config(path)
    assert reason in str(info.value) and "\n" not in str(info.value)


def test_overrides_parse_as_yaml_values(tmp_path):
    config = load(
        tmp_path,
        BASE + "world:\n  max_steps: 50\n",
        [
            "world.max_steps=5",
            "world.kinematics=continuous",
            "seed=3",
            "world.shapes=[[8, 8, 2], [10, 10, 2.5]]",
            "world.dtype=float64",
            "world.w2=50.5",
            "world.shape_ranges.a=[2, 3]",
            "settings.hidden=[32, 32]",
        ],
    )
    w = config.world
    assert (w.max_steps, w.kinematics, w.dtype, w.w2) == (5, "continuous", "float64", 50.5)
    assert config.seed == 3 and isinstance(config.seed, int)
    assert w.shapes == [(8.0, 8.0, 2.0), (10.0, 10.0, 2.5)]
    assert w.shape_ranges.a == (2.0, 3.0)
    assert config.settings.hidden == [32, 32]
    assert load(tmp_path, BASE + "world:\n  shapes: [[8, 8, 2]]\n", ["world.shapes=null"]).world.shapes is None


def test_later_overrides_win(tmp_path):
    assert load(tmp_path, BASE, ["seed=1", "seed=2"]).seed == 2


@pytest.mark.parametrize(
    "override, reason",
    [
        ("world.max_steps", "key=value"),  # no '='
        ("=5", "empty key"),
        ("seed.x=1", "not a group"),  # seed is a number, not a group
        ("learner.x=1", "not a group"),
        ("world.max_steps=-3", "world.max_steps"),  # validated like the file
        ("world.colour=red", "world.colour"),  # unknown key
        ("world.grid=ten", "world.grid"),
    ],
)
def test_bad_overrides_are_refused(tmp_path, override, reason):
    assert reason in config_error(tmp_path, BASE + "seed: 3\n", [override])


def test_dump_and_load_round_trip(tmp_path):
    config = load(tmp_path, BASE, ["world.shapes=[[8, 8, 2]]", "world.kinematics=continuous", "seed=9"])
    again = load(tmp_path, dump_config(config))
    assert again.model_dump(mode="json") == config.model_dump(mode="json")
    assert again == config


def test_configs_are_immutable():
    with pytest.raises(ValueError):
        WorldConfig().grid = 5  # pydantic raises a ValidationError (a ValueError)


def test_check_shape_one_line_errors():
    check_shape(8, 8, 2)
    check_shape(1, 0, 1)  # x-range [0, 3]: clamped, not empty
    for bad in [(math.nan, 8, 2), (8, math.inf, 2), (0, 8, 2), (8, 8, -1), (8, 25, 1), (8, -4, 1)]:
        with pytest.raises(ValueError) as info:
            check_shape(*bad)
        assert "\n" not in str(info.value)
    assert issubclass(ConfigError, ValueError)  # main() turns it into one line and exit status 2


@pytest.mark.parametrize("path", CONFIGS, ids=[p.name for p in CONFIGS])
def test_shipped_configs_load(path):
    config = load_run_config(path)
    assert config.learner in ("tabular", "dqn", "team")


@pytest.mark.parametrize(
    "override, hint",
    [
        ("settings.episods=10", "unknown key settings.episods (did you mean settings.episodes?)"),
        ("world.maxsteps=3", "unknown key world.maxsteps (did you mean world.max_steps?)"),
        ("sed=1", "unknown key sed (did you mean seed?)"),
        ("episodes=10", "unknown key episodes (did you mean settings.episodes?)"),  # a key in another group
        ("world.zzz=1", "unknown key world.zzz"),
    ],
)
def test_unknown_key_names_the_closest_valid_one(tmp_path, override, hint):
    message = config_error(tmp_path, "learner: tabular\n", [override])
    assert hint in message and "\n" not in message
    if override.startswith("world.zzz"):
        assert "did you mean" not in message


def test_the_tabular_validation_settings_read_their_earlier_names():
    from deepcov.learners import validate_run_config

    old = {"learner": "tabular", "settings": {"val_size": 8, "eval_every": 0}}
    with pytest.warns(DeprecationWarning, match="settings.val_size is now settings.val_cases"):
        config = validate_run_config(old)
    assert (config.settings.val_cases, config.settings.val_every) == (8, 0)
    with pytest.raises(ConfigError, match="one setting: give val_cases"):
        validate_run_config({"learner": "tabular", "settings": {"val_size": 8, "val_cases": 8}}, warn=False)
