#!/usr/bin/env bash
# One change at a time for the learners (docs/results.md, "One change at a time"): the tuned DDPG
# and the tuned CADTC at their studies' budget (2,000 episodes = 50,000 env steps of 32 copies,
# ddpg-tuned-2k.yaml and cadtc-tuned-2k.yaml), lambda 0.5, difference reward, in the paper
# setting and in each scenario change that moves a heuristic most (one_change.sh; CHANGES may
# name any of scenario_changes.sh, e.g. los, collisions, no-wind), evaluated on the same 100 test layouts
# (evaluation seed 0) as one_change.csv's random and auction.
# Rerunning skips a trained run and a row the CSV holds; a run stopped half-way resumes from its
# checkpoint. From the repository root (OUT: the models' folder; LEARNERS, SEEDS and CHANGES
# pick a part, e.g. for two workers):
#   bash experiments/one_change_learners.sh
#   LEARNERS=cadtc SEEDS="1 2" CHANGES=geometry bash experiments/one_change_learners.sh
# Writes docs/benchmark-data/scenarios/one_change_learners.csv. Then the table:
#   python experiments/one_change_table.py
set -euo pipefail
usage="usage: [LEARNERS=\"ddpg cadtc\"] [SEEDS=\"0 1 2\"] [CHANGES=\"paper ...\"] [OUT=runs/one-change] bash experiments/one_change_learners.sh"
if [[ ${1:-} == -h || ${1:-} == --help ]]; then echo "$usage"; exit 0; fi
if (($#)); then echo "$usage" >&2; exit 2; fi
cd "$(dirname "${BASH_SOURCE[0]}")/.."
here=docs/benchmark-data/scenarios  # the recipes <learner>-tuned-2k.yaml and the CSV
out=${OUT:-runs/one-change}
mkdir -p "$out"
export OMP_NUM_THREADS=1
source experiments/scenario_changes.sh
order=(${CHANGES:-paper geometry observed-sensors-3 instant-uplink energy-weighting})
learners=(${LEARNERS:-ddpg cadtc})
seeds=(${SEEDS:-0 1 2})
csv="$here/one_change_learners.csv"
[[ -f $csv ]] || echo "change,policy,seed,$metric_columns" >"$csv"
for learner in "${learners[@]}"; do
    policy="$learner-tuned-2k"
    for seed in "${seeds[@]}"; do
        for change in "${order[@]}"; do
            grep -q "^$change,$policy,$seed," "$csv" && continue
            read -r -a flags <<<"--config paper ${changes[$change]}"
            target="$out/${learner}_${change}_seed$seed"
            if [[ ! -f $target.zip ]]; then
                resume=()
                [[ -f $target.yaml ]] && resume=(--resume)
                sb3-uav train --algo "$learner" "${flags[@]}" --aoi-weight 0.5 \
                    --set reward_mode=difference --n-envs 32 --seed "$seed" --env-steps 50000 \
                    --hyperparams "$here/$policy.yaml" --eval-freq 0 --checkpoint-freq 25000 \
                    --no-progress --quiet --out "$target" "${resume[@]}" >>"$target.log" 2>&1
            fi
            sb3-uav evaluate --model "$target.zip" --episodes 100 --seed 0 --json --no-progress \
                --no-bound | summary_row "$change" "$policy" "$seed" >>"$csv"
        done
    done
done
cat "$csv"
