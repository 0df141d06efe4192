"""The learners deepcov knows, in one table: name -> settings model, ``train``, ``policy_from_checkpoint``.

Each learner is one module of this package; adding one is that module and one entry in
``LEARNERS``. Config loading, evaluation and the train command all ask this table, so no
lower layer finds a learner by its name. A learner's module is imported the first time
the table is asked about it, by the loader written out beside its entry (the DQN imports
torchrl, which takes seconds); the modules import only what lies below this package
(sim, runs, eval, figures) and ``learners.base``, so nothing imports back up into it.

A learner module provides:

- a settings model (a ``deepcov.config.Strict`` subclass): what a config's ``settings:`` holds;
- ``train(config, run, *, resume, device, budget) -> TrainResult``: train into the prepared
  ``RunDir``, log the metrics vocabulary (``deepcov.runs.metrics``), stop when the config's own
  schedule or the ``Budget`` ends, write ``checkpoint.pt``;
- ``policy_from_checkpoint(data, config, world)``: the greedy policy ``(world, state) -> actions
  [B]`` of one of its checkpoints (``data``, whose stored config is ``config``);
- ``check_run(config)``: ValueError (one line) for settings that cannot run here (called before
  anything is written to the run directory).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

from pydantic import ValidationError

from deepcov.learners.base import TrainResult
from deepcov.runs.checkpoints import CheckpointError, load_checkpoint
from deepcov.runs.config import RunConfig, check_keys
from deepcov.sim.config import WorldConfig
from deepcov.sim3d.config import World3DConfig
from deepcov.util.settings import ConfigError, Strict, apply_overrides, one_line, read_mapping


def _runs_anywhere(config: RunConfig) -> None:
    """A learner without settings that depend on this machine."""


class LearnerParts(NamedTuple):
    settings: type[Strict]
    train: Callable[..., TrainResult]
    policy_from_checkpoint: Callable
    check_run: Callable[[RunConfig], None] = _runs_anywhere
    world: str = "2d"  # the world its policies act in: "2d" (sim.World) or "3d" (sim3d.World3D)
    teams: bool = False  # trains K agents (world.agents); the others train one
    continuous: bool = False  # acts in a continuous-action world (sim.continuous / sim3d.continuous, by ``world``)


def _tabular() -> LearnerParts:
    from deepcov.learners import tabular

    return LearnerParts(tabular.TabularSettings, tabular.train, tabular.policy_from_checkpoint, tabular.check_run)


def _tabular3d() -> LearnerParts:
    from deepcov.learners import tabular3d

    return LearnerParts(
        tabular3d.Tabular3DSettings, tabular3d.train, tabular3d.policy_from_checkpoint, tabular3d.check_run, "3d"
    )


def _dqn() -> LearnerParts:
    from deepcov.learners import dqn

    return LearnerParts(dqn.DQNSettings, dqn.train, dqn.policy_from_checkpoint, dqn.check_run)


def _dqn3d() -> LearnerParts:
    from deepcov.learners import dqn3d

    return LearnerParts(dqn3d.DQN3DSettings, dqn3d.train, dqn3d.policy_from_checkpoint, dqn3d.check_run, "3d")


def _team() -> LearnerParts:
    from deepcov.learners import team

    return LearnerParts(team.TeamSettings, team.train, team.policy_from_checkpoint, team.check_run, teams=True)


def _sac() -> LearnerParts:
    from deepcov.learners import continuous

    parts = continuous.policy_from_checkpoint, continuous.check_run
    return LearnerParts(continuous.SACSettings, continuous.train_sac, *parts, continuous=True)


def _td3() -> LearnerParts:
    from deepcov.learners import continuous

    parts = continuous.policy_from_checkpoint, continuous.check_run
    return LearnerParts(continuous.TD3Settings, continuous.train_td3, *parts, continuous=True)


def _ppo() -> LearnerParts:
    from deepcov.learners import continuous
    from deepcov.learners.continuous.ppo import train_ppo

    parts = continuous.policy_from_checkpoint, continuous.check_run
    return LearnerParts(continuous.PPOSettings, train_ppo, *parts, continuous=True)


def _continuous3d(name: str) -> Callable[[], LearnerParts]:
    def parts() -> LearnerParts:
        from deepcov.learners import continuous3d as c

        settings, train = {"td3_3d": (c.TD33DSettings, c.train_td3_3d), "sac_3d": (c.SAC3DSettings, c.train_sac_3d)}[
            name
        ]
        return LearnerParts(settings, train, c.policy_from_checkpoint, c.check_run, "3d", continuous=True)

    return parts


LEARNERS: dict[str, Callable[[], LearnerParts]] = {
    "tabular": _tabular,
    "tabular3d": _tabular3d,
    "dqn": _dqn,
    "dqn3d": _dqn3d,
    "team": _team,
    "sac": _sac,
    "td3": _td3,
    "ppo": _ppo,
    "td3_3d": _continuous3d("td3_3d"),
    "sac_3d": _continuous3d("sac_3d"),
}


def get_learner(name: str) -> LearnerParts:
    """The parts of learner ``name``; ValueError (one line) for a name the table does not hold."""
    if name not in LEARNERS:
        raise ValueError(f"unknown learner {name!r} (known: {', '.join(sorted(LEARNERS))})")
    return LEARNERS[name]()


def learner_world(name: str) -> str | None:
    """The world ("2d" or "3d") learner ``name``'s policies act in; None for a name the table does not hold."""
    return get_learner(name).world if name in LEARNERS else None


def checkpoint_world(data: dict, device="cpu"):
    """The world a checkpoint's policy acts in, in random-object mode (any object at reset): the 2D world, or the
    continuous-action world for a continuous learner's. CheckpointError (one line) for an unusable checkpoint."""
    from deepcov.eval.scoring import evaluation_world

    config = checkpoint_config(data)
    if get_learner(config.learner).continuous and get_learner(config.learner).world == "2d":
        from deepcov.sim.continuous import ContinuousWorld

        return ContinuousWorld(config.world.random_objects(), device=device, seed=0)
    return evaluation_world(config.world, device)


# ----------------------------------------------------------------- run configs
# Settings renamed so that both learners name their validation alike (``val_cases``, ``val_seed``,
# ``val_every``): the old names are read as the new ones, from config files with a DeprecationWarning.
RENAMED = {"tabular": {"val_size": "val_cases", "eval_every": "val_every"}}


def _renamed(data: dict, source: str, warn: bool) -> dict:
    """``data`` with a learner's renamed settings under their new names; ConfigError when both are given."""
    learner = data.get("learner")
    renames = RENAMED.get(learner, {}) if isinstance(learner, str) else {}
    settings = data.get("settings")
    if not isinstance(settings, dict) or not set(renames) & set(settings):
        return data
    settings = dict(settings)
    for old, new in renames.items():
        if old in settings:
            if new in settings:
                raise ConfigError(f"{source}: settings.{old} and settings.{new} are one setting: give {new}")
            if warn:
                warnings.warn(f"{source}: settings.{old} is now settings.{new}", DeprecationWarning, stacklevel=4)
            settings[new] = settings.pop(old)
    return {**data, "settings": settings}


def validate_run_config(data: dict, source: str = "config", warn: bool = True) -> RunConfig:
    """A RunConfig from plain data, its ``settings`` typed by the learner's model; ConfigError (one line).

    warn: a DeprecationWarning for settings under their earlier names (``RENAMED``); a checkpoint's stored
    config is read without it."""
    if not isinstance(data, dict):
        raise ConfigError(f"{source} is not a mapping")
    data = _renamed(data, source, warn)
    name = data.get("learner")
    model = get_learner(name).settings if isinstance(name, str) and name in LEARNERS else None
    check_keys(data, model, source)
    if model is None:
        known = ", ".join(sorted(LEARNERS))
        what = f"unknown learner {name!r}" if isinstance(name, str) else f"needs a learner name (got {name!r})"
        raise ConfigError(f"{source}: learner: {what} (known: {known})")
    # Groups are validated from plain data in JSON mode (``Strict.from_data``: strict types, lists for tuples).
    try:
        settings = model.from_data(data.get("settings") or {})
    except ValidationError as err:
        dot = "." if err.errors()[0]["loc"] else ": "
        raise ConfigError(f"{source}: settings{dot}{one_line(err)}") from None
    except ConfigError as err:
        raise ConfigError(f"{source}: settings: {err}") from None
    typed = {**data, "settings": settings}
    for key, model in (("world", WorldConfig), ("world3d", World3DConfig)):
        if data.get(key) is not None:
            typed[key] = _typed_world(model, data[key], f"{source}: {key}")
    try:
        config = RunConfig.model_validate(typed)
    except ValidationError as err:
        raise ConfigError(f"{source}: {one_line(err)}") from None
    if config.world.agents > 1 and not get_learner(name).teams:
        raise ConfigError(f"{source}: world.agents: learner {name} trains one agent (learner team trains K)")
    return config


def _typed_world(model, data, where: str):
    """A world's config from plain data; ConfigError (one line) naming the key under ``where``."""
    try:
        return model.from_data(data)
    except ValidationError as err:
        dot = "." if err.errors()[0]["loc"] else ": "
        raise ConfigError(f"{where}{dot}{one_line(err)}") from None
    except ConfigError as err:
        raise ConfigError(f"{where}: {err}") from None


def load_run_config(path: str | Path, overrides: list[str] = ()) -> RunConfig:
    """Read and validate a run config file with dotted ``key=value`` overrides; ConfigError (one line)."""
    return validate_run_config(apply_overrides(read_mapping(path), list(overrides)), str(path))


def checkpoint_config(data: dict) -> RunConfig:
    """The RunConfig stored in a checkpoint, validated; CheckpointError (one line) when it is not usable."""
    try:
        config = validate_run_config(data["config"], "config", warn=False)
    except ConfigError as err:
        raise CheckpointError(str(err)) from None
    if config.learner != data["learner"]:
        raise CheckpointError(f"labelled learner {data['learner']!r} but its config is for {config.learner!r}")
    return config


# ----------------------------------------------------------------- policies
def policy_for_checkpoint(path_or_data: str | Path | dict, world):
    """The greedy policy ``(world, state) -> actions [B]`` of a checkpoint (a path or a loaded dict),
    from the learner that made it. Raises CheckpointError (one line) for a missing, corrupt or unknown one."""
    data = path_or_data if isinstance(path_or_data, dict) else load_checkpoint(path_or_data)
    learner = data.get("learner")
    if not isinstance(learner, str) or learner not in LEARNERS:
        raise CheckpointError(f"made by unknown learner {learner!r}")
    return get_learner(learner).policy_from_checkpoint(data, checkpoint_config(data), world)
