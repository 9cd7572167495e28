"""Training throughput (env steps/s including gradient updates) of the learners at defaults.

Each learner trains on the default scenario with its default hyperparameters
(sb3_uav/hyperparams/defaults.yaml: batch 1024, the authors' one update per joint episode) from a
replay buffer already past ``learning_starts``, so the figure is steady-state training
speed. Reported per learner: SB3 timesteps (agent transitions) per second and joint env
steps per second (one joint step = N transitions), measured one learner after the other in
the same run.

Run: ``python perf/training_throughput.py [--timesteps 2000] [--learners cadtc ddpg]``
"""

from __future__ import annotations

import argparse
import json
import time

import torch as th
from sb3_uav.envs import UAVAoIConfig

from sb3_uav.learners.registry import LEARNERS, slots_per_env
from sb3_uav.training.run import TrainingRun
from sb3_uav.training.trainer import build_model
from sb3_uav.vec_env import make_vec_env


def measure(algo: str, timesteps: int, n_envs: int) -> dict[str, float]:
    config = UAVAoIConfig()
    run = TrainingRun(algo=algo, config=config, n_envs=n_envs)
    model = build_model(run, make_vec_env(run.learner, config, n_envs, seed=0))
    warm_up = int(run.resolved_hyperparams["learning_starts"]) + 50 * model.n_envs
    model.learn(warm_up)
    start = time.perf_counter()
    model.learn(timesteps, reset_num_timesteps=False)
    seconds = time.perf_counter() - start
    transitions_per_s = timesteps / seconds
    slots_per_joint_step = slots_per_env(run.learner, config)
    return {
        "transitions_per_s": transitions_per_s,
        "env_steps_per_s": transitions_per_s / slots_per_joint_step,
        "seconds": seconds,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=2_000, help="timed timesteps each")
    parser.add_argument("--n-envs", type=int, default=1)
    parser.add_argument("--learners", nargs="+", default=["cadtc", "ddpg"], choices=LEARNERS)
    parser.add_argument("--json", help="also write the figures to this file")
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0: torch's default)")
    args = parser.parse_args()
    if args.threads > 0:
        th.set_num_threads(args.threads)

    figures = {name: measure(name, args.timesteps, args.n_envs) for name in args.learners}
    print(f"torch {th.__version__}, {th.get_num_threads()} threads, n_envs {args.n_envs}")
    print(f"{'learner':<12}{'transitions/s':>15}{'env steps/s':>13}")
    for name, values in figures.items():
        print(f"{name:<12}{values['transitions_per_s']:>15.1f}{values['env_steps_per_s']:>13.1f}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as handle:
            json.dump(figures, handle, indent=2)


if __name__ == "__main__":
    main()
