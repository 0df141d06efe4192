# Makes: deepcov/checkpoints/team2.pt (python benchmarks/make_checkpoints.py --only team2)
# Train: deepcov train configs/team2.yaml --run-dir runs/team2
# Two cameras sharing the coverage (docs/team.md §6): VDN (QMixerLoss with TorchRL's VDNMixer) over one Q-network
# shared by both agents, each reading its own look-ahead observation (after) on the team's coverage and the other
# agent's position, with the joint optimum as a demonstrator (deepcov.learners.team.expert: DQfD's margin on the
# summed Q, pretraining, and DAgger: the greedy team's own states labelled every 2 500 frames). The network starts as
# the shipped single-agent DQN (model.init_from: dqn, itself 30 minutes of training), the other's position with
# zero weights; then 30 minutes, demonstrations included, validated every 15k frames on 128 cases against the
# joint optimum (deepcov.sim.team_oracle).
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
    threads: 1            # one core: the three seeds ran side by side on the 2-core machine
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
    lr: 0.0003
    updates_per_batch: 4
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
    val_every_frames: 15000
    val_cases: 128
    checkpoint_every_frames: 50000
    keep_best: true
  expert:                 # the joint optimum as a demonstrator (deepcov.learners.team.expert)
    objects: 256
    episodes_per_object: 2
    eps: 0.2
    weight: 10.0            # the ranking dominates; the TD loss refines it
    margin: 0.1
    batch_size: 256
    pretrain_steps: 1000
    dagger_every_frames: 2500   # 512 greedy team episodes labelled each time
    max_learner_states: 100000  # about 800 MB of the two agents' after observations and labels
