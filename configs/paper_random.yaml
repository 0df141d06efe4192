# Makes: deepcov/checkpoints/tabular_random.pt (python benchmarks/make_checkpoints.py --only tabular_random)
# Train: deepcov train configs/paper_random.yaml --run-dir runs/tabular_random
# The paper's random-object run (world.md §8, §9; Fig. 5c): 100 000 episodes, a new object every episode,
# the paper's state. Batched: n_envs environments share the table (see deepcov/learners/tabular/training.py).
learner: tabular
seed: 0
world:
  shapes: null
settings:
  episodes: 100000
  alpha: 0.1
  gamma: 0.8
  epsilon0: 0.9
  epsilon_decay: 0.9999
  mode: batched
  n_envs: 1024
  state: paper
  checkpoint_every: 20000
  val_every: 10000
  log_every: 100
  val_cases: 512
  val_seed: 12345
