# MaskablePPO with the action-scoring policy (training/slot_policy.py): one shared network
# scores each of the 52 links from its own features and the episode's context, instead of
# the MLP's per-slot output weights. The same environment as maskable_ppo.yml's v1 block.
# Start: behaviour cloning of the best-known search,
#   python -m training.pretrain --env attgym/ConstrainedSlew-v1 --expert best-known \
#     --conf-file training/hyperparams/maskable_ppo_slot.yml
attgym/ConstrainedSlew-v1:
  n_envs: 8
  n_timesteps: !!float 2e6
  policy: 'SlotPolicy'
  n_steps: 256
  batch_size: 256
  n_epochs: 5
  gamma: 0.995
  gae_lambda: 0.95
  learning_rate: lin_3e-4
  clip_range: 0.2
  ent_coef: 0.01
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(ctx_width=64, slot_arch=[32, 16], vf_arch=[256, 256])"
  env_wrapper:
    - training.shaping.ProgressShaping: {k: 0.3, truncation_penalty: 1.0, gamma: 0.995}
  env_kwargs:
    suite: train
    suite_size: 3000
    cost: C1
    mask_visited: true
    invalid_action: raise
    turn_features: true
    rollout_features: true
    feasibility_features: true
    violation: fail
