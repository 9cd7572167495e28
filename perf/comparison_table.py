"""Markdown table of trained models and heuristics on the same held-out layouts.

Reads the JSON that ``sb3-uav evaluate --model M.zip --json`` printed for each learner
(``<folder>/<algo>.eval.json``), evaluates random, greedy and auction on the same layouts
(same scenario, episodes and seed, through the same evaluation path) and prints one row per
method: mean AoI, mean normalised energy, collisions and return with 95% CI half-widths.

Run: ``python perf/comparison_table.py /tmp/cmp`` (see docs/results.md for the
commands that produce the folder).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from sb3_uav.envs import UAVAoIConfig

from sb3_uav.evaluation import evaluate_on_heldout
from sb3_uav.heuristics import HEURISTICS, make_heuristic

LEARNER_ORDER = ["cadtc", "cadtc-nosc", "ddpg", "td3", "maddpg", "matd3"]
COLUMNS = [("mean_aoi", "mean AoI (slots)"), ("mean_energy", "energy (C/C_max)"),
           ("collisions", "collisions / episode"), ("episode_return", "return")]  # fmt: skip


def row(name: str, summary: dict[str, dict[str, float]]) -> str:
    cells = [f"{summary[key]['mean']:.3f} ± {summary[key]['ci95']:.3f}" for key, _ in COLUMNS]
    return f"| {name} | " + " | ".join(cells) + " |"


def main(folder: str) -> None:
    results = {}
    for algo in LEARNER_ORDER:
        path = Path(folder) / f"{algo}.eval.json"
        if path.exists():
            results[algo] = json.loads(path.read_text())
    if not results:
        raise SystemExit(f"no <algo>.eval.json in {folder}")
    reference = next(iter(results.values()))
    config = UAVAoIConfig.from_dict(reference["config"])
    episodes, seed = reference["n_episodes"], reference["seed"]
    for algo, result in results.items():
        if result["config"] != reference["config"] or result["seed"] != seed:
            raise SystemExit(f"{algo} was evaluated on other layouts than the others")
    print(f"{episodes} held-out layouts (evaluation seed {seed}), aoi_weight {config.aoi_weight}")
    print()
    print("| method | " + " | ".join(label for _, label in COLUMNS) + " |")
    print("|---" * (len(COLUMNS) + 1) + "|")
    for algo, result in results.items():
        print(row(algo, result["summary"]))
    for name in sorted(HEURISTICS):
        policy = make_heuristic(name, config, seed=seed)
        summary = evaluate_on_heldout(policy, config, n_episodes=episodes, seed=seed).summary()
        print(row(name, summary))


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else ".")
