#!/usr/bin/env bash
# One change at a time from the paper's scenario toward the authors' (docs/results.md, "Where
# the paper was made"): random and auction, 100 held-out layouts, evaluation seed 0, lambda
# 0.5, for the paper setting, each of the seven changes alone, and the authors' scenario.
# Writes docs/benchmark-data/scenarios/one_change.csv. From the repository root:
#   bash experiments/one_change.sh
set -euo pipefail
usage="usage: bash experiments/one_change.sh"
if [[ ${1:-} == -h || ${1:-} == --help ]]; then echo "$usage"; exit 0; fi
if (($#)); then echo "$usage" >&2; exit 2; fi
cd "$(dirname "${BASH_SOURCE[0]}")/.."
out=docs/benchmark-data/scenarios
export OMP_NUM_THREADS=1
source experiments/scenario_changes.sh
order=(paper geometry los collisions no-wind observed-sensors-3 instant-uplink energy-weighting)
echo "change,policy,$metric_columns" > "$out/one_change.csv"
for change in "${order[@]}" authors-code; do
    for policy in random auction; do
        if [[ $change == authors-code ]]; then
            flags=(--config authors-code)
        else
            read -r -a flags <<<"--config paper ${changes[$change]}"
        fi
        sb3-uav evaluate "${flags[@]}" --policy "$policy" --episodes 100 --seed 0 --json \
            --no-progress --no-bound | summary_row "$change" "$policy" >> "$out/one_change.csv"
    done
done
cat "$out/one_change.csv"
