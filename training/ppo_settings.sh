#!/bin/sh
# MaskablePPO settings for the batched environment, compared at equal env steps on val
# (docs/learning.md): the v1 block of training/hyperparams/maskable_ppo.yml as it was
# (8 environments x 256 steps, minibatches of 256, 5 epochs, critic [256, 256]); the same
# updates with 128 batched environments x 16 steps; the same with a critic of [64, 64]
# (the v1 block now); 128 x 32 steps with minibatches of 512 and a critic of [64, 64].
# Default observation, 3 seeds each, 300k env steps, checkpoints every 50k scored on val
# by training.curves (docs/results/learning/ppo-settings/). A finished run is read back.
# Then at the budget of the default-observation agents (2M env steps, violation penalty, the
# YAML's v1 block; the default-penalty group of training/learned_baselines.sh is the
# reference): 3 epochs an update, and minibatches of 1024 (docs/results/learning/ppo-settings-2m/).
# Run from the repository root: sh training/ppo_settings.sh
set -e
PY=${PY:-.venv/bin/python}
ENV=attgym/ConstrainedSlew-v1
FEAT="--env-kwargs turn_features:False rollout_features:False feasibility_features:False"
EVAL="-n 300000 --eval-freq 50000 --eval-suite val --eval-episodes 50 --no-progress --no-tensorboard -v 0"
for S in 0 1 2; do
  [ -f runs/pposet_base_$S/run.json ] || $PY -m training.train --algo maskable_ppo --env $ENV \
    --seed $S $EVAL $FEAT --n-envs 8 --hyperparams n_steps:256 batch_size:256 n_epochs:5 \
    --log-dir runs/pposet_base_$S
  [ -f runs/pposet_b128_$S/run.json ] || $PY -m training.train --algo maskable_ppo --env $ENV \
    --seed $S $EVAL $FEAT --n-envs 128 --hyperparams n_steps:16 batch_size:256 n_epochs:5 \
    --log-dir runs/pposet_b128_$S
  [ -f runs/pposet_c64_$S/run.json ] || $PY -m training.train --algo maskable_ppo --env $ENV \
    --seed $S $EVAL $FEAT --n-envs 128 --hyperparams n_steps:16 batch_size:256 n_epochs:5 \
    "policy_kwargs:dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh)" \
    --log-dir runs/pposet_c64_$S
  [ -f runs/pposet_fast_$S/run.json ] || $PY -m training.train --algo maskable_ppo --env $ENV \
    --seed $S $EVAL $FEAT --n-envs 128 --hyperparams n_steps:32 batch_size:512 n_epochs:5 \
    "policy_kwargs:dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh)" \
    --log-dir runs/pposet_fast_$S
done
$PY -m training.curves \
  --group "8 envs x 256 steps, minibatch 256, critic [256, 256]=runs/pposet_base_0,runs/pposet_base_1,runs/pposet_base_2" \
  --group "128 envs x 16 steps, minibatch 256, critic [256, 256]=runs/pposet_b128_0,runs/pposet_b128_1,runs/pposet_b128_2" \
  --group "128 envs x 16 steps, minibatch 256, critic [64, 64]=runs/pposet_c64_0,runs/pposet_c64_1,runs/pposet_c64_2" \
  --group "128 envs x 32 steps, minibatch 512, critic [64, 64]=runs/pposet_fast_0,runs/pposet_fast_1,runs/pposet_fast_2" \
  --out docs/results/learning/ppo-settings
E2M="-n 2000000 --eval-freq 100000 --save-freq 100000 --eval-suite val --eval-episodes 50 --no-progress --no-tensorboard -v 0"
PEN="--env-kwargs turn_features:False rollout_features:False feasibility_features:False violation:penalty"
for S in 0 1 2; do
  [ -f runs/scratch_plainpen_$S/run.json ] || SEEDS=$S sh training/learned_baselines.sh default-penalty
  [ -f runs/thr_e3_$S/run.json ] || $PY -m training.train --algo maskable_ppo --env $ENV \
    --seed $S $E2M --hyperparams n_epochs:3 $PEN --log-dir runs/thr_e3_$S
  [ -f runs/thr_b1024_$S/run.json ] || $PY -m training.train --algo maskable_ppo --env $ENV \
    --seed $S $E2M --hyperparams batch_size:1024 $PEN --log-dir runs/thr_b1024_$S
done
$PY -m training.curves --baseline greedy=greedy \
  --group "5 epochs, minibatches of 256 (the YAML's)=runs/scratch_plainpen_0,runs/scratch_plainpen_1,runs/scratch_plainpen_2" \
  --group "3 epochs=runs/thr_e3_0,runs/thr_e3_1,runs/thr_e3_2" \
  --group "minibatches of 1024=runs/thr_b1024_0,runs/thr_b1024_1,runs/thr_b1024_2" \
  --out docs/results/learning/ppo-settings-2m
