# DQN ablation: no masks in training; a masked action is a penalised no-op.
attgym/ConstrainedSlew-v0:
  n_envs: 4
  n_timesteps: !!float 2e6
  policy: 'MlpPolicy'
  learning_rate: !!float 1e-4
  buffer_size: 100000       # ~140 MB of observations (177 float32, obs + next obs)
  learning_starts: 10000
  batch_size: 128
  gamma: 0.995
  train_freq: 4
  gradient_steps: 1
  target_update_interval: 2000
  exploration_fraction: 0.2
  exploration_initial_eps: 1.0
  exploration_final_eps: 0.05
  max_grad_norm: 10
  policy_kwargs: "dict(net_arch=[256, 256])"
  env_kwargs:
    suite: train
    cost: C1
    mask_visited: true      # no revisits (A*'s paths are simple); see README
    invalid_action: noop
    invalid_action_penalty: 0.1

# attgym/ConstrainedSlew-v1 (feasible success): the same block; a violating arrival is no
# success. An ablation of the learned baselines (docs/learning.md, training.curves).
attgym/ConstrainedSlew-v1:
  n_envs: 4
  n_timesteps: !!float 2e6
  policy: 'MlpPolicy'
  learning_rate: !!float 1e-4
  buffer_size: 100000       # ~140 MB of observations (177 float32, obs + next obs)
  learning_starts: 10000
  batch_size: 128
  gamma: 0.995
  train_freq: 4
  gradient_steps: 1
  target_update_interval: 2000
  exploration_fraction: 0.2
  exploration_initial_eps: 1.0
  exploration_final_eps: 0.05
  max_grad_norm: 10
  policy_kwargs: "dict(net_arch=[256, 256])"
  env_kwargs:
    suite: train
    cost: C1
    mask_visited: true      # no revisits (A*'s paths are simple); see README
    invalid_action: noop
    invalid_action_penalty: 0.1
    violation: fail
