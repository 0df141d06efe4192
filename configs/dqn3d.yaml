# Makes: deepcov/checkpoints/dqn3d.pt (python benchmarks/make_checkpoints.py --only dqn3d)
# Train: deepcov train configs/dqn3d.yaml --run-dir runs/dqn3d
# The 3D DQN (docs/world3d.md §12): one Q-network over per-action look-ahead features, trained on 16 meshes of
# each of the seven families (one fixed library, traced once per machine into the scene cache), a new mesh and
# start every episode, validated on 64 meshes of their own seed against greedy next-best-view. Greedy
# next-best-view is its demonstrator: 512 of its episodes (a fifth of their actions random) label 18 000 states,
# 1 000 steps of DQfD's large-margin pretraining on them come before the first frame, and the margin loss stays
# beside the TD loss (weight 1). At most 25 minutes of wall clock on one core, everything included.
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
    init_random_frames: 0
    eps_init: 0.2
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
  expert:
    planner: greedy
    episodes: 512
    eps: 0.2
    horizon: 100
    pretrain_steps: 1000
    weight: 1.0
    margin: 0.1
    batch_size: 256
