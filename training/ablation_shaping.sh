#!/bin/sh
# Reward ablation (docs/learning.md): MaskablePPO from scratch on the registered
# attgym/ConstrainedSlew-v1 with its own reward only (env_wrapper:null: no training-time
# ProgressShaping), default observation, the same seeds and budget as the shaped runs of
# training/scratch_baselines.sh (1M env steps, 3 seeds, checkpoints every 100k scored on
# val); the curves of both in docs/results/learning/ablation-shaping/. Resumable.
# Run from the repository root after training/scratch_baselines.sh.
set -e
PY=${PY:-.venv/bin/python}
ENV=attgym/ConstrainedSlew-v1
EVAL="-n 1000000 --eval-freq 100000 --save-freq 100000 --eval-suite val --eval-episodes 50 --no-progress --no-tensorboard -v 0"
OUT=docs/results/learning/ablation-shaping
mkdir -p $OUT/policies
for S in 0 1 2; do
  RUN=runs/scratch_noshaping_$S
  if [ ! -f $RUN/run.json ]; then
    if [ -f $RUN/state.json ]; then
      $PY -m training.train --log-dir $RUN --resume --no-progress --no-tensorboard -v 0
    else
      $PY -m training.train --algo maskable_ppo --env $ENV --seed $S $EVAL \
        --hyperparams env_wrapper:null \
        --env-kwargs turn_features:False rollout_features:False feasibility_features:False \
        --log-dir $RUN
    fi
  fi
  cp $RUN/best_policy.npz $OUT/policies/seed_$S.npz
  cp $RUN/run.json $OUT/policies/seed_$S.run.json
done
$PY -m training.curves --out $OUT \
  --group "shaped (the YAML's ProgressShaping)=runs/scratch_default_0,runs/scratch_default_1,runs/scratch_default_2" \
  --group "the registered env's reward only=runs/scratch_noshaping_0,runs/scratch_noshaping_1,runs/scratch_noshaping_2" \
  --baseline greedy=greedy
