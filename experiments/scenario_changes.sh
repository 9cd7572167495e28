# The scenario changes from the paper's setting toward the authors' code, one group of settings
# each, as `sb3-uav --set` flags, and the CSV row both one-change scripts write per evaluation
# (sourced by experiments/one_change.sh and experiments/one_change_learners.sh).
# usage: source experiments/scenario_changes.sh   (from a bash script; it runs nothing)
if [[ ${BASH_SOURCE[0]} == "$0" ]]; then
    echo "usage: source experiments/scenario_changes.sh (it defines changes, metric_columns and summary_row)" >&2
    exit 2
fi
# shellcheck disable=SC2034  # read by the scripts that source this file
declare -A changes=(
    [paper]=""
    [geometry]="--set area_size_m=100 --set altitude_m=50 --set comm_radius_m=10"
    [los]="--set los_a=5 --set los_b=0.35"
    [collisions]="--set collision_distance_m=6 --set collision_penalty=0.5"
    [no-wind]="--set wind_std_mps=0"
    [observed-sensors-3]="--set observed_sensors=3"
    [instant-uplink]="--set uplink=instant"
    [energy-weighting]="--set energy_normalisation=min-max --set energy_weight=10 --set energy_over_uavs=mean"
)

metric_columns="mean_aoi,mean_aoi_ci95,mean_energy,collisions,episode_return,episode_return_ci95"

# One CSV row: the arguments as its first cells, then metric_columns from the JSON summary of
# `sb3-uav evaluate --json` read on stdin.
summary_row() {
    python -c "
import json, sys
s = json.load(sys.stdin)['summary']
print(','.join(sys.argv[1:] + [f'{s[m][k]:.4f}' for m, k in (
    ('mean_aoi', 'mean'), ('mean_aoi', 'ci95'), ('mean_energy', 'mean'), ('collisions', 'mean'),
    ('episode_return', 'mean'), ('episode_return', 'ci95'))]))" "$@"
}
