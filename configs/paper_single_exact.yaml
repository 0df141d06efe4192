# The exact-MDP variant of paper_single: state (cell, coverage mask) instead of (cell, n_new, d̂),
# same object, same Q-learning; compared with the oracle's optimum (SPEC §9: 5.42 steps on average).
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
  state: exact
  checkpoint_every: 1000
  eval_every: 250
  log_every: 1
