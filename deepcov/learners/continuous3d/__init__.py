"""TD3 and SAC in the continuous-action 3D world (continuous3d.md §7): ``td3_3d`` and ``sac_3d``."""

from deepcov.learners.continuous3d.settings import SAC3DSettings, TD33DSettings, check_run
from deepcov.learners.continuous3d.training import policy_from_checkpoint, train_sac_3d, train_td3_3d

__all__ = ["SAC3DSettings", "TD33DSettings", "check_run", "policy_from_checkpoint", "train_sac_3d", "train_td3_3d"]
