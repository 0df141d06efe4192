"""The 3D DQN (world3d.md §12): one Q-network over per-action look-ahead features, for any 3D mesh."""

from deepcov.learners.dqn3d.settings import DQN3DSettings, check_run
from deepcov.learners.dqn3d.training import GreedyQ3D, policy_from_checkpoint, train

__all__ = ["DQN3DSettings", "GreedyQ3D", "check_run", "policy_from_checkpoint", "train"]
