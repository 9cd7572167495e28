"""DAgger rounds with the planner as the expert, on CADTC's joint observation: the cloned
actor's validation return after each round (docs/results.md, "Planner distillation").

CADTC with the defaults (seed 0), ``imitation`` as the recipe's (384 episodes a round, 3,000
batch-1024 updates a round), teacher the planner, ``dagger_rounds`` 2; after each round's fit
the actor is evaluated on the 100 validation layouts (evaluation seed 1), never on the test
layouts. Writes ``docs/benchmark-data/dagger/rounds.csv`` and prints it (about 900 CPU-s).
From the repository root:

    OMP_NUM_THREADS=1 python experiments/dagger_rounds.py
"""

from __future__ import annotations

import argparse
import csv
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch as th
from sb3_uav.envs import UAVAoIConfig

from sb3_uav import evaluate_on_heldout, make_model
from sb3_uav.imitation import ImitationSpec, pretrain_actor

COLUMNS = ("round", "fit_mse", "episode_return", "episode_return_ci95", "mean_aoi", "mean_energy")
OUT = Path("docs/benchmark-data/dagger/rounds.csv")


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=OUT, help=f"the CSV (default {OUT})")
    parser.add_argument(
        "--episodes", type=int, default=100, help="validation layouts per round (default 100)"
    )
    return parser.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> None:
    args = parse_args(argv)
    th.set_num_threads(1)
    config = UAVAoIConfig(reward_mode="difference")
    model = make_model("cadtc", config=config, n_envs=4, seed=0)
    spec = ImitationSpec(teacher="planner", dagger_rounds=2)
    rows: list[dict[str, Any]] = []

    def evaluate(index: int, mse: float) -> None:
        summary = evaluate_on_heldout(model, config, n_episodes=args.episodes, seed=1).summary()
        rows.append(
            {
                "round": index,
                "fit_mse": round(mse, 4),
                "episode_return": round(summary["episode_return"]["mean"], 2),
                "episode_return_ci95": round(summary["episode_return"]["ci95"], 2),
                "mean_aoi": round(summary["mean_aoi"]["mean"], 3),
                "mean_energy": round(summary["mean_energy"]["mean"], 4),
            }
        )
        print(rows[-1], flush=True)

    pretrain_actor(model, config, spec, seed=0, on_round=evaluate)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with open(args.out, "w", newline="", encoding="utf-8") as file:
        writer = csv.DictWriter(file, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)


if __name__ == "__main__":
    main()
