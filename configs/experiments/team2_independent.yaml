# An experiment beside configs/experiments/team2_rl.yaml: the same run with independent DQNs (the baseline of docs/team.md §6).
# Train: deepcov train configs/experiments/team2_independent.yaml --run-dir runs/team2_independent
# Independent DQNs: each agent its own TD loss (TorchRL's DQNLoss) on the team's reward, no mixer, one Q-network
# shared by both agents; everything else as configs/experiments/team2_rl.yaml (rewards only, the warm start from
# the shipped dqn.pt included).
# docs/team.md §6 compares the two at the same frames: add --frames N to stop where that run stopped.
learner: team
seed: 0
world:
  kinematics: grid
  shapes: null          # random objects (world.md §2)
  agents: 2
settings:
  env:
    observation: after
    num_envs: 64
    device: cpu
    threads: 2
  collector:
    total_frames: 10000000
    time_limit_s: 1800    # at most 30 minutes
    frames_per_batch: 256
    init_random_frames: 2560
    eps_init: 0.2         # the warm start acts well already: little exploration
    eps_end: 0.02
    eps_frames: 50000
  buffer:
    buffer_size: 100000
    batch_size: 256
  optim:
    lr: 0.0005
    updates_per_batch: 2
    max_grad_norm: 10.0
  loss:
    mixer: independent    # each agent its own TD loss (DQNLoss) on the team reward, shared parameters
    gamma: 0.97
    n_steps: 3
    loss_function: smooth_l1
    reward_scale: 0.1
    tau: 0.01
  model:
    network: action_in
    hidden: [256, 256]
    head: 32
    init_from: dqn
  logger:
    log_every_frames: 10000
    val_every_frames: 25000
    val_cases: 128
    checkpoint_every_frames: 50000
    keep_best: true
