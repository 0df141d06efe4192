"""The paper's tabular Q-learning, deepcov's reference learner (world.md §8).

``settings`` (what a config's ``settings:`` holds), ``training`` (the loop, its checkpoints and
resume), ``policy`` (the greedy policy of a trained table).
"""

from deepcov.learners.tabular.policy import TabularPolicy, dense_table, policy_from_checkpoint, sparse_table
from deepcov.learners.tabular.settings import TabularSettings, check_run
from deepcov.learners.tabular.training import train

__all__ = [
    "TabularPolicy",
    "TabularSettings",
    "check_run",
    "dense_table",
    "policy_from_checkpoint",
    "sparse_table",
    "train",
]
