"""Run directories, run configs, checkpoints, the metrics logger, and the checkpoints and configs that ship."""
