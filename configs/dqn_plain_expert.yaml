# Makes: deepcov/checkpoints/dqn_plain.pt (python benchmarks/make_checkpoints.py --only dqn_plain)
# Train: deepcov train configs/dqn_plain_expert.yaml --run-dir runs/dqn_plain
# DQN on the plain observation with the oracle as a demonstrator (DQfD + DAgger): configs/experiments/dqn_plain.yaml plus a
# large-margin loss on labelled states of 3 072 random objects of their own (solved in 3-6 minutes on one core) that
# asks the optimal actions to be valued a step above the others. Before the first frame the network takes 3 000 steps
# on that loss alone (DQfD's pretraining); then each gradient step adds 5x it, and every 25k frames the network's own
# episodes are labelled by the oracle (DAgger). A second head on the trunk learns which of the 9 moves walk into the
# object (loss.aux_collision_weight; Q does not read it). Rewards and TD loss unchanged. A frame budget (2.72 M: 95
# minutes with three runs sharing the two cores of a slow VM, about 30 on a faster one, two runs at a time) rather
# than a time limit, so that a run repeats exactly on one machine; the kept weights are the best of checks on 512
# cases.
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
    total_frames: 2720000  # what 30 minutes bought the earlier, time-limited configuration on the faster machine
    time_limit_s: null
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
    aux_collision_weight: 1.0  # binary cross-entropy of the collision head on the replayed states (the env's labels)
  model:
    hidden: [256, 256]
    network: dueling      # action_in needs per-action features
    head: 64
    normalize: true       # a fixed affine layer from observations.observation_bounds to [-1, 1]
  logger:
    val_every_frames: 25000
    val_cases: 512         # 128 cases rank checkpoints that differ by one case in 128
    val_seed: 1000003
    figure_every_frames: 10000000  # no greedy-episode figures in a short run
    checkpoint_every_frames: 100000
    log_every_frames: 10000
    keep_best: true       # the final model is the best-validated one
  expert:
    objects: 3072         # random objects the oracle plays on before learning (their own seed)
    episodes_per_object: 4
    eps: 0.2              # a fifth of the demonstrated actions random: states off the best path, labelled too
    weight: 5.0           # the margin loss beside the TD loss: 1.0 lets the TD updates undo the pretraining
    margin: 0.1           # one step after the reward scale
    batch_size: 256
    dagger_every_frames: 25000  # the network's own episodes on the next 256 objects, labelled by the oracle (DAgger)
    pretrain_steps: 3000  # DQfD's pretraining on the margin loss alone, before the first frame
