# The paper's tabular learner (world.md §8) on one object that is not a bell: the L-shaped step of
# deepcov/cases/objects/step.json, given by its 11 boundary points. A sanity anchor beside the DQN on families.
# Train: deepcov train configs/experiments/tabular_step.yaml --run-dir runs/tabular_step
# The exact-state variant (as configs/experiments/paper_single_exact.yaml): configs/experiments/tabular_step_exact.yaml
learner: tabular
seed: 0
world:
  points:
    - [[3, 0], [3, 4], [3, 8], [5, 8], [7, 8], [7, 6], [7, 4], [10, 4], [13, 4], [13, 2], [13, 0]]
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
