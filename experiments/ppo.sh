#!/usr/bin/env bash
# IPPO and MAPPO (docs/results.md, "IPPO and MAPPO"), from the repository root. Stages:
#   study   a short Optuna study per learner: TRIALS (default 12) trials of 2,000 episodes
#           (50,000 env steps of 32 copies), lambda 0.5, difference reward, TPE with median pruning on 50 validation
#           layouts (evaluation seed 1), the defaults enqueued as trial 0; one worker each,
#           both learners at once;
#   train   the defaults and the study's best trial at 12,000 episodes (300,000 env steps),
#           seeds 0-2, the model chosen on validation layouts every 25,000 env steps; one run
#           at a time (NAMES and SEEDS pick which).
#   bash experiments/ppo.sh                 # both stages, resumable
#   STAGES=train ALGOS=ippo NAMES=tuned SEEDS=0 bash experiments/ppo.sh
# OUT (default runs/ppo), TRIALS, STUDY, ALGOS, NAMES and SEEDS pick the output and a part.
set -euo pipefail
usage="usage: [STAGES=\"study train\"] [ALGOS=\"ippo mappo\"] [OUT=runs/ppo] bash experiments/ppo.sh"
if [[ ${1:-} == -h || ${1:-} == --help ]]; then echo "$usage"; exit 0; fi
if (($#)); then echo "$usage" >&2; exit 2; fi
cd "$(dirname "${BASH_SOURCE[0]}")/.."
out=${OUT:-runs/ppo}
here=docs/benchmark-data/ppo  # defaults.yaml, the enqueued trial 0
mkdir -p "$out"
storage="journal:///$(cd "$out" && pwd)/studies.log"
export OMP_NUM_THREADS=1
algos=${ALGOS:-ippo mappo}
# The studies' name: "tuned" searched the space without minibatches and log_std_init (its 30
# trials are in docs/benchmark-data/ppo/), "tuned2" the shipped space with them.
study_name=${STUDY:-tuned2}
common=(--aoi-weight 0.5 --set reward_mode=difference --n-envs 32)

study() {
    for algo in $algos; do
        sb3-uav tune --algo "$algo" --study-name "$algo-$study_name" --storage "$storage" \
            --log-dir "$out" --n-trials "${TRIALS:-12}" --env-steps 50000 "${common[@]}" \
            --eval-freq 6250 --eval-episodes 50 --eval-seed 1 --sampler tpe --pruner median \
            --pruner-startup-trials 4 --pruner-warmup-steps 12500 --torch-threads 1 \
            --sampler-seed 0 --enqueue "$here/defaults.yaml" --export "$out/$algo-best.yaml" \
            >>"$out/$algo-study.log" 2>&1 &
    done
    wait
}

train_one() {
    local algo=$1 name=$2 hyperparams=$3 seed=$4 target
    target="$out/${algo}_${name}_seed$seed"
    [[ -f "$target.zip" ]] && return 0
    local resume=()
    [[ -f "$target.yaml" ]] && resume=(--resume)
    sb3-uav train --algo "$algo" "${common[@]}" --seed "$seed" --env-steps 300000 \
        ${hyperparams:+--hyperparams "$hyperparams"} --eval-seed 1 --eval-episodes 50 \
        --eval-freq 25000 --checkpoint-freq 50000 --no-progress --quiet --out "$target" \
        "${resume[@]}" >>"$target.log" 2>&1
}

train() {
    for algo in $algos; do
        for seed in ${SEEDS:-0 1 2}; do
            for name in ${NAMES:-defaults tuned}; do
                case "$name" in
                    defaults) train_one "$algo" defaults "" "$seed" ;;
                    tuned) train_one "$algo" tuned "$out/$algo-best.yaml" "$seed" ;;
                    *) echo "unknown run name $name" >&2; exit 2 ;;
                esac
            done
        done
    done
}

for stage in ${STAGES:-study train}; do
    case "$stage" in
        study) study ;;
        train) train ;;
        *) echo "unknown stage $stage" >&2; exit 2 ;;
    esac
done
