"""Tuned against default hyperparameters on the same held-out layouts, paired; the ranking of
the short budget against the full one.

Every model and every reference heuristic (``--heuristics``, default auction, run in the
``--config`` scenario, default paper) is evaluated with ``evaluate_on_heldout`` on the test
layouts (evaluation seed 0, 100 layouts: those of docs/results.md) and on the validation layouts
the studies tuned on (seed 1). A set's per-layout value is the mean over its seeds; a paired
difference is taken layout by layout, with the half-width of its 95%
Student-t CI. Writes ``OUT/models.csv`` (one row per model and layout set), ``OUT/paired.csv``
and prints a Markdown table.

    M=docs/benchmark-data/models R=runs/tuning/retrain
    python docs/benchmark-data/tuning/compare.py --out docs/benchmark-data/tuning \\
      --set cadtc-defaults=$M/cadtc_lam0.5_seed0.zip,...seed1.zip,...seed2.zip \\
      --set cadtc-tuned=$R/cadtc_trial33_seed0.zip,...seed1.zip,...seed2.zip \\
      --set cadtc-tuned-best=$R/cadtc_trial33_seed0_best.zip,...seed1_best.zip,...seed2_best.zip \\
      --set ddpg-defaults=$M/ddpg_lam0.5_seed0.zip,...seed1.zip,...seed2.zip \\
      --set ddpg-tuned=$R/ddpg_trial35_seed0.zip,...seed1.zip,...seed2.zip \\
      --set ddpg-tuned-best=$R/ddpg_trial35_seed0_best.zip,...seed1_best.zip,...seed2_best.zip \\
      --pair cadtc-tuned:cadtc-defaults --pair cadtc-tuned-best:cadtc-tuned \\
      --pair cadtc-tuned:auction --pair cadtc-tuned-best:cadtc-defaults \\
      --pair ddpg-tuned:ddpg-defaults --pair ddpg-tuned-best:ddpg-tuned \\
      --pair ddpg-tuned-best:ddpg-defaults --pair ddpg-tuned:auction \\
      --pair cadtc-tuned:ddpg-tuned --pair cadtc-tuned-best:ddpg-tuned-best \\
      --pair cadtc-tuned-best:auction

(each ``...seedN`` spelled out in full, the same folder and name; ``--rank NAME=S1,S2,...``
adds the rank correlation of a set of one-seed models against their short-budget scores.)
"""

from __future__ import annotations

import argparse
import functools
import math
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from sb3_uav.evaluation import METRIC_DECIMALS, confidence_half_width, evaluate_on_heldout
from sb3_uav.files import write_csv
from sb3_uav.heuristics import HEURISTICS, make_heuristic
from sb3_uav.model_files import load_model
from sb3_uav.scenarios import load_scenario

LAYOUT_SETS = {"test": 0, "validation": 1}
"""Evaluation seed of each layout set (``--layouts`` adds others, e.g. ``fresh=2``: layouts
that no result and no model choice has used)."""

METRICS = ("episode_return", "mean_aoi", "mean_energy")


@functools.cache
def evaluate(path: str, seed: int, episodes: int, scenario: str) -> dict[str, np.ndarray]:
    """Per-layout metrics of a model file, or of a heuristic by name in ``scenario``, on
    evaluation seed ``seed``."""
    if path in HEURISTICS:
        config = load_scenario(scenario)
        policy: Any = make_heuristic(path, config, seed=0)
    else:
        policy, _, config = load_model(path)
    result = evaluate_on_heldout(policy, config, n_episodes=episodes, seed=seed)
    return {metric: np.asarray(getattr(result, metric), dtype=float) for metric in METRICS}


def mean_ci(values: np.ndarray) -> tuple[float, float]:
    return float(np.mean(values)), confidence_half_width(values)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--set", action="append", default=[], metavar="NAME=M1,M2,...")
    parser.add_argument("--pair", action="append", default=[], metavar="A:B")
    parser.add_argument(
        "--rank",
        action="append",
        default=[],
        metavar="NAME=SHORT1,SHORT2,...",
        help="a set of one-seed models and their short-budget validation scores, in order",
    )
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument(
        "--config", default="paper", help="scenario of the heuristics (default: paper)"
    )
    parser.add_argument(
        "--heuristics", nargs="*", default=["auction"], help="references (default: auction)"
    )
    parser.add_argument(
        "--layouts",
        nargs="*",
        default=[],
        metavar="NAME=SEED",
        help="more layout sets by evaluation seed, e.g. fresh=2 (test=0 and validation=1 always)",
    )
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    for item in args.layouts:
        name, _, seed = item.partition("=")
        if not name or not seed.isdigit():
            parser.error(f"--layouts takes NAME=SEED (a whole number), got {item!r}")
        LAYOUT_SETS[name] = int(seed)
    sets = {name: [name] for name in args.heuristics}
    for item in args.set:
        name, _, paths = item.partition("=")
        sets[name] = [p for p in paths.split(",") if p]
    per_layout: dict[tuple[str, str], dict[str, np.ndarray]] = {}
    rows = []
    for name, paths in sets.items():
        for layouts, seed in LAYOUT_SETS.items():
            results = [evaluate(path, seed, args.episodes, args.config) for path in paths]
            per_layout[name, layouts] = {
                metric: np.mean([r[metric] for r in results], axis=0) for metric in METRICS
            }
            for path, result in zip(paths, results, strict=True):
                row = {"set": name, "model": path, "layouts": layouts, "eval_seed": seed}
                for metric in METRICS:
                    row[metric], row[f"{metric}_ci95"] = mean_ci(result[metric])
                rows.append(row)
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(args.out / "models.csv", rows)
    print("| set | layouts | seeds | return | mean AoI | energy |")
    print("|---|---|---|---|---|---|")
    for (name, layouts), values in per_layout.items():
        cells = []
        for metric in METRICS:
            mean, ci = mean_ci(values[metric])
            digits = METRIC_DECIMALS[metric]
            cells.append(f"{mean:.{digits}f} ± {ci:.{digits}f}")
        print(f"| {name} | {layouts} | {len(sets[name])} | " + " | ".join(cells) + " |")
    paired = []
    for pair in args.pair:
        first, _, second = pair.partition(":")
        for layouts in LAYOUT_SETS:
            row = {"a": first, "b": second, "layouts": layouts}
            for metric in METRICS:
                difference = (
                    per_layout[first, layouts][metric] - per_layout[second, layouts][metric]
                )
                row[f"{metric}_diff"], row[f"{metric}_diff_ci95"] = mean_ci(difference)
            paired.append(row)
            print(
                f"paired {first} - {second} ({layouts}): return "
                f"{row['episode_return_diff']:+.1f} ± {row['episode_return_diff_ci95']:.1f}, "
                f"mean AoI {row['mean_aoi_diff']:+.3f} ± {row['mean_aoi_diff_ci95']:.3f}"
            )
    if paired:
        write_csv(args.out / "paired.csv", paired)
    for item in args.rank:
        name, _, scores = item.partition("=")
        short = [float(s) for s in scores.split(",")]
        full = [
            float(
                np.mean(
                    evaluate(path, LAYOUT_SETS["validation"], args.episodes, args.config)[
                        "episode_return"
                    ]
                )
            )
            for path in sets[name]
        ]
        rho, p_value = stats.spearmanr(short, full)
        print(
            f"rank correlation {name}: Spearman {rho:.2f} (p = {p_value:.2f}, n = {len(full)}); "
            f"short {short}, full {[round(v, 1) for v in full]}"
        )
        if math.isnan(rho):
            print("  (undefined: a constant ranking)")


if __name__ == "__main__":
    main()
