#!/usr/bin/env bash
# The state-critic lever of docs/results.md ("Levers without a teacher"), from the repository
# root: tuned CADTC with critic_observation: state at 12,000 episodes (300,000 env steps of 32
# copies), seeds 0-2, three at a time, in the training regime of the tuned retrains
# (docs/benchmark-data/tuning/run_studies.sh): lambda 0.5, difference reward, the model chosen
# on 50 validation layouts (evaluation seed 1) every 25,000 env steps. Rerunning it resumes:
# a trained seed is skipped, an interrupted one continues from its newest checkpoint.
#   bash docs/benchmark-data/state-critic/run.sh
#   SEEDS="0" OUT=runs/state-critic bash docs/benchmark-data/state-critic/run.sh
set -euo pipefail
out=${OUT:-runs/state-critic}
here=docs/benchmark-data/state-critic
mkdir -p "$out"
export OMP_NUM_THREADS=1
for seed in ${SEEDS:-0 1 2}; do
    target="$out/cadtc_state_seed$seed"
    [[ -f "$target.zip" ]] && continue
    resume=()
    [[ -f "$target.yaml" ]] && resume=(--resume)
    sb3-uav train --algo cadtc --aoi-weight 0.5 --set reward_mode=difference --n-envs 32 \
        --seed "$seed" --env-steps 300000 --hyperparams "$here/cadtc-state.yaml" \
        --eval-seed 1 --eval-episodes 50 --eval-freq 25000 --checkpoint-freq 50000 \
        --no-progress --quiet --out "$target" "${resume[@]}" >>"$target.log" 2>&1 &
done
wait
