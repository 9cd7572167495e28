#!/usr/bin/env bash
# One change at a time for a learner (docs/results.md, "One change at a time"): the tuned DDPG
# at the study's budget (2,000 episodes = 50,000 env steps of 32 copies, ddpg-tuned-2k.yaml),
# training seed 0, lambda 0.5, difference reward, in the paper setting and in each scenario
# change that moves a heuristic most (one_change.sh), evaluated on the same 100 test layouts
# (evaluation seed 0) as one_change.csv's random and auction. A probe: one seed at a short
# budget. Rerunning skips a trained run. From the repository root (OUT: the models' folder):
#   bash docs/benchmark-data/scenarios/one_change_learners.sh
set -euo pipefail
here=docs/benchmark-data/scenarios
out=${OUT:-runs/one-change}
mkdir -p "$out"
export OMP_NUM_THREADS=1
declare -A changes=(
    [paper]=""
    [geometry]="--set area_size_m=100 --set altitude_m=50 --set comm_radius_m=10"
    [observed-sensors-3]="--set observed_sensors=3"
    [instant-uplink]="--set uplink=instant"
    [energy-weighting]="--set energy_normalisation=min-max --set energy_weight=10 --set energy_over_uavs=mean"
)
order=(${CHANGES:-paper geometry observed-sensors-3 instant-uplink energy-weighting})
csv="$here/one_change_learners.csv"
[[ -f $csv ]] || echo "change,policy,mean_aoi,mean_aoi_ci95,mean_energy,collisions,episode_return,episode_return_ci95" >"$csv"
for change in "${order[@]}"; do
    read -r -a flags <<<"--config paper ${changes[$change]}"
    target="$out/ddpg_${change}_seed0"
    if [[ ! -f $target.zip ]]; then
        resume=()
        [[ -f $target.yaml ]] && resume=(--resume)
        sb3-uav train --algo ddpg "${flags[@]}" --aoi-weight 0.5 --set reward_mode=difference \
            --n-envs 32 --seed 0 --env-steps 50000 --hyperparams "$here/ddpg-tuned-2k.yaml" \
            --eval-freq 0 --checkpoint-freq 25000 --no-progress --quiet --out "$target" \
            "${resume[@]}" >>"$target.log" 2>&1
    fi
    grep -q "^$change,ddpg-tuned-2k," "$csv" && continue
    sb3-uav evaluate --model "$target.zip" --episodes 100 --seed 0 --json --no-progress \
        --no-bound | python -c "
import json, sys
s = json.load(sys.stdin)['summary']
print(','.join(['$change', 'ddpg-tuned-2k'] + [f'{s[m][k]:.4f}' for m, k in (('mean_aoi', 'mean'),
      ('mean_aoi', 'ci95'), ('mean_energy', 'mean'), ('collisions', 'mean'),
      ('episode_return', 'mean'), ('episode_return', 'ci95'))]))" >>"$csv"
done
cat "$csv"
