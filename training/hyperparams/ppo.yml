# PPO ablation: no masks; a masked action is a penalised no-op (invalid_action: noop).
# Same settings as maskable_ppo.yml otherwise.
attgym/ConstrainedSlew-v0:
  n_envs: 8
  n_timesteps: !!float 2e6
  policy: 'MlpPolicy'
  n_steps: 256
  batch_size: 256
  n_epochs: 5
  gamma: 0.995
  gae_lambda: 0.95
  learning_rate: lin_3e-4
  clip_range: 0.2
  ent_coef: 0.005
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[256, 256], vf=[256, 256]), activation_fn=nn.Tanh)"
  env_kwargs:
    suite: train
    cost: C1
    mask_visited: true      # no revisits (A*'s paths are simple); see README
    invalid_action: noop
    invalid_action_penalty: 0.1

# attgym/ConstrainedSlew-v1 (feasible success): the same block; a violating arrival is no
# success. An ablation of the learned baselines (docs/learning.md, training.curves).
attgym/ConstrainedSlew-v1:
  n_envs: 8
  n_timesteps: !!float 2e6
  policy: 'MlpPolicy'
  n_steps: 256
  batch_size: 256
  n_epochs: 5
  gamma: 0.995
  gae_lambda: 0.95
  learning_rate: lin_3e-4
  clip_range: 0.2
  ent_coef: 0.005
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[256, 256], vf=[256, 256]), activation_fn=nn.Tanh, optimizer_kwargs=dict(fused=True))"  # fused Adam
  env_kwargs:
    suite: train
    cost: C1
    mask_visited: true      # no revisits (A*'s paths are simple); see README
    invalid_action: noop
    invalid_action_penalty: 0.1
    violation: fail
