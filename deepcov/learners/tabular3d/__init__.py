"""Tabular Q-learning on one small 3D case, the 3D world's tabular reference (docs/tabular.md).

``settings`` (what a config's ``settings:`` holds), ``case`` (the case and its dynamics as lookups),
``qlearning`` (the sparse table and the loop), ``training`` (run directory, checkpoints, resume),
``policy`` (the greedy policy of a trained table).
"""

from deepcov.learners.tabular3d.policy import Tabular3DPolicy, policy_from_checkpoint
from deepcov.learners.tabular3d.settings import Tabular3DSettings, check_run
from deepcov.learners.tabular3d.training import train

__all__ = ["Tabular3DPolicy", "Tabular3DSettings", "check_run", "policy_from_checkpoint", "train"]
