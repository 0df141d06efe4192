# Makes: deepcov/checkpoints/dqn_objects.pt (python benchmarks/make_checkpoints.py --only dqn_objects)
# Train: deepcov train configs/dqn_objects.yaml --run-dir runs/dqn_objects
# DQN on a mix of shape families: a new object every episode, its family drawn by weight (deepcov/sim/objects.py),
# read only through its points and the look-ahead (observation after_points), so one network serves any object.
# Leave one family out: add  "world.families={bell: 1, box: 1, ...}"  without that family (README, "Objects").
learner: dqn
seed: 1                 # the shipped checkpoint's run; seed 0's run is in the README beside it
world:
  kinematics: grid
  shapes: null          # random objects from the mix below
  families:             # family -> weight (deepcov.sim.objects.FAMILIES)
    bell: 1.0
    box: 1.0
    dome: 1.0
    trapezoid: 1.0
    l_shape: 1.0
    house: 1.0
    star: 1.0
    blob: 1.0
    bumps: 1.0
    spline: 1.0
settings:
  env:
    observation: after_points  # after without (a, b, c) (deepcov/sim/observations.py)
    device: cpu
    threads: 1
    num_envs: 64
  collector:
    total_frames: 3000000
    time_limit_s: 1800    # the 30-minute budget (null: frames only)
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
    network: action_in    # mlp | dueling | action_in
    head: 64
  logger:
    val_every_frames: 50000
    val_cases: 128
    val_seed: 1000003
    figure_every_frames: 250000
    checkpoint_every_frames: 100000
    log_every_frames: 10000
    keep_best: true
