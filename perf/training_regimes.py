"""Held-out return against CPU seconds for several training regimes (update-to-data ratios).

Each regime trains the same learner on the same scenario and seed and is evaluated on the
held-out layouts every ``--eval-every-episodes`` joint episodes, until it has spent
``--cpu-seconds`` of CPU time (one torch thread, one process, measured with
``time.process_time``: evaluation included, so every regime pays the same for it). The
result is one curve per regime: which one buys the best policy for a CPU budget.

Regimes (``REGIMES``): the authors' (one batch-1024 update per joint episode), more and fewer
updates per episode, smaller batches, and the paper's Algorithm 1 read literally (one update
per agent transition, constant noise, ``sb3_uav/hyperparams/regimes/paper-literal.yaml``).

Run: ``python perf/training_regimes.py --algo ddpg --cpu-seconds 400 --out DIR``;
writes ``DIR/regimes.csv`` and ``DIR/regimes.png``; ``--replot`` redraws from the CSV.
"""

from __future__ import annotations

import argparse
import csv
import tempfile
import time
from pathlib import Path
from typing import Any

import torch as th
import yaml
from sb3_uav.envs import UAVAoIConfig

from sb3_uav.learners.registry import load_hyperparams
from sb3_uav.training.run import TrainingRun
from sb3_uav.training.trainer import train

PAPER_LITERAL = Path(__file__).parents[1] / "sb3_uav/hyperparams/regimes/paper-literal.yaml"
NOISE = {"type": "normal", "sigma": 0.3, "final_scale": 0.0}

REGIMES: dict[str, dict[str, Any]] = {
    "authors: 1 update/episode, batch 1024": {"updates_per_episode": 1},
    "4 updates/episode, batch 256": {"updates_per_episode": 4, "batch_size": 256},
    "4 updates/episode, batch 1024": {"updates_per_episode": 4},
    "0.25 update/episode, batch 1024": {"updates_per_episode": 0.25},
    "paper-literal: 1 update/transition": {},
}
COLUMNS = ("regime", "seed", "episodes", "cpu_seconds", "return", "return_ci95", "mean_aoi")


def regime_hyperparams(name: str, decay_episodes: int) -> dict[str, Any]:
    """The hyperparameter changes of regime ``name`` (noise decay in joint episodes)."""
    if name.startswith("paper-literal"):
        return load_hyperparams(str(PAPER_LITERAL))
    return {**REGIMES[name], "action_noise": {**NOISE, "decay_episodes": decay_episodes}}


def run_regime(
    name: str, args: argparse.Namespace, config: UAVAoIConfig, seed: int
) -> list[dict[str, Any]]:
    """Train one regime until its CPU budget is spent; its curve points."""
    points: list[dict[str, Any]] = []
    start = time.process_time()
    with tempfile.TemporaryDirectory() as folder:
        run = TrainingRun(
            algo=args.algo,
            config=config,
            env_steps=10**9,
            seed=seed,
            n_envs=args.n_envs,
            hyperparams=regime_hyperparams(name, args.decay_episodes),
            out=Path(folder) / "run",
            checkpoint_freq=None,
            eval_freq=args.eval_every_episodes * config.episode_length,
            eval_episodes=args.eval_episodes,
        )
        slots = run.timesteps_per_env_step

        def record(num_timesteps: int, result: Any) -> bool:
            summary = result.summary()
            cpu = time.process_time() - start
            episodes = num_timesteps / slots / config.episode_length
            points.append(
                {
                    "regime": name,
                    "seed": seed,
                    "episodes": episodes,
                    "cpu_seconds": cpu,
                    "return": summary["episode_return"]["mean"],
                    "return_ci95": summary["episode_return"]["ci95"],
                    "mean_aoi": summary["mean_aoi"]["mean"],
                }
            )
            print(
                f"{name:40s} seed {seed} ep {episodes:7.0f} cpu {cpu:6.0f}s", points[-1]["return"]
            )
            return cpu < args.cpu_seconds

        train(run, progress_bar=False, on_eval=record)
    return points


def plot(rows: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, ax = plt.subplots(figsize=(7, 4.2), constrained_layout=True)
    for name in dict.fromkeys(row["regime"] for row in rows):
        mine = sorted((r for r in rows if r["regime"] == name), key=lambda r: r["cpu_seconds"])
        x = np.array([r["cpu_seconds"] for r in mine])
        y = np.array([r["return"] for r in mine])
        ci = np.array([r["return_ci95"] for r in mine])
        (line,) = ax.plot(x, y, marker="o", markersize=3, label=name)
        ax.fill_between(x, y - ci, y + ci, color=line.get_color(), alpha=0.15)
    ax.set_xlabel("CPU seconds (one thread, evaluation included)")
    ax.set_ylabel("held-out return (team reward)")
    ax.set_title("Training regimes: return for a CPU budget (bands: 95% CI over layouts)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=130)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algo", default="ddpg")
    parser.add_argument("--regimes", nargs="+", default=list(REGIMES), choices=list(REGIMES))
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--cpu-seconds", type=float, default=400.0)
    parser.add_argument("--n-envs", type=int, default=32)
    parser.add_argument("--decay-episodes", type=int, default=4000)
    parser.add_argument("--eval-every-episodes", type=int, default=500)
    parser.add_argument("--eval-episodes", type=int, default=50)
    parser.add_argument("--set", nargs="*", default=["reward_mode=difference"], metavar="K=V")
    parser.add_argument("--out", type=Path, default=Path("regimes"))
    parser.add_argument("--replot", action="store_true")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    table = args.out / "regimes.csv"
    if not args.replot:
        th.set_num_threads(1)
        config = UAVAoIConfig.from_dict(
            {key: yaml.safe_load(value) for key, value in (s.split("=", 1) for s in args.set)}
        )
        rows = [
            point
            for seed in args.seeds
            for name in args.regimes
            for point in run_regime(name, args, config, seed)
        ]
        with open(table, "w", newline="", encoding="utf-8") as handle:
            writer = csv.DictWriter(handle, COLUMNS)
            writer.writeheader()
            writer.writerows(rows)
    with open(table, encoding="utf-8") as handle:
        rows = [
            {k: (v if k == "regime" else float(v)) for k, v in row.items()}
            for row in csv.DictReader(handle)
        ]
    plot(rows, args.out / "regimes.png")
    print(f"wrote {table} and {args.out / 'regimes.png'}")


if __name__ == "__main__":
    main()
