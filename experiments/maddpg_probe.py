"""Short MADDPG runs in the authors' regime with the actor watched (probe_curves.csv).

32 env copies, one batch-1024 update per joint episode, Gaussian noise sigma 0.3 falling to 0
over 8,000 episodes, lambda 0.5: ``make_model("maddpg", ...)`` as ``sb3-uav train`` builds it.
Every 20 episodes (100 after episode 300) it prints, on 2,000 fixed local observations of
random flights, the actor's mean |pre-tanh| and saturated share (|tanh| > 0.99), and on 1,024
buffer samples the coherence |mean dQ/da| / mean |dQ/da| of the critic's own-action gradient
(1: the same direction in every state) and mean |dQ/da|; at the end the return on 20
validation layouts (evaluation seed 1, apart from the test layouts of seed 0).

The printed lines give the values of docs/benchmark-data/maddpg-fix/probe_curves.csv and
probe_eval.csv. From the repository root:
``OMP_NUM_THREADS=1 python experiments/maddpg_probe.py --episodes 400 --tag base
--kw '{"normalize_reward": false, "pre_tanh_penalty": 0}'``; ``--rscale 0.04`` multiplies the
sampled rewards (a probe, not an option of the learner).
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from typing import Any, cast

import numpy as np
import torch as th
from sb3_uav.envs import UAVAoIConfig
from stable_baselines3.common.callbacks import BaseCallback

from sb3_uav import MADDPG, evaluate_on_heldout, make_centralized_vec_env, make_model

NOISE = {"type": "normal", "sigma": 0.3, "decay_episodes": 8000, "final_scale": 0.0}


def fixed_rows(config: UAVAoIConfig) -> th.Tensor:
    rng = np.random.default_rng(123)
    env = make_centralized_vec_env(config, n_envs=64, seed=999)
    obs = [env.reset()]
    for _ in range(24):
        obs.append(env.step(rng.uniform(-1, 1, (64, 5, 2)).astype(np.float32))[0])
    return th.as_tensor(np.concatenate(obs)[::4].reshape(-1, 16))


class Watch(BaseCallback):
    def __init__(self, rows: th.Tensor, tag: str) -> None:
        super().__init__()
        self.rows, self.tag, self.last = rows, tag, -1

    def _on_step(self) -> bool:
        episode = self.num_timesteps // 25
        key = episode // 20 if episode < 300 else 1000 + episode // 100
        if key != self.last:
            self.last = key
            model = cast(MADDPG, self.model)
            with th.no_grad():
                pre = model.actor.pre_activation(self.rows)
            coherence, size = float("nan"), float("nan")
            if model.replay_buffer.size() >= 40:
                data = model.replay_buffer.sample(1024)
                own = model.actor(data.observations).detach().requires_grad_(True)
                (q,) = model.critic.agent_q_values(
                    data.observations, data.actions, own_actions=own, first_only=True
                )
                (grad,) = th.autograd.grad(q.sum(), own)
                grad = grad.reshape(-1, 2)
                size = float(grad.norm(dim=1).mean())
                coherence = float(grad.mean(0).norm()) / size
            print(
                f"{self.tag} ep {episode} pre {float(pre.abs().mean()):.3f} "
                f"sat {float((pre.abs() > 2.647).float().mean()):.3f} "
                f"coh {coherence:.2f} dqda {size:.3f}",
                flush=True,
            )
        return True


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--episodes", type=int, default=400)
    parser.add_argument("--hp", default="{}", help="hyperparameter changes (JSON)")
    parser.add_argument("--kw", default="{}", help="more MADDPG arguments (JSON)")
    parser.add_argument("--rscale", type=float, default=1.0)
    parser.add_argument("--tag", default="run")
    args = parser.parse_args(argv)
    th.set_num_threads(1)
    config = UAVAoIConfig(reward_mode="difference", aoi_weight=0.5)
    hyperparams = {"action_noise": NOISE, **json.loads(args.hp)}
    model = make_model(
        "maddpg",
        config=config,
        n_envs=32,
        seed=args.seed,
        hyperparams=hyperparams,
        **json.loads(args.kw),
    )
    if args.rscale != 1.0:
        sample = model.replay_buffer.sample

        def scaled(*a: Any, **k: Any) -> Any:
            data = sample(*a, **k)
            return data._replace(rewards=data.rewards * args.rscale)

        model.replay_buffer.sample = scaled
    model.learn(args.episodes * 25, callback=Watch(fixed_rows(config), args.tag))
    summary = evaluate_on_heldout(model, config, n_episodes=20, seed=1).summary()
    print(args.tag, "EVAL", {k: round(v["mean"], 2) for k, v in summary.items()})


if __name__ == "__main__":
    main()
