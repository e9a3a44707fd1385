#!/bin/sh
# Learned baselines at their budgets (docs/learning.md, docs/results/learning/). Each run
# trains on the registered attgym/ConstrainedSlew-v1 (the YAML's v1 block; the v2 group
# on -v2 and its block; no reward wrapper unless a group says otherwise), scores a
# checkpoint every 100k env steps on val (training.curves, cached beside each checkpoint)
# and copies its val-selected policy and run record beside the curves. A finished run is
# read back and an interrupted one resumes, so the script can be rerun until it completes.
# Groups:
#   default  MaskablePPO from scratch, default observation, violation:fail, 3 seeds x 1M
#   default-penalty  the same with the YAML's violation:penalty, 3 seeds x 2M
#   default-wide  the default-penalty group with actor and critic of [256, 256], 3 seeds x 1M
#   turn     the same with the per-action turn features and ProgressShaping, 3 seeds x 1M
#   penalty  the main agent: MaskablePPO from scratch, the shipped policy's observation and
#            the YAML's violation:penalty (the violation depth in the reward), 5 seeds x 2M
#   slot     the main agent's settings with the action-scoring SlotPolicy (one network
#            scores each link from its own features: training/slot_policy.py) from random
#            weights, 3 seeds x 1M
#   slot-default  the same on the default observation, 3 seeds x 1M
#   v2       MaskablePPO from scratch on attgym/ConstrainedSlew-v2 (the default observation
#            with each link's turn cosines and constraint margin) with the prior-logit
#            actor (policy: PriorPolicy, training/prior_policy.py): the YAML's v2 block,
#            3 seeds x 1M
#   slot-v2  the v2 group's environment and YAML block with the SlotPolicy actor of the
#            slot group (each link scored from its progress, turns and margin), 3 seeds x 1M
#   shipped  the main agent with violation:fail (a violating arrival only fails), 3 seeds x 2M
#   noop     PPO and DQN on the penalised no-op variant (no masks), 3 seeds x 1M each
#   finetune MaskablePPO from the shipped policy's start (behaviour cloning of
#            rollout-feasible by the command of attgym/data/policies/README.md), the main
#            agent's settings (violation:penalty), 3 seeds x 2M; step 0 of the curves is
#            the clone
#   finetune-slot  MaskablePPO from a SlotPolicy start (behaviour cloning of the best-known
#            search into the slot group's network), violation:penalty, 3 seeds x 2M; step 0
#            of the curves is the clone
#   shaping  reward ablation: the default group with the v0 block's ProgressShaping
#   imitation  the 40k-step runs from imitation starts (SlotPolicy: behaviour cloning of
#            best-known then MaskablePPO, 5 seeds; DAgger, 3 seeds) and the 40k-step
#            from-scratch ablations, curves in docs/results/learning/curves.*
# Run from the repository root: sh training/learned_baselines.sh [GROUP ...] (default all);
# SEEDS="0 1" limits the default-penalty, default-wide, penalty, slot, slot-default, v2, slot-v2, shipped, finetune and finetune-slot groups to those seeds (the curves use the finished runs).
set -e
PY=${PY:-.venv/bin/python}
ENV=attgym/ConstrainedSlew-v1
COMMON="--eval-freq 100000 --save-freq 100000 --eval-suite val --eval-episodes 50 --no-progress --no-tensorboard -v 0"
BASE="--baseline shipped-policy=reference --baseline rollout-feasible=rollout-feasible --baseline greedy=greedy"
DEFAULT_FEATURES="turn_features:False rollout_features:False feasibility_features:False"
DEFAULT_OBS="$DEFAULT_FEATURES violation:fail"
TURN_OBS="turn_features:True rollout_features:False feasibility_features:False violation:fail"
SLOT_NET="policy_kwargs:dict(ctx_width=64, slot_arch=[32, 16], vf_arch=[64, 64], optimizer_kwargs=dict(fused=True))"
WIDE_NET="policy_kwargs:dict(net_arch=dict(pi=[256, 256], vf=[256, 256]), activation_fn=nn.Tanh, optimizer_kwargs=dict(fused=True))"
SHAPING="env_wrapper:[{training.shaping.ProgressShaping: {k: 0.3, truncation_penalty: 1.0, gamma: 0.995}}]"
run() {  # run RUN OUT ALGO STEPS SEED [ARGS...]: one resumable run; its export copied to OUT
  RUN=$1; OUT=$2; ALGO=$3; STEPS=$4; S=$5; shift 5
  mkdir -p $OUT/policies
  if [ ! -f $RUN/run.json ]; then
    if [ -f $RUN/state.json ]; then
      $PY -m training.train --log-dir $RUN --resume --no-progress --no-tensorboard -v 0
    else
      $PY -m training.train --algo $ALGO --env $ENV --seed $S -n $STEPS $COMMON "$@" \
        --log-dir $RUN
    fi
  fi
  cp $RUN/best_policy.npz $OUT/policies/seed_$S.npz
  cp $RUN/run.json $OUT/policies/seed_$S.run.json
}
dirs() {  # dirs PREFIX SEED...: the finished runs among runs/PREFIX_S0,runs/PREFIX_S1,...
  P=$1; shift; L=""
  for S in "$@"; do [ -f runs/${P}_$S/run.json ] && L="$L${L:+,}runs/${P}_$S"; done
  echo $L
}
GROUPS=${*:-default default-penalty default-wide turn penalty slot slot-default v2 slot-v2 shipped noop finetune finetune-slot shaping}
for G in $GROUPS; do
  ENV=attgym/ConstrainedSlew-v1
  case $G in
  default)
    OUT=docs/results/learning/scratch-default
    for S in 0 1 2; do run runs/scratch_plain_$S $OUT maskable_ppo 1000000 $S --env-kwargs $DEFAULT_OBS; done
    $PY -m training.curves $BASE --out $OUT \
      --group "MaskablePPO from scratch, default observation (v1)=$(dirs scratch_plain 0 1 2)"
    ;;
  default-penalty)
    OUT=docs/results/learning/scratch-default-penalty
    for S in ${SEEDS:-0 1 2}; do
      run runs/scratch_plainpen_$S $OUT maskable_ppo 2000000 $S --env-kwargs $DEFAULT_FEATURES violation:penalty
    done
    $PY -m training.curves $BASE --out $OUT \
      --group "MaskablePPO from scratch, default observation, violation penalty (v1)=$(dirs scratch_plainpen 0 1 2)"
    ;;
  default-wide)
    OUT=docs/results/learning/scratch-default-wide
    for S in ${SEEDS:-0 1 2}; do
      run runs/scratch_plainwide_$S $OUT maskable_ppo 1000000 $S --env-kwargs $DEFAULT_FEATURES \
        violation:penalty --hyperparams "$WIDE_NET"
    done
    $PY -m training.curves $BASE --out $OUT \
      --group "MaskablePPO from scratch, default observation, violation penalty, networks [256, 256] (v1)=$(dirs scratch_plainwide 0 1 2)"
    ;;
  turn)
    OUT=docs/results/learning/scratch-turn
    for S in 0 1 2; do
      run runs/scratch_turn_$S $OUT maskable_ppo 1000000 $S --hyperparams "$SHAPING" --env-kwargs $TURN_OBS
    done
    $PY -m training.curves $BASE --out $OUT \
      --group "MaskablePPO from scratch, turn features, with ProgressShaping (v1)=$(dirs scratch_turn 0 1 2)"
    ;;
  slot)
    OUT=docs/results/learning/scratch-slot
    for S in ${SEEDS:-0 1 2}; do
      run runs/scratch_slot_$S $OUT maskable_ppo 1000000 $S --hyperparams policy:SlotPolicy \
        "$SLOT_NET" --env-kwargs violation:penalty
    done
    $PY -m training.curves $BASE --out $OUT \
      --group "MaskablePPO from scratch, SlotPolicy, shipped observation, violation penalty (v1)=$(dirs scratch_slot 0 1 2)"
    ;;
  slot-default)
    OUT=docs/results/learning/scratch-slot-default
    for S in ${SEEDS:-0 1 2}; do
      run runs/scratch_slotdef_$S $OUT maskable_ppo 1000000 $S --hyperparams policy:SlotPolicy \
        "$SLOT_NET" --env-kwargs $DEFAULT_FEATURES violation:penalty
    done
    $PY -m training.curves $BASE --out $OUT \
      --group "MaskablePPO from scratch, SlotPolicy, default observation, violation penalty (v1)=$(dirs scratch_slotdef 0 1 2)"
    ;;
  v2)
    ENV=attgym/ConstrainedSlew-v2
    OUT=docs/results/learning/scratch-v2
    for S in ${SEEDS:-0 1 2}; do run runs/scratch_v2_$S $OUT maskable_ppo 1000000 $S; done
    $PY -m training.curves $BASE --out $OUT \
      --group "MaskablePPO from scratch, prior-logit actor, default observation (v2)=$(dirs scratch_v2 0 1 2)"
    ;;
  slot-v2)
    ENV=attgym/ConstrainedSlew-v2
    OUT=docs/results/learning/scratch-slot-v2
    for S in ${SEEDS:-0 1 2}; do
      run runs/scratch_slotv2_$S $OUT maskable_ppo 1000000 $S --hyperparams policy:SlotPolicy "$SLOT_NET"
    done
    $PY -m training.curves $BASE --out $OUT \
      --group "MaskablePPO from scratch, SlotPolicy, default observation (v2)=$(dirs scratch_slotv2 0 1 2)"
    ;;
  shipped)
    OUT=docs/results/learning/scratch-shipped
    for S in ${SEEDS:-0 1 2}; do
      run runs/scratch_shipped_$S $OUT maskable_ppo 2000000 $S --env-kwargs violation:fail
    done
    $PY -m training.curves $BASE --out $OUT \
      --group "MaskablePPO from scratch, shipped observation, violation fail (v1)=$(dirs scratch_shipped 0 1 2)"
    ;;
  penalty)
    OUT=docs/results/learning/scratch-shipped-penalty
    for S in ${SEEDS:-0 1 2 3 4}; do
      run runs/scratch_shippen_$S $OUT maskable_ppo 2000000 $S --env-kwargs violation:penalty
    done
    $PY -m training.curves $BASE --out $OUT \
      --group "MaskablePPO from scratch, shipped observation, violation penalty (v1)=$(dirs scratch_shippen 0 1 2 3 4)"
    ;;
  noop)
    OUT=docs/results/learning/noop-ppo
    for S in 0 1 2; do run runs/noop_ppo_$S $OUT ppo 1000000 $S; done
    $PY -m training.curves $BASE --out $OUT \
      --group "PPO from scratch, no-op variant (v1)=$(dirs noop_ppo 0 1 2)"
    OUT=docs/results/learning/noop-dqn
    for S in 0 1 2; do run runs/noop_dqn_$S $OUT dqn 1000000 $S; done
    $PY -m training.curves $BASE --out $OUT \
      --group "DQN from scratch, no-op variant (v1)=$(dirs noop_dqn 0 1 2)"
    ;;
  finetune)
    OUT=docs/results/learning/finetune-clone
    REF=runs/ref_v1  # the shipped policy's pretraining run
    [ -f $REF/pretrained.zip ] || $PY -m training.pretrain --env $ENV --expert rollout-feasible \
      --env-kwargs violation:fail --log-dir $REF --workers 2 --no-progress
    for S in ${SEEDS:-0 1 2}; do
      run runs/ft_clone_$S $OUT maskable_ppo 2000000 $S --init-from $REF/pretrained.zip \
        --env-kwargs violation:penalty
      mkdir -p runs/ft_clone_$S/eval/policies
      cp $REF/pretrained_policy.npz runs/ft_clone_$S/eval/policies/policy_000000000.npz
    done
    $PY -m training.curves $BASE --out $OUT \
      --group "MaskablePPO from the shipped clone, violation penalty (v1)=$(dirs ft_clone 0 1 2)"
    ;;
  finetune-slot)
    OUT=docs/results/learning/finetune-slot
    BC=runs/slot_bc_v1  # behaviour cloning of best-known into the slot group's network
    [ -f $BC/pretrained.zip ] || $PY -m training.pretrain --env $ENV --expert best-known \
      --hyperparams policy:SlotPolicy "$SLOT_NET" --log-dir $BC --workers 2 --no-progress
    for S in ${SEEDS:-0 1 2}; do
      run runs/ft_slot_$S $OUT maskable_ppo 2000000 $S --init-from $BC/pretrained.zip \
        --hyperparams policy:SlotPolicy "$SLOT_NET" --env-kwargs violation:penalty
      mkdir -p runs/ft_slot_$S/eval/policies
      cp $BC/pretrained_policy.npz runs/ft_slot_$S/eval/policies/policy_000000000.npz
    done
    $PY -m training.curves $BASE --out $OUT \
      --group "MaskablePPO from a SlotPolicy clone of best-known, violation penalty (v1)=$(dirs ft_slot 0 1 2)"
    ;;
  shaping)
    OUT=docs/results/learning/ablation-shaping
    for S in 0 1 2; do
      run runs/scratch_shaped_$S $OUT maskable_ppo 1000000 $S --hyperparams "$SHAPING" --env-kwargs $DEFAULT_OBS
    done
    $PY -m training.curves --baseline greedy=greedy --out $OUT \
      --group "with ProgressShaping (training-time wrapper)=$(dirs scratch_shaped 0 1 2)" \
      --group "the registered environment's reward=$(dirs scratch_plain 0 1 2)"
    ;;
  imitation)
    SLOT=training/hyperparams/maskable_ppo_slot.yml
    E40="-n 40000 --eval-freq 10000 --eval-suite val --eval-episodes 50 --no-progress --no-tensorboard -v 0"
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
        --seed $S --init-from $BC/pretrained.zip $E40 --log-dir $FT
      mkdir -p $FT/eval/policies
      cp $BC/pretrained_policy.npz $FT/eval/policies/policy_000000000.npz  # step 0: the clone
    done
    for S in 0 1 2; do
      [ -f runs/abl_mppo_$S/run.json ] || $PY -m training.train --algo maskable_ppo --env $ENV \
        --seed $S $E40 --hyperparams "$SHAPING" --env-kwargs $DEFAULT_OBS --log-dir runs/abl_mppo_$S
      [ -f runs/abl_ppo_$S/run.json ] || $PY -m training.train --algo ppo --env $ENV --seed $S \
        $E40 --log-dir runs/abl_ppo_$S
      [ -f runs/abl_dqn_$S/run.json ] || $PY -m training.train --algo dqn --env $ENV --seed $S \
        $E40 --log-dir runs/abl_dqn_$S
    done
    for S in 0 1 2; do  # resumes a run cut short; a finished one is read back
      $PY -m training.dagger --conf-file $SLOT --env-kwargs suite_size:6000 --seed $S \
        --rounds 6 --first 1500 --per-round 750 --log-dir runs/dagger_$S
    done
    $PY -m training.curves \
      --group "SlotPolicy, BC of best-known + MaskablePPO (v1, shipped observation)=$(dirs slot_ft 0 1 2 3 4)" \
      --group "MaskablePPO, MLP, default observation=$(dirs abl_mppo 0 1 2)" \
      --group "PPO, MLP, no-op variant=$(dirs abl_ppo 0 1 2)" \
      --group "DQN, MLP, no-op variant=$(dirs abl_dqn 0 1 2)" \
      --group "SlotPolicy, DAgger of the receding-beam expert (v1, shipped observation)=$(dirs dagger 0 1 2)" \
      --baseline "shipped policy=reference" --baseline "rollout-feasible=rollout-feasible" \
      --out docs/results/learning
    ;;
  *) echo "unknown group $G (default, default-penalty, turn, penalty, slot, slot-default, shipped, noop, finetune, finetune-slot, shaping, imitation)" >&2; exit 2 ;;
  esac
done
