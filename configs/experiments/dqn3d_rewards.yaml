# The 3D DQN on the rewards alone (no demonstrator): configs/dqn3d.yaml without its expert group, with full
# exploration at the start. Learns to see many targets per step and never to collide, but not the end game
# (docs/world3d.md §12).
# Train: deepcov train configs/experiments/dqn3d_rewards.yaml --run-dir runs/dqn3d_rewards
learner: dqn3d
seed: 0
settings:
  env:
    num_envs: 64
    threads: 1
  scenes:
    per_family: 16
  collector:
    total_frames: 3000000
    time_limit_s: 1500
    frames_per_batch: 128
    init_random_frames: 5000
    eps_init: 1.0
    eps_end: 0.02
    eps_frames: 100000
  buffer:
    buffer_size: 300000
    batch_size: 256
  optim:
    lr: 0.001
    lr_end_factor: 0.1
    updates_per_batch: 1
    max_grad_norm: 10.0
  loss:
    gamma: 0.97
    double_dqn: true
    reward_scale: 0.1
    tau: 0.01
  model:
    hidden: [64, 64]
    head: 32
  logger:
    val_every_frames: 50000
    val_cases: 64
    checkpoint_every_frames: 100000
    log_every_frames: 10000
