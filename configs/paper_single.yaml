# Makes: deepcov/checkpoints/tabular_single.pt (python benchmarks/make_checkpoints.py --only tabular_single)
# Train: deepcov train configs/paper_single.yaml --run-dir runs/tabular_single
# The paper's single-object run (world.md §8, §9; Fig. 5a, 5b): 5000 episodes on (a, b, c) = (8, 8, 2),
# the paper's state (cell, n_new, d̂), one environment, ε decayed after every step.
learner: tabular
seed: 0
world:
  shapes: [[8.0, 8.0, 2.0]]
settings:
  episodes: 5000
  alpha: 0.1
  gamma: 0.8
  epsilon0: 0.9
  epsilon_decay: 0.9999
  mode: sequential
  state: paper
  checkpoint_every: 1000
  val_every: 250
  log_every: 1
