# The 3D DQN on the small cases' world (a 1 m lattice, 4 pans, 2 tilts, 12 targets), so that it stands beside
# the tabular reference and the exact optimum on world3d/small: configs/dqn3d.yaml in that world, 8 minutes.
# Train: deepcov train configs/experiments/dqn3d_small.yaml --run-dir runs/dqn3d_small
learner: dqn3d
seed: 0
world3d:             # the small cases' world (deepcov/cases/world3d/small.json)
  cell: 1.0
  n_points: 12
  pan_steps: 4
  tilts_deg: [-45.0, 0.0]
  max_steps: 60
settings:
  env:
    num_envs: 64
    threads: 1
  scenes:
    per_family: 16
  collector:
    total_frames: 3000000
    time_limit_s: 480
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
