# Makes: deepcov/checkpoints/dqn.pt (python benchmarks/make_checkpoints.py --only dqn)
# Train: deepcov train configs/dqn_fast_expert.yaml --run-dir runs/dqn [--time-limit 60: the one-minute run]
# DQN on random objects in one minute: configs/experiments/dqn_fast.yaml on both cores, with the oracle as a demonstrator.
# Before the first frame the oracle plays 4 episodes on each of 256 random objects of their own (about 10 s) and
# the network takes 1 000 steps on the large-margin loss alone (DQfD's pretraining, about 17 s); then the fast
# loop, each gradient step adding 5x that loss, and every 20k frames the greedy network plays on the objects and
# the oracle labels the states it reaches (DAgger). Rewards and TD loss as in dqn_fast.yaml.
learner: dqn
seed: 0
world:
  kinematics: grid
  shapes: null          # random objects (world.md §2)
settings:
  env:
    observation: after    # plain | rich | rich2 | after (deepcov/sim/observations.py)
    device: cpu
    threads: 2            # both cores (the pretraining and the update)
    num_envs: 256
  collector:
    total_frames: 10000000
    time_limit_s: 1800    # at most 30 minutes, the oracle's solving and the pretraining included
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
    double_dqn: false
    target_update: soft
    tau: 0.01
    hard_update_interval: 1000
  model:
    hidden: [256, 256]
    network: action_in
    head: 32
  logger:
    val_every_frames: 50000
    val_cases: 128
    val_seed: 1000003
    figure_every_frames: 1000000
    checkpoint_every_frames: 100000
    log_every_frames: 10000
    keep_best: true
  expert:
    objects: 256          # solved in about 10 s on this project's CPU
    episodes_per_object: 4
    eps: 0.2
    weight: 5.0           # the ranking survives the first TD updates (weight 1 loses it: 0.98 -> 0.92 success)
    margin: 0.1
    batch_size: 256
    pretrain_steps: 1000
    dagger_every_frames: 20000
    max_learner_states: 100000   # about 300 MB of after observations
