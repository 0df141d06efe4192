"""Typed settings, loaded from YAML and validated at load time.

Every number of docs/world.md is a field here (the "paper" preset is the default). Learner
settings live beside their learner; ``deepcov.learners`` types a run config's ``settings``
with the named learner's model (``load_run_config``). Unknown keys, wrong types and
out-of-range values raise ``ConfigError`` with a one-line message.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    SerializeAsAny,
    ValidationError,
    field_validator,
    model_validator,
)


class ConfigError(ValueError):
    """A config file or override that cannot be used (one-line message)."""


class Strict(BaseModel):
    """Base of every settings group: unknown keys are errors, values are immutable, types are strict.

    Strict types: a bool is not an integer and a string is not a number (YAML's ``true`` and
    ``"1000"`` are refused); an integer is a valid float. Floats must be finite. User data
    (YAML, JSON, keyword dicts) is validated through ``from_data``, which reads it as JSON so
    that lists stand for tuples.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)

    @classmethod
    def from_data(cls, data: Any):
        """Validate plain data (dicts, lists, numbers, strings); ConfigError for data JSON cannot hold."""
        return cls.model_validate_json(as_json(data))


def as_json(data: Any) -> str:
    """JSON text of plain data; ConfigError for anything else (dates, objects) and for nesting too deep."""
    import json

    try:
        return json.dumps(data)
    except (TypeError, ValueError) as err:
        raise ConfigError(f"not plain data ({err})") from None
    except RecursionError:
        raise ConfigError("nested too deeply") from None


def _as_tuple(value: Any) -> Any:
    """A list given for a tuple field (Python keyword data; strict mode would refuse it) as a tuple."""
    return tuple(value) if isinstance(value, list) else value


Shape = Annotated[tuple[float, float, float], BeforeValidator(_as_tuple)]
Pair = Annotated[tuple[float, float], BeforeValidator(_as_tuple)]
Points = list[Pair]
FLOAT32_MAX = 3.4028234663852886e38


class ShapeRanges(Strict):
    """Uniform ranges of random objects (world.md §2)."""

    a: Pair = (1.0, 18.0)
    b: Pair = (5.0, 15.0)
    c: Pair = (1.0, 4.0)

    @model_validator(mode="after")
    def _ordered(self):
        for name in ("a", "b", "c"):
            lo, hi = getattr(self, name)
            if not lo <= hi:
                raise ValueError(f"shape_ranges.{name}: low {lo} is above high {hi}")
        if self.a[0] <= 0 or self.c[0] <= 0:
            raise ValueError("shape_ranges: a and c must be positive")
        return self


class WorldConfig(Strict):
    """The world of docs/world.md; defaults are the paper's setup."""

    workspace: float = Field(20.0, gt=0, description="side of the square workspace W, metres (§1)")
    grid: int = Field(10, ge=2, le=64, description="cells per side (§1)")
    n_points: int = Field(11, ge=3, le=31, description="boundary points |P| (§2)")
    n_samples: int = Field(2001, ge=11, description="x samples for the arc-length rule (§2)")
    fov_deg: float = Field(40.0, gt=0, lt=180, description="angle of view phi (§5)")
    range_m: float = Field(10.0, gt=0, description="sensing range h (§5)")
    cameras_deg: Annotated[tuple[float, ...], BeforeValidator(_as_tuple)] = Field(
        (-85.0, -42.5, 0.0, 42.5, 85.0), min_length=1
    )
    n_rays: int = Field(5, ge=2, le=64, description="rays per view (§6)")
    step_m: float = Field(2.0, gt=0, description="radial step Delta_R of continuous kinematics (§4)")
    kinematics: Literal["grid", "continuous"] = "grid"
    w1: float = Field(1.0, description="time penalty (§7)")
    w2: float = Field(100.0, description="collision penalty (§7)")
    w3: float = Field(2.0, description="reward per newly covered point (§7)")
    max_steps: int = Field(100, ge=1, description="truncation horizon (§7)")
    shapes: list[Shape] | None = Field(
        None, description="fixed objects (a, b, c), one drawn per episode; null = random objects"
    )
    points: list[Points] | None = Field(
        None, description="fixed objects given by their P boundary points [[x, y], ...] (instead of shapes)"
    )
    families: dict[str, float] = Field(
        {"bell": 1.0}, description="random objects: shape family -> weight in the mix (deepcov.objects.FAMILIES)"
    )
    shape_ranges: ShapeRanges = ShapeRanges()
    dtype: Literal["float32", "float64"] = "float32"

    @property
    def cell_size(self) -> float:
        return self.workspace / self.grid

    @property
    def n_cells(self) -> int:
        return self.grid * self.grid

    @property
    def n_cameras(self) -> int:
        return len(self.cameras_deg)

    @property
    def n_actions(self) -> int:
        return 9 * self.n_cameras  # world.md §4: move * n_cameras + camera

    @property
    def fixed(self) -> bool:
        """Objects come from a fixed list (``shapes`` or ``points``), not drawn at random."""
        return self.shapes is not None or self.points is not None

    @property
    def bells_only(self) -> bool:
        """Random objects are all bells (the paper's mix)."""
        return set(self.families) == {"bell"}

    @model_validator(mode="after")
    def _shapes_valid(self):
        if self.shapes is not None and not self.shapes:
            raise ValueError("shapes: give at least one (a, b, c), or null for random objects")
        for shape in self.shapes or []:
            check_shape(*shape, workspace=self.workspace)
        if self.shapes is not None and self.points is not None:
            raise ValueError("shapes and points are exclusive (fixed objects are either bells or point objects)")
        if self.points is not None:
            from deepcov.objects import check_points

            if not self.points:
                raise ValueError("points: give at least one object")
            for i, pts in enumerate(self.points):
                try:
                    check_points(pts, self.n_points, self.workspace)
                except ValueError as err:
                    raise ValueError(f"points[{i}]: {err}") from None
        from deepcov.objects import FAMILIES

        unknown = sorted(set(self.families) - set(FAMILIES))
        if unknown:
            raise ValueError(f"families: unknown family {unknown[0]!r} (known: {', '.join(FAMILIES)})")
        if any(not w >= 0 for w in self.families.values()) or not sum(self.families.values()) > 0:
            raise ValueError("families: weights must be non-negative with a positive sum")
        return self

    def random_objects(self) -> WorldConfig:
        """This world with random objects instead of its fixed list (the evaluation world)."""
        return self.model_copy(update={"shapes": None, "points": None})


def check_shape(a: float, b: float, c: float, workspace: float = 20.0) -> None:
    """Raise ValueError with a one-line reason when (a, b, c) is not a usable object."""
    import math

    for name, v in (("a", a), ("b", b), ("c", c)):
        if not math.isfinite(v):
            raise ValueError(f"shape parameter {name}={v} is not finite")
        if abs(v) > FLOAT32_MAX:  # worlds compute in float32 by default
            raise ValueError(f"shape parameter {name}={v:g} overflows float32 (|{name}| at most {FLOAT32_MAX:.4g})")
    if a <= 0:
        raise ValueError(f"shape parameter a={a} must be positive")
    if c <= 0:
        raise ValueError(f"shape parameter c={c} must be positive")
    if max(0.0, b - 3 * c) >= min(workspace, b + 3 * c):
        raise ValueError(f"shape (a={a}, b={b}, c={c}): x-range [b-3c, b+3c] misses the workspace [0, {workspace}]")


# ----------------------------------------------------------------- run configs
class RunConfig(Strict):
    """A training run: which learner, its world, its settings and the seed.

    ``settings`` is an instance of the named learner's own settings model; raw YAML data is
    typed by ``deepcov.learners.validate_run_config``, which asks the learner registry for
    that model (this module, the ground floor, knows no learner).
    """

    learner: str
    seed: int = 0
    world: WorldConfig = WorldConfig()
    settings: SerializeAsAny[Strict]

    @field_validator("settings", mode="before")
    @classmethod
    def _typed_settings(cls, value):
        if not isinstance(value, Strict):
            raise ValueError("must be a learner's settings model (deepcov.learners.validate_run_config types raw data)")
        return value


def one_line(err: ValidationError) -> str:
    """The first error of a pydantic ValidationError as ``where: what`` (and how many more)."""
    e = err.errors()[0]
    where = ".".join(str(p) for p in e["loc"])
    msg = e["msg"].removeprefix("Value error, ")
    more = f" (and {err.error_count() - 1} more)" if err.error_count() > 1 else ""
    return f"{where}: {msg}{more}" if where else f"{msg}{more}"


def parse_override(text: str) -> tuple[list[str], Any]:
    """``a.b.c=value`` -> (["a", "b", "c"], value parsed as YAML)."""
    if "=" not in text:
        raise ConfigError(f"override {text!r} is not key=value")
    key, value = text.split("=", 1)
    if not key:
        raise ConfigError(f"override {text!r} has an empty key")
    return key.split("."), yaml.safe_load(value) if value else None


def apply_overrides(data: dict, overrides: list[str]) -> dict:
    """Set dotted keys in a nested dict (a copy)."""
    import copy

    data = copy.deepcopy(data)
    for text in overrides:
        keys, value = parse_override(text)
        node = data
        for k in keys[:-1]:
            node = node.setdefault(k, {})
            if not isinstance(node, dict):
                raise ConfigError(f"override {text!r}: {k} is not a group")
        node[keys[-1]] = value
    return data


def read_mapping(path: str | Path) -> dict:
    """The YAML mapping in ``path``; ConfigError (one line) for a missing, unreadable or non-mapping file."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"config file {path} does not exist") from None
    except RecursionError:
        raise ConfigError(f"config file {path} is nested too deeply") from None
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as err:
        raise ConfigError(f"config file {path} cannot be read: {str(err).splitlines()[0]}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"config file {path} is not a mapping")
    return data


def _group_model(annotation) -> type[BaseModel] | None:
    """The settings group a field holds (a model, possibly optional), else None."""
    import typing

    for t in (annotation, *typing.get_args(annotation)):
        if isinstance(t, type) and issubclass(t, BaseModel):
            return t
    return None


def _fields(model: type[BaseModel], settings: type[BaseModel] | None) -> dict[str, type[BaseModel] | None]:
    """Field name -> its group model (None for a value); a RunConfig's ``settings`` is the learner's model."""
    out = {name: _group_model(f.annotation) for name, f in model.model_fields.items()}
    if model is RunConfig:
        out["settings"] = settings
    return out


def known_keys(settings: type[BaseModel] | None, model: type[BaseModel] | None = None, prefix: str = "") -> list[str]:
    """Every dotted key a run config with the learner settings model ``settings`` accepts (groups and fields)."""
    out = []
    for name, sub in _fields(model or RunConfig, settings).items():
        out.append(prefix + name)
        if sub is not None:
            out += known_keys(settings, sub, f"{prefix}{name}.")
    return out


def _unknown_key(data: dict, model: type[BaseModel], settings: type[BaseModel] | None, prefix: str = "") -> str | None:
    fields = _fields(model, settings)
    for key, value in data.items():
        if key not in fields:
            return prefix + str(key)
        if fields[key] is not None and isinstance(value, dict):
            found = _unknown_key(value, fields[key], settings, f"{prefix}{key}.")
            if found:
                return found
    return None


def closest_key(key: str, known: list[str]) -> str | None:
    """The valid key a mistyped one most likely meant: the closest last part (difflib, ratio >= 0.6),
    the key's own group first on ties; None when nothing is close."""
    import difflib

    group, _, leaf = key.rpartition(".")

    def score(k: str) -> tuple[float, bool]:
        g, _, lf = k.rpartition(".")
        return difflib.SequenceMatcher(None, leaf, lf).ratio(), g == group

    best = max(known, key=score, default=None)
    return best if best is not None and score(best)[0] >= 0.6 else None


def check_keys(data: dict, settings: type[BaseModel] | None, source: str = "config") -> None:
    """Refuse (ConfigError) the first key no settings group has, naming the closest valid key; a learner
    setting outside its group (an old ungrouped key, or one in the wrong group) is named with its place,
    e.g. ``settings.lr: moved to settings.optim.lr``.

    settings: the named learner's settings model (None: an unknown learner, reported elsewhere; the
    settings are then not checked here).
    """
    key = _unknown_key(data, RunConfig, settings)
    if key is None or (key.startswith("settings.") and settings is None):
        return
    known = known_keys(settings)
    leaf = key.rpartition(".")[2]
    homes = [k for k in known if k.rpartition(".")[2] == leaf and k.startswith("settings.")]
    if key.startswith("settings.") and len(homes) == 1:  # a learner setting in another group, or ungrouped
        raise ConfigError(f"{source}: {key}: moved to {homes[0]}")
    best = closest_key(key, known)
    hint = f" (did you mean {best}?)" if best else ""
    raise ConfigError(f"{source}: unknown key {key}{hint}")


def dump_config(config: RunConfig) -> str:
    """YAML text of a resolved config (every default written out)."""
    return yaml.safe_dump(config.model_dump(mode="json"), sort_keys=False)
