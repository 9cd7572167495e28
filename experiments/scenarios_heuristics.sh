#!/usr/bin/env bash
# The heuristics in the paper's and the authors' scenario (docs/environment.md, "Two
# scenarios"): one `sb3-uav evaluate --json` per scenario and policy, 100 held-out layouts,
# evaluation seed 0, one process at a time on one thread; then scenarios.csv from the JSON.
# Writes them into docs/benchmark-data/scenarios/. From the repository root:
#   bash experiments/scenarios_heuristics.sh
set -euo pipefail
usage="usage: bash experiments/scenarios_heuristics.sh"
if [[ ${1:-} == -h || ${1:-} == --help ]]; then echo "$usage"; exit 0; fi
if (($#)); then echo "$usage" >&2; exit 2; fi
cd "$(dirname "${BASH_SOURCE[0]}")/.."
out=docs/benchmark-data/scenarios
export OMP_NUM_THREADS=1
for scenario in paper authors-code; do
  for policy in random greedy auction planner; do
    sb3-uav evaluate --config "$scenario" --policy "$policy" --episodes 100 --seed 0 \
      --json --no-progress > "$out/$scenario-$policy.json"
  done
done
python - "$out" <<'PY'
import csv, json, sys
from pathlib import Path

out = Path(sys.argv[1])
metrics = ("mean_aoi", "mean_energy", "collisions", "episode_return", "served")
with open(out / "scenarios.csv", "w", newline="", encoding="utf-8") as file:
    writer = csv.writer(file)
    writer.writerow(["scenario", "policy", *(f"{m}{s}" for m in metrics for s in ("", "_ci95"))])
    for scenario in ("paper", "authors-code"):
        for policy in ("random", "greedy", "auction", "planner"):
            data = json.loads((out / f"{scenario}-{policy}.json").read_text(encoding="utf-8"))
            summary = data["summary"]
            writer.writerow(
                [scenario, policy]
                + [f"{summary[m][s]:.6g}" for m in metrics for s in ("mean", "ci95")]
            )
PY
