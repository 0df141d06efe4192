"""Double DQN on the batched TorchRL coverage env, the learner that generalises across objects.

``settings`` (the grouped hyper-parameters), ``builders`` (env, networks, loss, buffer, greedy policy),
``training`` (its hooks of the off-policy loop, ``deepcov.learners.offpolicy``), ``egreedy`` (the ε-greedy
Collector hooks the team shares), ``resume`` (exact resume), ``expert`` (the oracle as a demonstrator),
``replay`` (compact replay storage).
"""

from deepcov.learners.dqn.settings import DQNSettings, check_run
from deepcov.learners.dqn.training import policy_from_checkpoint, train

__all__ = ["DQNSettings", "check_run", "policy_from_checkpoint", "train"]
