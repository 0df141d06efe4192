# The fast configuration (configs/experiments/dqn_fast.yaml) run for an hour with a decaying learning rate: lr 1e-3 falling
# linearly to 1e-4 at 6.3 M frames (about what one core of a 2-core AMD EPYC collects and learns in 60 minutes
# while the other core is busy).
# A candidate for checkpoints/dqn.pt (README "DQN cost"); everything else is dqn_fast.yaml's.
# Train: deepcov train configs/experiments/dqn_fast_decay.yaml --run-dir runs/dqn_fast_decay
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
    total_frames: 6300000
    time_limit_s: 3600    # 60 minutes (--time-limit shortens it)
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
    lr_end_factor: 0.1    # linear decay to 1e-4 at total_frames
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
