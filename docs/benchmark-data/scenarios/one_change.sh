#!/usr/bin/env bash
# One change at a time from the paper's scenario toward the authors' (docs/results.md, "Where
# the paper was made"): random and auction, 100 held-out layouts, evaluation seed 0, lambda
# 0.5, for the paper setting, each of the seven changes alone, and the authors' scenario.
# Writes one_change.csv. From the repository root: bash docs/benchmark-data/scenarios/one_change.sh
set -euo pipefail
out=docs/benchmark-data/scenarios
export OMP_NUM_THREADS=1
source "$(dirname "${BASH_SOURCE[0]}")/changes.sh"
order=(paper geometry los collisions no-wind observed-sensors-3 instant-uplink energy-weighting)
echo "change,policy,mean_aoi,mean_aoi_ci95,mean_energy,collisions,episode_return,episode_return_ci95" \
    > "$out/one_change.csv"
for change in "${order[@]}" authors-code; do
    for policy in random auction; do
        if [[ $change == authors-code ]]; then
            flags=(--config authors-code)
        else
            read -r -a flags <<<"--config paper ${changes[$change]}"
        fi
        sb3-uav evaluate "${flags[@]}" --policy "$policy" --episodes 100 --seed 0 --json \
            --no-progress --no-bound | python -c "
import json, sys
s = json.load(sys.stdin)['summary']
print(','.join(['$change', '$policy'] + [f'{s[m][k]:.4f}' for m, k in (('mean_aoi', 'mean'),
      ('mean_aoi', 'ci95'), ('mean_energy', 'mean'), ('collisions', 'mean'),
      ('episode_return', 'mean'), ('episode_return', 'ci95'))]))" >> "$out/one_change.csv"
    done
done
cat "$out/one_change.csv"
