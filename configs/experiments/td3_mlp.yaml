# Makes: runs/td3_s{0,1,2} (the TD3 rows with an MLP actor in the continuous-action table of docs/results.md)
# Train: deepcov train configs/experiments/td3_mlp.yaml --run-dir runs/td3_s0 seed=0
# TD3 (TorchRL's TD3Loss) in the continuous-action world (docs/continuous.md): an MLP actor over the `after`
# observation, the lattice oracle's plans as demonstrations (5 000 pretraining steps, then a behaviour-cloning
# term beside the actor loss), 10 minutes of wall time on one thread.
learner: td3
seed: 0
world:
  kinematics: continuous   # the continuous-action world needs continuous positions (it refuses grid)
  shapes: null
settings:
  env: {observation: after, num_envs: 32, threads: 1}
  collector: {total_frames: 300000, time_limit_s: 600, frames_per_batch: 128, init_random_frames: 4096}
  buffer: {buffer_size: 300000, batch_size: 256}
  optim: {lr: 0.0003, actor_lr: 0.0003, updates_per_batch: 16}
  model: {actor: mlp, hidden: [256, 256]}
  loss: {gamma: 0.97, reward_scale: 0.1, exploration_std: 0.2, exploration_std_end: 0.05}
  logger: {val_every_frames: 20000, val_cases: 128, checkpoint_every_frames: 50000}
  expert: {objects: 512, episodes_per_object: 4, pretrain_steps: 5000, weight: 1.0}
