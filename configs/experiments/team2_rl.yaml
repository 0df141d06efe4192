# Train: deepcov train configs/experiments/team2_rl.yaml --run-dir runs/team2_rl
# configs/team2.yaml without its demonstrator, rewards only (the shipped team2 of the previous round; docs/team.md
# §6, "Without the demonstrator"). Two cameras sharing the coverage: VDN (QMixerLoss with TorchRL's VDNMixer) over one Q-network
# shared by both agents, each reading its own look-ahead observation (after) on the team's coverage and the other
# agent's position. The network starts as the shipped single-agent DQN (model.init_from: dqn, itself 30 minutes
# of training), the other's position with zero weights; then 30 minutes of team training on both cores, validated
# every 25k frames on 128 cases against the joint optimum (deepcov.sim.team_oracle).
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
    mixer: vdn            # vdn | qmix | independent (configs/experiments/team2_independent.yaml)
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
