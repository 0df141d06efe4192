# DQN on the plain observation (pose, camera, coverage mask, a, b, c): a dueling MLP of generic layers only,
# its inputs scaled from their known bounds to [-1, 1]; the rewards-only recipe behind the plain DQN, before the demonstrator (configs/dqn_plain_expert.yaml makes deepcov/checkpoints/dqn_plain.pt; docs/journal.md).
# Train: deepcov train configs/experiments/dqn_plain.yaml --run-dir runs/dqn_plain --time-limit 600
learner: dqn
seed: 0
world:
  kinematics: grid
  shapes: null          # random objects (world.md §2)
settings:
  env:
    observation: plain    # World.observe
    device: cpu
    threads: 1
    num_envs: 64
  collector:
    total_frames: 10000000
    time_limit_s: 1800    # the same 30-minute budget as configs/dqn_random.yaml
    frames_per_batch: 256
    init_random_frames: 10240
    eps_init: 1.0
    eps_end: 0.02
    eps_frames: 150000
  buffer:
    buffer_size: 200000
    batch_size: 256
    checkpoint_buffer: false
  optim:
    lr: 0.0005
    updates_per_batch: 4
    max_grad_norm: 10.0
  loss:
    gamma: 0.97
    n_steps: 3
    loss_function: smooth_l1
    reward_scale: 0.1
    target_update: soft
    tau: 0.005
    hard_update_interval: 1000
  model:
    hidden: [256, 256]
    network: dueling      # action_in needs per-action features
    head: 64
    normalize: true       # a fixed affine layer from observations.observation_bounds to [-1, 1]
  logger:
    val_every_frames: 25000
    val_cases: 128
    val_seed: 1000003
    figure_every_frames: 10000000  # no greedy-episode figures in a short run
    checkpoint_every_frames: 100000
    log_every_frames: 10000
    keep_best: true       # the final model is the best-validated one
