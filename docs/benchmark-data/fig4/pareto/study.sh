#!/usr/bin/env bash
# The Pareto study of Fig. 4 (docs/results.md, "The Pareto study's points"): the tuned DDPG's
# recipe at its study's budget (2,000 episodes, ddpg-tuned-2k.yaml, every hyperparameter fixed),
# so the study searches lambda only and ranks each trial by (mean AoI, mean energy) on 50
# validation layouts (evaluation seed 1), both minimised: multi-objective TPE, 16 trials, two
# worker processes on one JournalStorage file, training seed 0, difference reward. Rerunning
# resumes the study (it counts finished trials). From the repository root:
#   bash docs/benchmark-data/fig4/pareto/study.sh
# Then the front's models on the 100 test layouts: python docs/benchmark-data/fig4/pareto/points.py
set -euo pipefail
out=${OUT:-runs/pareto}
mkdir -p "$out"
storage="journal:///$(cd "$out" && pwd)/studies.log"
export OMP_NUM_THREADS=1
common=(--algo ddpg --objective pareto --study-name ddpg-pareto --storage "$storage"
    --log-dir "$out" --n-trials "${TRIALS:-16}" --env-steps 50000 --n-envs 32
    --set reward_mode=difference --hyperparams docs/benchmark-data/scenarios/ddpg-tuned-2k.yaml
    --eval-freq 0 --eval-episodes 50 --eval-seed 1 --sampler tpe --torch-threads 1 --no-plots)
for worker in ${WORKERS:-0 1}; do
    sb3-uav tune "${common[@]}" --sampler-seed "$worker" >>"$out/worker$worker.log" 2>&1 &
    sleep 20
done
wait
