"""deepcov: camera coverage planning with ray tracing and reinforcement learning.

Importing the package registers the gymnasium environment ``deepcov/Coverage-v0`` (by entry-point
strings: nothing heavy is imported until ``gymnasium.make``).
"""

__version__ = "0.1.0"

ENV_ID = "deepcov/Coverage-v0"


def _register() -> None:
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        # No max_episode_steps: the world truncates at config.max_steps, so no TimeLimit is added.
        gymnasium.register(
            id=ENV_ID,
            entry_point="deepcov.envs.gym_env:CoverageEnv",
            vector_entry_point="deepcov.envs.gym_vector:CoverageVectorEnv",
        )


_register()
