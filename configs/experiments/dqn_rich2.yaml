# DQN on random objects with the `rich2` observation: `rich` plus a two-step look-ahead (grid kinematics only).
# Train: deepcov train configs/experiments/dqn_rich2.yaml --run-dir runs/dqn_rich2
learner: dqn
seed: 0
world:
  kinematics: grid
  shapes: null          # random objects (world.md §2)
settings:
  env:
    observation: rich2    # plain | rich | rich2 (deepcov/sim/observations.py)
    device: cpu
    threads: 1
    num_envs: 64
  collector:
    total_frames: 1500000
    time_limit_s: 1800    # the 30-minute budget (null: frames only)
    frames_per_batch: 256
    init_random_frames: 10240
    eps_init: 1.0
    eps_end: 0.02
    eps_frames: 150000
  buffer:
    buffer_size: 200000
    batch_size: 256
    checkpoint_buffer: false
  optim:
    lr: 0.0005
    lr_end_factor: 0.1
    updates_per_batch: 4
    max_grad_norm: 10.0
  loss:
    gamma: 0.97
    n_steps: 3
    loss_function: smooth_l1
    reward_scale: 0.1
    target_update: soft
    tau: 0.005
    hard_update_interval: 1000
  model:
    hidden: [256, 256]
    network: action_in    # mlp | dueling | action_in
    head: 64
  logger:
    val_every_frames: 50000
    val_cases: 128
    val_seed: 1000003
    figure_every_frames: 250000
    checkpoint_every_frames: 100000
    log_every_frames: 10000
    keep_best: true
