"""DAgger rounds with the planner as the expert, on CADTC's joint observation: the cloned
actor's validation return after each round (docs/results.md, "Planner distillation").

CADTC with the defaults (seed 0), ``imitation`` as the recipe's (384 episodes a round, 3,000
batch-1024 updates a round), teacher the planner, ``dagger_rounds`` 2; after each round's fit
the actor is evaluated on the 100 validation layouts (evaluation seed 1), never on the test
layouts. Writes ``rounds.csv`` beside this file and prints it (about 900 CPU-s).

    OMP_NUM_THREADS=1 python docs/benchmark-data/dagger/rounds.py
"""

from __future__ import annotations

from pathlib import Path

import torch as th
from sb3_uav.envs.config import UAVAoIConfig

from sb3_uav.evaluation import evaluate_on_heldout
from sb3_uav.files import write_csv
from sb3_uav.imitation import ImitationSpec, pretrain_actor
from sb3_uav.learners import make_model

COLUMNS = ("round", "fit_mse", "episode_return", "episode_return_ci95", "mean_aoi", "mean_energy")


def main() -> None:
    th.set_num_threads(1)
    config = UAVAoIConfig(reward_mode="difference")
    model = make_model("cadtc", config=config, n_envs=4, seed=0)
    spec = ImitationSpec(teacher="planner", dagger_rounds=2)
    rows = []

    def evaluate(index: int, mse: float) -> None:
        summary = evaluate_on_heldout(model, config, n_episodes=100, seed=1).summary()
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
    write_csv(Path(__file__).with_name("rounds.csv"), rows, COLUMNS)


if __name__ == "__main__":
    main()
