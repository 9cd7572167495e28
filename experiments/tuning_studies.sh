#!/usr/bin/env bash
# The studies of docs/results.md ("Tuned hyperparameters"), from the repository root:
#   bash experiments/tuning_studies.sh            # every stage, resumable
#   STAGES="cadtc ddpg" bash experiments/tuning_studies.sh
# Stages: cadtc and ddpg (a study each: 40 finished trials of 2,000 episodes, two worker
# processes on one JournalStorage file, TPE, median pruning on 50 validation layouts, seed 1),
# retrain-cadtc and retrain-ddpg (the top TOP_<algo> trials of a study at 12,000 episodes,
# seed 0, and the best at seeds 1 and 2: JOBS at a time, default 2; docs/results.md ran
# TOP_cadtc=1 JOBS=3 beside the ddpg study, then TOP_ddpg=3 JOBS=3, for the CPU time of one
# session), retrain (both). Rerunning a stage resumes it:
# the studies count finished trials, a trained run is skipped, an interrupted one resumes
# from its checkpoint. Outputs in OUT (default runs/tuning); the retraining's commands come from
# experiments/tuning_retrain.py.
set -euo pipefail
usage="usage: [STAGES=\"cadtc ddpg retrain\"] [TOP_cadtc=N] [TOP_ddpg=N] [JOBS=2] [OUT=runs/tuning] bash experiments/tuning_studies.sh"
if [[ ${1:-} == -h || ${1:-} == --help ]]; then echo "$usage"; exit 0; fi
if (($#)); then echo "$usage" >&2; exit 2; fi
cd "$(dirname "${BASH_SOURCE[0]}")/.."
out=${OUT:-runs/tuning}
mkdir -p "$out"
storage="journal:///$(cd "$out" && pwd)/studies.log"
here=docs/benchmark-data/tuning  # the studies' enqueued defaults, <algo>/defaults-2k.yaml
export OMP_NUM_THREADS=1

study() {
    local algo=$1
    local common=(--algo "$algo" --study-name "$algo-tuned" --storage "$storage" --log-dir "$out"
        --n-trials 40 --env-steps 50000 --n-envs 32 --aoi-weight 0.5 --set reward_mode=difference
        --eval-freq 6250 --eval-episodes 50 --eval-seed 1 --sampler tpe --pruner median
        --pruner-startup-trials 5 --pruner-warmup-steps 12500 --torch-threads 1 --no-plots)
    sb3-uav tune "${common[@]}" --sampler-seed 0 --enqueue "$here/$algo/defaults-2k.yaml" \
        >>"$out/$algo-worker0.log" 2>&1 &
    sleep 30
    sb3-uav tune "${common[@]}" --sampler-seed 1 >>"$out/$algo-worker1.log" 2>&1 &
    wait
}

retrain_one() {
    # One line of jobs.txt: skipped when its model exists, resumed when it has a record.
    local line=$1 target
    target=$(sed -E 's/.*--out ([^ ]+).*/\1/' <<<"$line")
    if [[ -f "$target.zip" ]]; then return 0; fi
    if [[ -f "$target.yaml" ]]; then line="$line --resume"; fi
    eval "$line" >>"$target.log" 2>&1
}
export -f retrain_one

retrain() {
    local jobs="$out/jobs-$*.txt" algo top
    : >"$jobs"
    for algo in "$@"; do
        top="TOP_$algo"
        python experiments/tuning_retrain.py --storage "$storage" --study "$algo-tuned" --top "${!top:-5}" \
            --out "$out/retrain" >>"$jobs"
    done
    tr '\n' '\0' <"$jobs" | xargs -0 -P "${JOBS:-2}" -I{} bash -c 'retrain_one "$1"' _ {}
}

for stage in ${STAGES:-cadtc ddpg retrain}; do
    case "$stage" in
        cadtc | ddpg) study "$stage" ;;
        retrain-cadtc | retrain-ddpg) retrain "${stage#retrain-}" ;;
        retrain) retrain cadtc ddpg ;;
        *) echo "unknown stage $stage" >&2; exit 2 ;;
    esac
done
