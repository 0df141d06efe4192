# Train: deepcov train configs/experiments/td3_3d.yaml --run-dir runs/td3_3d [seed=1]
# TD3 in the continuous-action 3D world (docs/continuous3d.md §7): moves anywhere in the cube of one cell, any pan
# and tilt change up to one lattice step, zoom as its nearest level. The anchored actor starts from the shipped
# 3D DQN: its ActionInNet scores the 126 lattice actions (frozen, scorer_lr 0), their softmax over the lattice
# actions plus a learned residual (at most 0.25 of the unit box) is the action; the critics learn the starting
# actor's values for the first 20 000 frames. 28 training meshes (4 per family), 16 validation meshes against greedy
# next-best-view. At most 14 minutes of wall clock on one thread, set-up included.
learner: td3_3d
seed: 0
settings:
  env: {num_envs: 32, threads: 1}
  scenes: {per_family: 4}
  collector: {total_frames: 300000, time_limit_s: 840, frames_per_batch: 128, init_random_frames: 0}
  buffer: {buffer_size: 300000, batch_size: 256}
  optim: {lr: 0.0003, actor_lr: 0.0001, scorer_lr: 0.0, updates_per_batch: 4, actor_delay_frames: 20000}
  model: {actor: anchored, hidden: [256, 256], residual: 0.25, init_from: dqn3d}
  loss: {gamma: 0.97, reward_scale: 0.1, exploration_std: 0.1, exploration_std_end: 0.02}
  logger: {val_every_frames: 10000, val_cases: 16, checkpoint_every_frames: 50000}
