#!/bin/sh
# From-scratch MaskablePPO at a 1M-step budget (docs/learning.md): the v1 block of
# training/hyperparams/maskable_ppo.yml with the default observation (no turn, rollout or
# feasibility features) and with the per-action turn features, 3 seeds each, a checkpoint
# every 100k env steps scored on val by training.curves (docs/results/learning/scratch-*/),
# each seed's val-selected policy and run record copied beside the curves. A finished run
# is read back; an interrupted one resumes.
# Run from the repository root: sh training/scratch_baselines.sh
set -e
PY=${PY:-.venv/bin/python}
ENV=attgym/ConstrainedSlew-v1
EVAL="-n 1000000 --eval-freq 100000 --save-freq 100000 --eval-suite val --eval-episodes 50 --no-progress --no-tensorboard -v 0"
run() {  # run NAME SEED FEATURES...: one seed of one configuration, resumable
  NAME=$1; S=$2; shift 2
  RUN=runs/scratch_${NAME}_$S
  OUT=docs/results/learning/scratch-$NAME
  mkdir -p $OUT/policies
  if [ ! -f $RUN/run.json ]; then
    if [ -f $RUN/state.json ]; then
      $PY -m training.train --log-dir $RUN --resume --no-progress --no-tensorboard -v 0
    else
      $PY -m training.train --algo maskable_ppo --env $ENV --seed $S $EVAL --env-kwargs "$@" \
        --log-dir $RUN
    fi
  fi
  cp $RUN/best_policy.npz $OUT/policies/seed_$S.npz
  cp $RUN/run.json $OUT/policies/seed_$S.run.json
}
BASE="--baseline shipped-policy=reference --baseline rollout-feasible=rollout-feasible --baseline greedy=greedy"
for S in 0 1 2; do
  run default $S turn_features:False rollout_features:False feasibility_features:False
done
$PY -m training.curves $BASE --out docs/results/learning/scratch-default \
  --group "MaskablePPO from scratch, default observation (v1)=runs/scratch_default_0,runs/scratch_default_1,runs/scratch_default_2"
for S in 0 1 2; do
  run turn $S turn_features:True rollout_features:False feasibility_features:False
done
$PY -m training.curves $BASE --out docs/results/learning/scratch-turn \
  --group "MaskablePPO from scratch, turn features (v1)=runs/scratch_turn_0,runs/scratch_turn_1,runs/scratch_turn_2"
