"""A run's config: which learner, its world, its settings and the seed; the checks of its keys.

Learner settings live beside their learner; ``deepcov.learners.registry`` types a run config's
``settings`` with the named learner's model (``load_run_config``).
"""

from __future__ import annotations

import yaml
from pydantic import BaseModel, SerializeAsAny, field_validator

from deepcov.sim.config import WorldConfig
from deepcov.sim3d.config import World3DConfig
from deepcov.util.settings import ConfigError, Strict


class RunConfig(Strict):
    """A training run: which learner, its world, its settings and the seed.

    ``settings`` is an instance of the named learner's own settings model; raw YAML data is
    typed by ``deepcov.learners.validate_run_config``, which asks the learner registry for
    that model (this module, the ground floor, knows no learner).
    """

    learner: str
    seed: int = 0
    world: WorldConfig = WorldConfig()
    # a 3D learner's world (docs/world3d.md); None for the 2D learners, which read ``world``
    world3d: World3DConfig | None = None
    settings: SerializeAsAny[Strict]

    @field_validator("settings", mode="before")
    @classmethod
    def _typed_settings(cls, value):
        if not isinstance(value, Strict):
            raise ValueError("must be a learner's settings model (deepcov.learners.validate_run_config types raw data)")
        return value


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
