# DQN on random objects, the fast configuration: the learner's time goes to fewer, larger gradient steps.
# Against configs/dqn_random.yaml: one update of 512 samples per 256 frames (not four of 256), no double DQN
# (one forward pass fewer per update), 256 envs, a 32-wide per-action head, lr 1e-3, epsilon over 25k frames,
# target rate 0.01. benchmarks/dqn_speed.py measures the two side by side (README "DQN cost").
# Train: deepcov train configs/experiments/dqn_fast.yaml --run-dir runs/dqn_fast [--time-limit 60]
learner: dqn
seed: 0
world:
  kinematics: grid
  shapes: null          # random objects (world.md §2)
settings:
  env:
    observation: after    # plain | rich | rich2 | after (deepcov/sim/observations.py)
    device: cpu
    threads: 1
    num_envs: 256
  collector:
    total_frames: 10000000
    time_limit_s: 1800    # at most 30 minutes (null: frames only; --time-limit shortens it)
    frames_per_batch: 256
    init_random_frames: 5120
    eps_init: 1.0
    eps_end: 0.02
    eps_frames: 25000
  buffer:
    buffer_size: 200000
    batch_size: 512
    checkpoint_buffer: false
  optim:
    lr: 0.001
    updates_per_batch: 1
    max_grad_norm: 10.0
  loss:
    gamma: 0.97
    n_steps: 3
    loss_function: smooth_l1
    reward_scale: 0.1
    double_dqn: false     # one network pass fewer per update (the online one over the next observations)
    target_update: soft
    tau: 0.01
    hard_update_interval: 1000
  model:
    hidden: [256, 256]
    network: action_in    # mlp | dueling | action_in
    head: 32
  logger:
    val_every_frames: 50000
    val_cases: 128
    val_seed: 1000003
    figure_every_frames: 1000000
    checkpoint_every_frames: 100000
    log_every_frames: 10000
    keep_best: true
