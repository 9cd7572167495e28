#!/usr/bin/env bash
# The learners in the authors' scenario (docs/results.md, "Where the paper was made"): tuned
# CADTC and DDPG (`--hyperparams tuned`, the paper setting's studies) trained from scratch in
# sb3_uav/scenarios/authors-code.yaml with the recipe of the paper setting's tuned rows:
# 12,000 episodes (300,000 env steps of 32 copies), lambda 0.5, difference reward, the model
# chosen on 50 validation layouts (evaluation seed 1) every 25,000 env steps. Seeds 0-2 of
# both learners at once. Rerunning it resumes: a trained run is skipped, an interrupted one
# continues from its newest checkpoint. From the repository root:
#   bash docs/benchmark-data/scenarios/learners.sh
#   ALGOS=ddpg SEEDS="0 1" OUT=runs/scenarios bash docs/benchmark-data/scenarios/learners.sh
set -euo pipefail
out=${OUT:-runs/scenarios}/authors-code
mkdir -p "$out"
export OMP_NUM_THREADS=1
for algo in ${ALGOS:-cadtc ddpg}; do
    for seed in ${SEEDS:-0 1 2}; do
        target="$out/${algo}_seed$seed"
        [[ -f "$target.zip" ]] && continue
        resume=()
        [[ -f "$target.yaml" ]] && resume=(--resume)
        sb3-uav train --algo "$algo" --config authors-code --aoi-weight 0.5 \
            --set reward_mode=difference --n-envs 32 --seed "$seed" --env-steps 300000 \
            --hyperparams tuned --eval-seed 1 --eval-episodes 50 --eval-freq 25000 \
            --checkpoint-freq 50000 --no-progress --quiet --out "$target" "${resume[@]}" \
            >>"$target.log" 2>&1 &
    done
done
wait
