# MaskablePPO (sb3-contrib), the main agent: invalid actions are masked in training and
# in evaluation (env.action_masks()). rl-zoo3 layout: one block per env id.
# From scratch these settings learn slowly (see training/README.md, "Observation ablations"); the
# shipped policy is a behaviour-cloned start (training.pretrain) fine-tuned with --init-from.
attgym/ConstrainedSlew-v0:
  n_envs: 8                 # the policy forward is batched over the 8 envs (batched env by default)
  n_timesteps: !!float 2e6
  policy: 'MlpPolicy'
  n_steps: 256              # rollout = n_envs * n_steps = 2048 steps (~100 episodes)
  batch_size: 256
  n_epochs: 5
  gamma: 0.995              # episodes are short (5-25 steps) and rewards telescope
  gae_lambda: 0.95
  learning_rate: lin_3e-4
  clip_range: 0.2
  ent_coef: 0.01            # the policy turned nearly deterministic early at 0.005
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[256, 256], vf=[256, 256]), activation_fn=nn.Tanh)"
  # Training-only reward shaping (evaluation uses the plain env): distance potential and a
  # truncation penalty. k = 1 learned to arrive by 100k steps but then stayed greedy
  # (median C1 ratio to A* 1.49 at 1.2M); k = 0.3 leaves more room to the cost.
  env_wrapper:
    - training.shaping.ProgressShaping: {k: 0.3, truncation_penalty: 1.0, gamma: 0.995}
  env_kwargs:
    suite: train
    suite_size: 3000        # more instances than the default 200: the test gap is large
    cost: C1
    mask_visited: true      # no revisits (A*'s paths are simple); see README
    invalid_action: raise   # masks make a masked action a bug, not a penalty
    turn_features: true     # per-action turn cosines
    rollout_features: true  # per-action cost of taking the link, then the shortest path:
                            # the signal that got the shipped policy to A*'s cost

# attgym/ConstrainedSlew-v1 (feasible success): the v0 block plus the per-action
# feasibility hint of the rollout completions (feasibility_features), and a smaller
# actor (pi=[64, 64]: it learns the hint as well as [256, 256] did and plans faster).
# The shipped reference policy: behaviour cloning of the rollout-feasible baseline on
# this block, python -m training.pretrain --env attgym/ConstrainedSlew-v1 --expert
# rollout-feasible (attgym/data/policies/README.md).
attgym/ConstrainedSlew-v1:
  n_envs: 128               # batched env: one compiled step of 128 instances; the rollout
  n_timesteps: !!float 2e6  # (128 x 16 = 2048 steps) and the minibatches are those of 8 x 256;
  policy: 'MlpPolicy'       # with the [64, 64] critic this learned as well on val at equal env
  n_steps: 16               # steps (3 seeds each, docs/learning.md), 3-4x faster here
  batch_size: 256
  n_epochs: 5
  gamma: 0.995
  gae_lambda: 0.95
  learning_rate: lin_3e-4
  clip_range: 0.2
  ent_coef: 0.01
  vf_coef: 0.5
  max_grad_norm: 0.5
  # fused Adam: one kernel updates every parameter (the same Adam; ~15% faster updates on
  # CPU, bench/bench_training.py)
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh, optimizer_kwargs=dict(fused=True))"
  # No reward wrapper: training optimises the registered environment's own reward (with
  # the v0 block's ProgressShaping it learned no better: docs/learning.md, reward ablation).
  env_kwargs:
    suite: train
    suite_size: 3000
    cost: C1
    mask_visited: true
    invalid_action: raise
    turn_features: true
    rollout_features: true
    feasibility_features: true  # per action: does the rollout completion keep every constraint
    violation: penalty          # the violation depth in the reward (1 unit a degree): from
                                # scratch 97% feasible success on val at 2M against 87% with
                                # violation: fail (no reward change; docs/learning.md)

# attgym/ConstrainedSlew-v2 (v1 whose default observation adds each link's turn cosines
# and its worst constraint margin along the segment): the v1 block's loop and networks,
# the default observation, and the prior-logit actor (training/prior_policy.py): the
# logits are the MLP's plus learned weights times the per-action blocks slot_progress,
# slot_link_margin, slot_turn and slot_goal_turn (the progress weight starts at -3, the
# others at 0). From scratch, no imitation, no reward wrapper (docs/learning.md).
attgym/ConstrainedSlew-v2:
  n_envs: 128
  n_timesteps: !!float 1e6
  policy: 'PriorPolicy'
  n_steps: 16
  batch_size: 256
  n_epochs: 5
  gamma: 0.995
  gae_lambda: 0.95
  learning_rate: lin_3e-4
  clip_range: 0.2
  ent_coef: 0.01
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh, optimizer_kwargs=dict(fused=True))"
  env_kwargs:
    suite: train
    suite_size: 3000
    cost: C1
    mask_visited: true
    invalid_action: raise
    violation: penalty          # the violation depth in the reward, 1 unit a degree
