"""Time per gradient step of MADDPG and MATD3 vs the parameter-sharing TD3 (and DDPG) MlpPolicy.

All models train on the same transitions (the default scenario under uniform random
actions, collected once on the batched core) at their default hyperparameters
(sb3_uav/hyperparams/defaults.yaml), batch 1024:

- ``td3`` / ``ddpg``: SB3 TD3 / DDPG MlpPolicy on the parameter-sharing VecEnv; a batch is
  1024 *agent* transitions (local observation, own action, team reward);
- ``maddpg`` / ``matd3``: a batch is 1024 *joint* transitions; the shared critic is evaluated
  once per agent view (own-first), i.e. on 1024 * N rows of ``N * (d + 2)`` inputs.

A gradient step is what ``model.train(gradient_steps=1)`` does (critics, actor when due,
targets); its multiply-accumulates (MACs) are counted with hooks on the Linear layers, so
the arithmetic rate (GMAC/s) says whether a learner costs more than its arithmetic. Per env
step at ``gradient_steps: -1``, the parameter-sharing learners make N
gradient steps (one per agent transition) and MADDPG/MATD3 one (one per joint transition), so
the table also gives the update time per env step. Timings interleave the models over several
rounds and report medians, minima and the median of the per-round ratios, since this 2-core
machine is noisy.

Run: ``python perf/maddpg_update.py [--rounds 5] [--steps 20] [--threads T] [--json F]``
"""

from __future__ import annotations

import argparse
import json
import statistics

import numpy as np
import torch as th
from sb3_uav.envs import UAVAoIBatch, UAVAoIConfig
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.logger import configure
from update_timing import BATCH_SIZE, count_update_macs, time_steps

from sb3_uav.learners.factory import sb3_kwargs
from sb3_uav.learners.registry import (
    default_hyperparams,
    get_learner,
    merge_hyperparams,
    slots_per_env,
)
from sb3_uav.vec_env import make_vec_env

NAMES = ("td3", "ddpg", "maddpg", "matd3")


def collect_joint_transitions(config: UAVAoIConfig, num: int, seed: int = 0) -> dict:
    """``num`` joint transitions: obs/next_obs (T, N, d), actions (T, N, 2), rewards (T,)."""
    core = UAVAoIBatch(config, num_envs=64)
    rng = np.random.default_rng(seed)
    parts: dict[str, list[np.ndarray]] = {"obs": [], "next_obs": [], "actions": [], "rewards": []}
    obs = core.reset(seed=seed).copy()
    count = 0
    while count < num:
        actions = rng.uniform(-1, 1, (core.num_envs, config.num_uavs, 2)).astype(np.float32)
        next_obs, rewards, truncated, _ = core.step(actions)
        parts["obs"].append(obs)
        parts["next_obs"].append(next_obs.copy())
        parts["actions"].append(actions)
        parts["rewards"].append(rewards.astype(np.float32))
        count += core.num_envs
        obs = core.reset().copy() if truncated.all() else next_obs.copy()
    return {key: np.concatenate(value)[:num] for key, value in parts.items()}


def build_model(name: str, config: UAVAoIConfig, data: dict) -> BaseAlgorithm:
    """The learner ``name`` at its defaults, its replay buffer filled with ``data``."""
    learner = get_learner(name)
    size = data["obs"].shape[0]
    # The buffer holds `size` rows for each slot of the copy: N parameter-sharing slots, or one.
    buffer_size = size * slots_per_env(learner, config)
    changes = {"batch_size": BATCH_SIZE, "buffer_size": buffer_size, "learning_starts": 0}
    env = make_vec_env(learner, config, n_envs=1, seed=0)
    hyperparams = merge_hyperparams(default_hyperparams(name), changes)
    kwargs = sb3_kwargs(hyperparams, action_shape=env.action_space.shape)
    model = learner.algorithm(learner.policy, env, seed=0, device="cpu", **kwargs)
    buffer = model.replay_buffer
    slots = buffer.observations.shape[1]
    # Slot n of the parameter-sharing env is agent n; the centralized env's one slot is all.
    buffer.observations[:size] = data["obs"].reshape(size, slots, *buffer.obs_shape)
    buffer.next_observations[:size] = data["next_obs"].reshape(size, slots, *buffer.obs_shape)
    buffer.actions[:size] = data["actions"].reshape(size, slots, -1)
    buffer.rewards[:size] = np.repeat(data["rewards"][:, None], slots, axis=1)
    buffer.dones[:size] = 0.0
    buffer.pos, buffer.full = 0, True
    model.set_logger(configure(None, []))
    return model


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--steps", type=int, default=20, help="gradient steps per timing")
    parser.add_argument("--transitions", type=int, default=20_000, help="joint transitions")
    parser.add_argument("--threads", type=int, help="torch threads (default: torch's choice)")
    parser.add_argument("--json", help="also write the figures to this file")
    args = parser.parse_args()
    if args.threads:
        th.set_num_threads(args.threads)

    config = UAVAoIConfig()
    data = collect_joint_transitions(config, args.transitions)
    models = {name: build_model(name, config, data) for name in NAMES}
    macs = {name: count_update_macs(model, gradient_steps=2) for name, model in models.items()}
    for model in models.values():
        time_steps(model, 4)  # warm-up (allocator, first Adam steps)
    timings: dict[str, list[float]] = {name: [] for name in models}
    for _ in range(args.rounds):
        for name, model in models.items():
            timings[name].append(time_steps(model, args.steps))
    ms = {name: 1e3 * statistics.median(values) for name, values in timings.items()}
    best = {name: 1e3 * min(values) for name, values in timings.items()}
    # Ratios within each round (the models ran back to back) resist the machine's load swings
    # better than ratios of medians taken over the whole run.
    ratio = {
        name: statistics.median(a / b for a, b in zip(timings[name], timings["td3"], strict=True))
        for name in NAMES
    }
    ratio_to_ddpg = statistics.median(
        a / b for a, b in zip(timings["maddpg"], timings["ddpg"], strict=True)
    )
    steps_per_env_step = {name: slots_per_env(get_learner(name), config) for name in NAMES}

    print(
        f"torch {th.__version__}, {th.get_num_threads()} threads, batch {BATCH_SIZE}, "
        f"N = {config.num_uavs} UAVs, obs size {data['obs'].shape[-1]}, "
        f"{args.rounds} rounds x {args.steps} steps"
    )
    print(
        f"{'learner':<9}{'median ms':>10}{'min ms':>8}{'x td3':>7}{'MMACs':>8}{'GMAC/s':>8}"
        f"{'steps/env step':>16}{'ms/env step':>13}"
    )
    for name in NAMES:
        print(
            f"{name:<9}{ms[name]:>10.2f}{best[name]:>8.2f}{ratio[name]:>7.2f}"
            f"{macs[name] / 1e6:>8.0f}{macs[name] / ms[name] / 1e6:>8.2f}"
            f"{steps_per_env_step[name]:>16}{ms[name] * steps_per_env_step[name]:>13.2f}"
        )
    print(
        f"per gradient step (median of per-round ratios): maddpg / ddpg = {ratio_to_ddpg:.2f}, "
        f"maddpg / td3 = {ratio['maddpg']:.2f}, matd3 / td3 = {ratio['matd3']:.2f}"
    )
    if args.json:
        figures = {
            "batch_size": BATCH_SIZE,
            "num_uavs": config.num_uavs,
            "ms_per_step_median": ms,
            "ms_per_step_min": best,
            "ratio_to_td3": ratio,
            "macs_per_step": macs,
            "maddpg_to_ddpg": ratio_to_ddpg,
            "gradient_steps_per_env_step": steps_per_env_step,
            "timings_s": timings,
        }
        with open(args.json, "w", encoding="utf-8") as handle:
            json.dump(figures, handle, indent=2)


if __name__ == "__main__":
    main()
