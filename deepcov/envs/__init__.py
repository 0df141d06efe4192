"""Thin environment adapters over the batched ``World``.

- ``CoverageEnv``: a ``gymnasium.Env`` (batch 1), registered as ``deepcov/Coverage-v0`` (``ENV_ID``)
  by ``import deepcov``, so ``gymnasium.make("deepcov/Coverage-v0", shapes=[(8, 8, 2)])`` works, and
  ``gymnasium.make_vec("deepcov/Coverage-v0", num_envs=N)`` gives the vector env.
- ``CoverageVectorEnv``: a ``gymnasium.vector.VectorEnv`` driven by one World of batch N.
- ``CoverageTorchRLEnv``: a TorchRL ``EnvBase``.
- ``ContinuousCoverageEnv``: the continuous-action world (docs/continuous.md), registered as
  ``deepcov/CoverageContinuous-v0`` (``ENV_CONTINUOUS_ID``), ``Box`` actions; ``ContinuousCoverageVectorEnv`` its
  vector env (``make_vec``); ``ContinuousTorchRLEnv`` its TorchRL ``EnvBase``.
- ``Coverage3DEnv``: the 3D world (docs/world3d.md) as a ``gymnasium.Env``, registered as
  ``deepcov/Coverage3D-v0`` (``ENV3D_ID``): ``gymnasium.make("deepcov/Coverage3D-v0", families=["house"])``.
- ``Coverage3DTorchRLEnv``: a TorchRL ``EnvBase`` over a ``World3D`` (a library of scenes).
- ``Continuous3DCoverageEnv``: the continuous-action 3D world (docs/continuous3d.md), registered as
  ``deepcov/Coverage3DContinuous-v0`` (``ENV3D_CONTINUOUS_ID``), ``Box`` actions; ``Continuous3DTorchRLEnv`` its
  TorchRL ``EnvBase``.

The classes are imported when first asked for (torch and TorchRL are slow to import), so
``import deepcov`` can register the environment by name alone.
"""

ENV_ID = "deepcov/Coverage-v0"
ENV3D_ID = "deepcov/Coverage3D-v0"
ENV_CONTINUOUS_ID = "deepcov/CoverageContinuous-v0"
ENV3D_CONTINUOUS_ID = "deepcov/Coverage3DContinuous-v0"

__all__ = [
    "ENV_ID",
    "ENV3D_ID",
    "ENV_CONTINUOUS_ID",
    "ENV3D_CONTINUOUS_ID",
    "Continuous3DCoverageEnv",
    "Continuous3DTorchRLEnv",
    "ContinuousCoverageEnv",
    "ContinuousCoverageVectorEnv",
    "ContinuousTorchRLEnv",
    "CoverageEnv",
    "CoverageVectorEnv",
    "CoverageTorchRLEnv",
    "Coverage3DEnv",
    "Coverage3DTorchRLEnv",
]


def __getattr__(name: str):
    if name == "CoverageEnv":
        from deepcov.envs.gym_env import CoverageEnv

        return CoverageEnv
    if name == "CoverageVectorEnv":
        from deepcov.envs.gym_vector import CoverageVectorEnv

        return CoverageVectorEnv
    if name == "CoverageTorchRLEnv":
        from deepcov.envs.torchrl_env import CoverageTorchRLEnv

        return CoverageTorchRLEnv
    if name in ("ContinuousCoverageEnv", "ContinuousCoverageVectorEnv", "Continuous3DCoverageEnv"):
        from deepcov.envs import gym_continuous

        return getattr(gym_continuous, name)
    if name in ("ContinuousTorchRLEnv", "Continuous3DTorchRLEnv"):
        from deepcov.envs import torchrl_continuous

        return getattr(torchrl_continuous, name)
    if name == "Coverage3DEnv":
        from deepcov.envs.gym_env3d import Coverage3DEnv

        return Coverage3DEnv
    if name == "Coverage3DTorchRLEnv":
        from deepcov.envs.torchrl_env3d import Coverage3DTorchRLEnv

        return Coverage3DTorchRLEnv
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
