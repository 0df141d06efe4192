"""deepcov: camera coverage planning with ray tracing and reinforcement learning.

Importing the package registers the gymnasium environments ``deepcov/Coverage-v0``,
``deepcov/CoverageContinuous-v0``, ``deepcov/Coverage3D-v0`` and ``deepcov/Coverage3DContinuous-v0`` (by entry-point
strings: nothing heavy is imported until ``gymnasium.make``). ``load_policy`` loads a shipped or
saved checkpoint's greedy policy.

The package is laid out by concern (docs/api.md): ``util`` < ``sim`` < ``envs``, ``runs`` < ``eval``
< ``figures`` < ``learners`` < ``experiments`` < ``cli``. The flat module paths of earlier releases
(``deepcov.world``, ``deepcov.config``, ...) still import, with a DeprecationWarning naming the new one.
"""

from __future__ import annotations

import sys
import warnings
from dataclasses import dataclass
from importlib.abc import Loader, MetaPathFinder
from importlib.machinery import ModuleSpec
from types import ModuleType
from typing import Any

from deepcov.envs import ENV3D_CONTINUOUS_ID, ENV3D_ID, ENV_CONTINUOUS_ID, ENV_ID

__version__ = "0.1.0"
__all__ = [
    "ENV3D_CONTINUOUS_ID",
    "ENV3D_ID",
    "ENV_CONTINUOUS_ID",
    "ENV_ID",
    "LoadedPolicy",
    "__version__",
    "load_policy",
]


@dataclass(frozen=True)
class LoadedPolicy:
    """A checkpoint's greedy policy, the world it acts in, and its run config.

    Call it as any policy: ``actions = policy(world, state)``; ``policy.world`` is the checkpoint's
    world in random-object mode (any object can be given at reset, ``deepcov.eval.scoring.evaluation_world``).
    """

    policy: Any
    world: Any
    config: Any
    checkpoint: str

    def __call__(self, world, state):
        return self.policy(world, state)


def load_policy(checkpoint: str = "dqn", device: str = "cpu") -> LoadedPolicy:
    """The greedy policy of a checkpoint: a shipped name (``"dqn"``, ``"tabular_single"``; ``deepcov
    configs`` lists them) or a path. Raises CheckpointError (one line) for a missing or invalid one."""
    from deepcov.learners import checkpoint_config, checkpoint_world, policy_for_checkpoint
    from deepcov.runs import shipped
    from deepcov.runs.checkpoints import load_checkpoint

    path = shipped.resolve_checkpoint(checkpoint)
    data = load_checkpoint(path)
    config = checkpoint_config(data)
    world = checkpoint_world(data, device)  # the continuous-action world for a sac, td3 or ppo checkpoint
    return LoadedPolicy(policy_for_checkpoint(data, world), world, config, str(path))


# ----------------------------------------------------------------- the module paths of earlier releases
MOVED = {
    "deepcov.geometry": "deepcov.sim.geometry",
    "deepcov.objects": "deepcov.sim.objects",
    "deepcov.world": "deepcov.sim.world",
    "deepcov.oracle": "deepcov.sim.oracle",
    "deepcov.policies": "deepcov.sim.policies",
    "deepcov.observations": "deepcov.sim.observations",
    "deepcov.plots": "deepcov.sim.draw",
    "deepcov.evaluation": "deepcov.eval.scoring",
    "deepcov.render": "deepcov.figures.render",
    "deepcov.explore": "deepcov.figures.explore",
    "deepcov.compare": "deepcov.experiments.compare",
    "deepcov.training": "deepcov.experiments.training",
    "deepcov.jsonio": "deepcov.util.jsonio",
    "deepcov.shipped": "deepcov.runs.shipped",
}
SPLIT = {"deepcov.config": ("deepcov.util.settings", "deepcov.sim.config", "deepcov.runs.config")}


class _MovedModules(MetaPathFinder, Loader):
    """``import deepcov.world`` gives ``deepcov.sim.world`` (the same module object), with a warning."""

    def find_spec(self, fullname, path=None, target=None):
        return ModuleSpec(fullname, self) if fullname in MOVED or fullname in SPLIT else None

    def create_module(self, spec):
        homes = SPLIT.get(spec.name, (MOVED.get(spec.name),))
        warnings.warn(f"{spec.name} moved to {' and '.join(homes)}", DeprecationWarning, stacklevel=3)
        for home in homes:
            __import__(home)
        if spec.name in MOVED:
            return sys.modules[homes[0]]
        merged = ModuleType(spec.name, f"Earlier home of the names now in {', '.join(homes)}.")
        for home in homes:
            merged.__dict__.update({k: v for k, v in vars(sys.modules[home]).items() if not k.startswith("__")})
        return merged

    def exec_module(self, module):
        pass


sys.meta_path.append(_MovedModules())


def _register() -> None:
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        # No max_episode_steps: the world truncates at config.max_steps, so no TimeLimit is added.
        gymnasium.register(
            id=ENV_ID,
            entry_point="deepcov.envs.gym_env:CoverageEnv",
            vector_entry_point="deepcov.envs.gym_vector:CoverageVectorEnv",
        )
    if ENV_CONTINUOUS_ID not in gymnasium.registry:
        gymnasium.register(
            id=ENV_CONTINUOUS_ID,
            entry_point="deepcov.envs.gym_continuous:ContinuousCoverageEnv",
            vector_entry_point="deepcov.envs.gym_continuous:ContinuousCoverageVectorEnv",
        )
    if ENV3D_ID not in gymnasium.registry:
        # The 3D world truncates at its config's max_steps too.
        gymnasium.register(id=ENV3D_ID, entry_point="deepcov.envs.gym_env3d:Coverage3DEnv")
    if ENV3D_CONTINUOUS_ID not in gymnasium.registry:
        gymnasium.register(id=ENV3D_CONTINUOUS_ID, entry_point="deepcov.envs.gym_continuous:Continuous3DCoverageEnv")


def _is_the_command() -> bool:
    """Whether this process is the ``deepcov`` command (its console script or ``python -m deepcov.cli``)."""
    import os

    return os.path.basename(sys.argv[0]) == "deepcov" or "deepcov.cli" in getattr(sys, "orig_argv", ())


def _register_holding_ctrl_c() -> None:
    """Register, holding a Ctrl-C until the imports are done: one inside numpy's import surfaces as an
    unrelated ImportError. Then it is the command's exit (130, one line), or a KeyboardInterrupt elsewhere."""
    from deepcov.util.interrupt import deferred_interrupt

    try:
        with deferred_interrupt():
            _register()
    except KeyboardInterrupt:
        if not _is_the_command():
            raise
        print("deepcov: interrupted", file=sys.stderr)
        raise SystemExit(130) from None


_register_holding_ctrl_c()
