# Makes: deepcov/checkpoints/tabular3d_small.pt (python benchmarks/make_checkpoints.py --only tabular3d_small)
# Train: deepcov train configs/tabular3d_small.yaml --run-dir runs/tabular3d_small
# The 3D tabular reference: Q-learning on one small 3D case (ring:625591475, case 4 of world3d/small: 11 targets,
# 800 poses), state (pose, targets seen) in a sparse table; greedy takes 13 steps, cover-then-tour 9, the
# exact optimum 8. About 30 s on one core (docs/tabular.md, "The 3D tabular reference").
learner: tabular3d
seed: 0
world3d:              # the world of deepcov/cases/world3d/small.json
  cell: 1.0
  n_points: 12
  pan_steps: 4
  tilts_deg: [-45.0, 0.0]
  max_steps: 60
settings:
  cases: world3d/small
  case: 4
  start: case
  episodes: 60000
  alpha: 1.0            # the 3D world is deterministic: α = 1 is the exact backup
  gamma: 1.0            # undiscounted: the greatest return is the fewest steps
  epsilon0: 1.0
  epsilon_decay: 0.9999993
  n_envs: 256
  checkpoint_every: 20000
  val_every: 5000
  log_every: 100
