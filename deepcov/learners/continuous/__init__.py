"""The continuous-action learners, SAC and TD3 (TorchRL's ``SACLoss`` and ``TD3Loss``), on the off-policy loop."""

from deepcov.learners.continuous.settings import SACSettings, TD3Settings, check_run
from deepcov.learners.continuous.training import policy_from_checkpoint, train_sac, train_td3

__all__ = ["SACSettings", "TD3Settings", "check_run", "policy_from_checkpoint", "train_sac", "train_td3"]
