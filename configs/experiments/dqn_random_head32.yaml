# DQN on random objects, a variant with a cheaper update (benchmarks/dqn_speed.py measures it beside the default).
# Train: deepcov train configs/experiments/dqn_random_head32.yaml --run-dir runs/dqn_head32 [--time-limit 60]
# Against configs/dqn_random.yaml: a 32-wide per-action head (about half the update's
# cost), learning rate 1e-3, ε annealed over 25k frames, 5k random frames first, target rate 0.01.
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
    num_envs: 64
  collector:
    total_frames: 3000000
    time_limit_s: 1800    # at most 30 minutes (null: frames only; --time-limit shortens it)
    frames_per_batch: 256
    init_random_frames: 5120
    eps_init: 1.0
    eps_end: 0.02
    eps_frames: 25000
  buffer:
    buffer_size: 200000
    batch_size: 256
    checkpoint_buffer: false
  optim:
    lr: 0.001
    updates_per_batch: 4
    max_grad_norm: 10.0
  loss:
    gamma: 0.97
    n_steps: 3
    loss_function: smooth_l1
    reward_scale: 0.1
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
    figure_every_frames: 250000
    checkpoint_every_frames: 100000
    log_every_frames: 10000
    keep_best: true
