# The exact-state tabular learner (cell, coverage mask) on the L-shaped step of deepcov/cases/objects/step.json,
# as configs/experiments/paper_single_exact.yaml does on the paper's bell: it should reach the oracle's optimum.
# Train: deepcov train configs/experiments/tabular_step_exact.yaml --run-dir runs/tabular_step_exact
learner: tabular
seed: 0
world:
  points:
    - [[3, 0], [3, 4], [3, 8], [5, 8], [7, 8], [7, 6], [7, 4], [10, 4], [13, 4], [13, 2], [13, 0]]
settings:
  episodes: 500000
  alpha: 0.1
  gamma: 0.8
  epsilon0: 0.9
  epsilon_decay: 0.99999986
  mode: batched
  n_envs: 1024
  state: exact
  checkpoint_every: 100000
  val_every: 25000
  log_every: 100
