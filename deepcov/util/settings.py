"""The settings machinery every config shares: strict, frozen models and YAML reading.

``Strict`` is the base of every settings group (the world's, the run's, each learner's): unknown
keys are errors, values are immutable, types are strict, and a bad value gives ``ConfigError`` with
a one-line message. Dotted ``key=value`` overrides and YAML files are read here.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ConfigDict, ValidationError


class ConfigError(ValueError):
    """A config file or override that cannot be used (one-line message)."""


class _Keywords(type(BaseModel)):
    """Keyword construction, ``WorldConfig(frameskip=4)``: an unknown keyword is a TypeError naming it, as
    Python gives for a function (wrappers that probe keywords retry without one on TypeError). Validation of
    data (``from_data``, nested models) does not pass here: there an unknown key stays a one-line error."""

    def __call__(cls, *args, **kwargs):
        unexpected_keyword(cls.__name__, kwargs, cls.model_fields)
        return super().__call__(*args, **kwargs)


class Strict(BaseModel, metaclass=_Keywords):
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


def unexpected_keyword(name: str, given: dict, known) -> None:
    """TypeError, worded as Python's, for the first keyword of ``given`` that ``known`` lacks."""
    for key in given:
        if key not in known:
            raise TypeError(f"{name}() got an unexpected keyword argument {key!r}")


def as_json(data: Any) -> str:
    """JSON text of plain data; ConfigError for anything else (dates, objects) and for nesting too deep."""
    import json

    try:
        return json.dumps(data)
    except (TypeError, ValueError) as err:
        raise ConfigError(f"not plain data ({err})") from None
    except RecursionError:
        raise ConfigError("nested too deeply") from None


def as_tuple(value: Any) -> Any:
    """A list given for a tuple field (Python keyword data; strict mode would refuse it) as a tuple."""
    return tuple(value) if isinstance(value, list) else value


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
