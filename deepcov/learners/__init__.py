"""The learners: each one a subpackage (``tabular``, ``dqn``), all of them named in one table (``registry``).

Adding a learner is its subpackage and one entry in ``registry.LEARNERS``.
"""

from deepcov.learners.base import TrainResult
from deepcov.learners.registry import (
    LEARNERS,
    checkpoint_config,
    checkpoint_world,
    get_learner,
    load_run_config,
    policy_for_checkpoint,
    validate_run_config,
)

__all__ = [
    "LEARNERS",
    "TrainResult",
    "checkpoint_config",
    "checkpoint_world",
    "get_learner",
    "load_run_config",
    "policy_for_checkpoint",
    "validate_run_config",
]
