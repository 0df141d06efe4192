# The exact-MDP variant of paper_single: state (cell, coverage mask) instead of (cell, n_new, d̂),
# the same object and the paper's α, γ, ε0. The paper's schedule (5000 episodes, ε <- 0.9999 ε) ends
# exploring long before this much larger state space is learnt, so this config explores for longer:
# 1024 environments share the table and ε decays 0.99999986 per environment step (about 0.3 at the end).
# Its greedy policy is compared with the oracle's optimum (world.md §9: 5.42 steps on average).
learner: tabular
seed: 0
world:
  shapes: [[8.0, 8.0, 2.0]]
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
