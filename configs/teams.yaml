# Makes: deepcov/checkpoints/teams.pt from seed=1, the best of 3 (python benchmarks/make_checkpoints.py --only teams)
# Train: deepcov train configs/teams.yaml --run-dir runs/teams (seed=1, seed=2: the other seeds)
# One network for teams of every size (docs/team.md §6, "One network for every K"): each camera reads its nearest 3
# teammates' relative positions with a present flag (env.teammates: nearest), so its observation does not depend
# on K; the split demonstrator labels teams of 2, 3 and 4 on one pool of bells (env.team_sizes; DAgger plays the
# sizes in turn) while VDN's TD loss learns on teams of 3 (world.agents). Started from the shipped dqn.pt (a team of
# one is that DQN: the teammate features start with zero weights and are all absent), 20 minutes on one thread,
# demonstrations included, validated every 15k frames on the same 128 cases at K = 2, 3 and 4 against the joint
# optimum; the mean over the sizes picks the kept weights.
learner: team
seed: 0
world:
  kinematics: grid
  shapes: null          # random objects (world.md §2)
  agents: 3
settings:
  env:
    observation: after
    teammates: nearest    # 3 nearest teammates: (dx, dy, present) each, for any K
    team_sizes: [2, 3, 4] # the demonstrator's and validation's sizes; TD plays world.agents
    num_envs: 64
    device: cpu
    threads: 1
  collector:
    total_frames: 10000000
    time_limit_s: 1200    # at most 20 minutes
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
    mixer: vdn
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
  expert:                 # the split demonstrator (deepcov.learners.team.split)
    labeller: split
    objects: 256
    episodes_per_object: 2
    eps: 0.2
    weight: 10.0            # the ranking dominates; the TD loss refines it
    margin: 0.1
    batch_size: 256
    pretrain_steps: 1000
    dagger_every_frames: 2500   # 512 greedy team episodes labelled each time
    max_learner_states: 100000
