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


def _is_the_command() -> bool:
    """Whether this process is the ``deepcov`` command (its console script or ``python -m deepcov.cli``)."""
    import os
    import sys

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
        import sys

        print("deepcov: interrupted", file=sys.stderr)
        raise SystemExit(130) from None


_register_holding_ctrl_c()
