"""The actor after MADDPG's first train call (first_call.csv): mean |pre-tanh| and the share
of saturated components (|tanh| > 0.99) on the first 50 stored joint observations.

Prints one line per case (its settings, mean |pre-tanh|, saturated share): the values of
docs/benchmark-data/maddpg-fix/first_call.csv's rows. Run from the repository root, one torch
thread (``--case`` picks cases by index, all by default):
``OMP_NUM_THREADS=1 python experiments/maddpg_first_call.py``.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.noise import NormalActionNoise

from sb3_uav import MADDPG, make_centralized_vec_env

OLD: dict[str, Any] = {"normalize_reward": False, "pre_tanh_penalty": 0.0}
# (n_envs, batch_size, learning_starts, timesteps, gradient_steps per call), settings
CASES: list[tuple[tuple[int, int, int, int, int], dict[str, Any]]] = [
    ((32, 1024, 2500, 3400, 32), OLD),
    ((32, 1024, 2500, 3400, 32), {}),
    ((32, 1024, 1000, 1700, 32), OLD),
    ((32, 1024, 1000, 1700, 32), {}),
    ((16, 512, 800, 1300, 32), OLD),
    ((8, 1024, 1000, 1200, 32), OLD),
    ((8, 1024, 1000, 1200, 32), {}),
    ((8, 256, 1000, 1200, 32), OLD),
    ((8, 256, 1000, 1200, 32), {}),
    ((8, 256, 1000, 1200, 32), {"pre_tanh_penalty": 0.0}),
    ((8, 256, 1000, 1200, 32), {"normalize_reward": False}),
    ((8, 256, 1000, 1200, 32), {"max_grad_norm": 0.5}),
    ((8, 256, 1000, 1200, 32), {**OLD, "max_grad_norm": 0.5}),
]


def first_call(
    n_envs: int, batch_size: int, starts: int, steps: int, grad: int, **kwargs: Any
) -> tuple[float, float]:
    env = make_centralized_vec_env(n_envs=n_envs, seed=0, reward_mode="difference", aoi_weight=0.5)
    noise = NormalActionNoise(np.zeros((5, 2)), 0.3 * np.ones((5, 2)))
    model = MADDPG(
        "MlpPolicy",
        env,
        learning_rate=1e-3,
        batch_size=batch_size,
        learning_starts=starts,
        gamma=0.96,
        tau=0.01,
        train_freq=(25, "step"),
        gradient_steps=grad,
        action_noise=noise,
        seed=0,
        device="cpu",
        **kwargs,
    )
    model.learn(steps)
    rows = th.as_tensor(model.replay_buffer.observations[:50].reshape(-1, 16))
    with th.no_grad():
        pre = model.actor.pre_activation(rows)
    return float(pre.abs().mean()), float((pre.abs() > 2.647).float().mean())


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    parser.add_argument(
        "--case",
        type=int,
        nargs="+",
        choices=range(len(CASES)),
        metavar="N",
        help=f"the cases run, by index 0-{len(CASES) - 1} (default all)",
    )
    args = parser.parse_args(argv)
    th.set_num_threads(1)
    for index in args.case if args.case is not None else range(len(CASES)):
        case, kwargs = CASES[index]
        print(case, kwargs, *(round(v, 3) for v in first_call(*case, **kwargs)), flush=True)


if __name__ == "__main__":
    main()
