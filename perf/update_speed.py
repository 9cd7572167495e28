"""Time per TD3 gradient step of CADTCPolicy vs MlpPolicy on the same replay data.

One gradient step here is a full TD3 update: critics, actor and target networks
(``policy_delay=1``, so every step includes the actor), batch 1024. Three models train on
the same transitions (joint observations of the default scenario; the MLPs read their local
part):

- ``cadtc``: CADTCPolicy at the paper's sizes;
- ``mlp``: MlpPolicy at the paper's sizes ([128, 128, 64]), the DDPG/TD3 baseline;
- ``mlp-same-macs``: an MlpPolicy whose actor is widened until one update does as many
  multiply-accumulates (MACs) as the CADTC update.

MACs are counted during a real update with forward hooks (Linear layers and the bi-GRU), a
module run with gradients enabled counting three times (forward, input and weight gradients).
The arithmetic-rate ratio ``(MACs/s of cadtc) / (MACs/s of mlp-same-macs)`` says whether
CADTC costs more than its arithmetic (target: >= 0.7). Timings interleave the models over
several rounds and report medians, since this 2-core machine is noisy.

Run: ``python perf/update_speed.py [--rounds 5] [--steps 20] [--json out.json]``
"""

from __future__ import annotations

import argparse
import json
import statistics

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from sb3_uav.envs import UAVAoIBatch, UAVAoIConfig
from sb3_uav.envs.uav_aoi.joint_observation import JointObservationLayout, joint_observations
from stable_baselines3 import TD3
from stable_baselines3.common.vec_env import DummyVecEnv
from update_timing import BATCH_SIZE, count_update_macs, time_steps

from sb3_uav.cadtc import CADTCPolicy

PAPER_ARCH = [128, 128, 64]


class _SpacesOnly(gym.Env):
    """An env that only carries spaces: the models train from a pre-filled buffer."""

    def __init__(self, observation_space: spaces.Box) -> None:
        self.observation_space = observation_space
        self.action_space = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        return self.observation_space.sample(), {}

    def step(self, action):
        return self.observation_space.sample(), 0.0, False, False, {}


def collect_transitions(num: int, seed: int = 0) -> dict[str, np.ndarray]:
    """``num`` joint-observation transitions of the default scenario under random actions."""
    config = UAVAoIConfig()
    core = UAVAoIBatch(config, num_envs=64)
    rng = np.random.default_rng(seed)
    parts: dict[str, list[np.ndarray]] = {"obs": [], "next_obs": [], "action": [], "reward": []}
    count = 0
    core.reset(seed=seed)
    while count < num:
        if core.time_step >= config.episode_length:
            core.reset()
        obs = joint_observations(core.observe(), core.uav_positions_m, config.observed_uavs)
        actions = rng.uniform(-1, 1, (core.num_envs, config.num_uavs, 2))
        _, rewards, _, _ = core.step(actions)
        next_obs = joint_observations(core.observe(), core.uav_positions_m, config.observed_uavs)
        parts["obs"].append(obs.reshape(-1, obs.shape[-1]))
        parts["next_obs"].append(next_obs.reshape(-1, obs.shape[-1]))
        parts["action"].append(actions.reshape(-1, 2).astype(np.float32))
        parts["reward"].append(np.repeat(rewards, config.num_uavs).astype(np.float32))
        count += core.num_envs * config.num_uavs
    return {key: np.concatenate(value)[:num] for key, value in parts.items()}


def build_model(kind: str, data: dict[str, np.ndarray], mlp_arch: list[int]) -> TD3:
    joint_size = data["obs"].shape[1]
    layout = JointObservationLayout.from_observation_size(joint_size, 2)
    if kind == "cadtc":
        space = spaces.Box(-1.0, 1.0, (joint_size,), dtype=np.float32)
        policy, policy_kwargs, columns = CADTCPolicy, {}, slice(None)
    else:
        space = spaces.Box(-1.0, 1.0, (layout.local_size,), dtype=np.float32)
        arch = {"pi": mlp_arch, "qf": PAPER_ARCH}
        policy, policy_kwargs, columns = "MlpPolicy", {"net_arch": arch}, layout.own_slice
    env = DummyVecEnv([lambda: _SpacesOnly(space)])
    model = TD3(
        policy,
        env,
        batch_size=BATCH_SIZE,
        buffer_size=len(data["obs"]),
        learning_starts=0,
        policy_delay=1,
        policy_kwargs=policy_kwargs,
        seed=0,
        device="cpu",
    )
    buffer = model.replay_buffer
    size = len(data["obs"])
    buffer.observations[:size, 0] = data["obs"][:, columns]
    buffer.next_observations[:size, 0] = data["next_obs"][:, columns]
    buffer.actions[:size, 0] = data["action"]
    buffer.rewards[:size, 0] = data["reward"]
    buffer.dones[:size, 0] = 0.0
    buffer.pos, buffer.full = 0, True
    from stable_baselines3.common.logger import configure

    model.set_logger(configure(None, []))
    return model


def mac_matched_arch(data: dict[str, np.ndarray], target_macs: int) -> list[int]:
    """Actor widths ``[w, w, w // 2]`` whose update MACs come closest to ``target_macs``."""
    best, best_gap = PAPER_ARCH, float("inf")
    for width in range(128, 2049, 16):
        arch = [width, width, width // 2]
        gap = abs(count_update_macs(build_model("mlp", data, arch)) - target_macs)
        if gap < best_gap:
            best, best_gap = arch, gap
        elif gap > best_gap:
            break
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--steps", type=int, default=20, help="gradient steps per timing")
    parser.add_argument("--json", help="also write the figures to this file")
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0: torch's default)")
    args = parser.parse_args()
    if args.threads > 0:
        th.set_num_threads(args.threads)

    data = collect_transitions(20_000)
    cadtc = build_model("cadtc", data, PAPER_ARCH)
    cadtc_macs = count_update_macs(cadtc)
    models = {
        "cadtc": cadtc,
        "mlp": build_model("mlp", data, PAPER_ARCH),
    }
    matched_arch = mac_matched_arch(data, cadtc_macs)
    models["mlp-same-macs"] = build_model("mlp", data, matched_arch)
    macs = {name: count_update_macs(model) for name, model in models.items()}

    for model in models.values():
        time_steps(model, 3)  # warm-up
    timings: dict[str, list[float]] = {name: [] for name in models}
    for _ in range(args.rounds):
        for name, model in models.items():
            timings[name].append(time_steps(model, args.steps))
    seconds = {name: statistics.median(values) for name, values in timings.items()}
    rate = {name: macs[name] / seconds[name] for name in models}

    print(f"torch {th.__version__}, {th.get_num_threads()} threads, batch {BATCH_SIZE}")
    print(f"MAC-matched MLP actor: {matched_arch}")
    print(f"{'model':<15}{'ms/step':>10}{'MMACs/step':>12}{'GMAC/s':>9}")
    for name in models:
        print(
            f"{name:<15}{seconds[name] * 1e3:>10.2f}{macs[name] / 1e6:>12.1f}"
            f"{rate[name] / 1e9:>9.2f}"
        )
    figures = {
        "time_ratio_cadtc_over_mlp": seconds["cadtc"] / seconds["mlp"],
        "mac_ratio_cadtc_over_mlp": macs["cadtc"] / macs["mlp"],
        "rate_ratio_cadtc_over_same_mac_mlp": rate["cadtc"] / rate["mlp-same-macs"],
        "ms_per_step": {name: value * 1e3 for name, value in seconds.items()},
        "macs_per_step": macs,
        "mac_matched_arch": matched_arch,
    }
    time_ratio = figures["time_ratio_cadtc_over_mlp"]
    mac_ratio = figures["mac_ratio_cadtc_over_mlp"]
    print(f"time ratio CADTC / MLP (paper sizes):        {time_ratio:.2f}")
    print(f"MAC ratio CADTC / MLP (paper sizes):         {mac_ratio:.2f}")
    print(
        "arithmetic-rate ratio CADTC / same-MAC MLP:  "
        f"{figures['rate_ratio_cadtc_over_same_mac_mlp']:.2f}  (target >= 0.70)"
    )
    if args.json:
        with open(args.json, "w", encoding="utf-8") as handle:
            json.dump(figures, handle, indent=2)


if __name__ == "__main__":
    main()
