#!/bin/sh
# The learned baselines of docs/learning.md (docs/results/learning/): the main
# agent (SlotPolicy: behaviour cloning of the best-known search, then MaskablePPO on
# attgym/ConstrainedSlew-v1 with the shipped policy's observation; 5 seeds) and the
# ablations (MLP MaskablePPO from the default observation, PPO and DQN on the penalised
# no-op variant; 3 seeds each), each 40k env steps with a checkpoint every 10k; DAgger of
# the SlotPolicy with the receding-beam expert (3 seeds, 7 rounds, about 26k env steps
# each); then the learning curves on val. About 100 min on the 2-core development machine.
# Run from the repository root: sh training/learned_baselines.sh
set -e
PY=${PY:-.venv/bin/python}
ENV=attgym/ConstrainedSlew-v1
SLOT=training/hyperparams/maskable_ppo_slot.yml
EVAL="-n 40000 --eval-freq 10000 --eval-suite val --eval-episodes 50 --no-progress --no-tensorboard -v 0"

for S in 0 1 2 3 4; do
  BC=runs/slot_bc_$S
  mkdir -p $BC
  if [ "$S" != "0" ] && [ ! -f $BC/demos.npz ]; then  # the demonstrations of seed 0, reused
    cp runs/slot_bc_0/demos.npz runs/slot_bc_0/demos.json $BC/
  fi
  [ -f $BC/pretrained.zip ] || $PY -m training.pretrain --env $ENV --expert best-known \
    --conf-file $SLOT --seed $S --log-dir $BC --no-progress
  FT=runs/slot_ft_$S
  [ -f $FT/run.json ] || $PY -m training.train --algo maskable_ppo --env $ENV --conf-file $SLOT \
    --seed $S --init-from $BC/pretrained.zip $EVAL --log-dir $FT
  mkdir -p $FT/eval/policies
  cp $BC/pretrained_policy.npz $FT/eval/policies/policy_000000000.npz  # step 0: the clone
done
for S in 0 1 2; do
  [ -f runs/abl_mppo_$S/run.json ] || $PY -m training.train --algo maskable_ppo --env $ENV \
    --seed $S $EVAL --env-kwargs turn_features:False rollout_features:False \
    feasibility_features:False --log-dir runs/abl_mppo_$S
  [ -f runs/abl_ppo_$S/run.json ] || $PY -m training.train --algo ppo --env $ENV --seed $S \
    $EVAL --log-dir runs/abl_ppo_$S
  [ -f runs/abl_dqn_$S/run.json ] || $PY -m training.train --algo dqn --env $ENV --seed $S \
    $EVAL --log-dir runs/abl_dqn_$S
done
for S in 0 1 2; do  # resumes a run cut short; a finished one is read back
  $PY -m training.dagger --conf-file $SLOT --env-kwargs suite_size:6000 --seed $S \
    --rounds 6 --first 1500 --per-round 750 --log-dir runs/dagger_$S
done
$PY -m training.curves \
  --group "SlotPolicy, BC of best-known + MaskablePPO (v1, shipped observation)=runs/slot_ft_0,runs/slot_ft_1,runs/slot_ft_2,runs/slot_ft_3,runs/slot_ft_4" \
  --group "MaskablePPO, MLP, default observation=runs/abl_mppo_0,runs/abl_mppo_1,runs/abl_mppo_2" \
  --group "PPO, MLP, no-op variant=runs/abl_ppo_0,runs/abl_ppo_1,runs/abl_ppo_2" \
  --group "DQN, MLP, no-op variant=runs/abl_dqn_0,runs/abl_dqn_1,runs/abl_dqn_2" \
  --group "SlotPolicy, DAgger of the receding-beam expert (v1, shipped observation)=runs/dagger_0,runs/dagger_1,runs/dagger_2" \
  --baseline "shipped policy=reference" --baseline "rollout-feasible=rollout-feasible" \
  --out docs/results/learning
