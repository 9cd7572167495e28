"""Centralized (joint) Gymnasium view: one env whose observation and action hold every UAV's."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..config import UAVAoIConfig
from ..validation import check_seed
from .uav_aoi import UAVAoIParallelEnv

CENTRALIZED_ENV_ID = "UAVAoICentralized-v0"


def register_envs() -> None:
    """Register ``UAVAoICentralized-v0`` with Gymnasium; a second call does nothing.

    The entry point is this module's installed name (``sb3_uav.envs.uav_aoi.centralized``),
    the same under the old ``envs`` name, whose modules are these. ``max_episode_steps`` is
    the default ``episode_length`` (Gymnasium's ``TimeLimit``; the env also truncates by
    itself): ``gymnasium.make(ID, episode_length=L, max_episode_steps=L)`` for another
    episode length.
    """
    if CENTRALIZED_ENV_ID in gym.registry:
        return
    gym.register(
        id=CENTRALIZED_ENV_ID,
        entry_point=f"{__name__}:UAVAoICentralizedEnv",
        max_episode_steps=UAVAoIConfig().episode_length,
        disable_env_checker=False,
    )


class UAVAoICentralizedEnv(gym.Env):
    """All UAVs as one Gymnasium agent: observation ``(N, obs_dim)``, action ``(N, 2)``.

    Row n of the observation is UAV n's local observation and row n of the action is UAV n's
    normalised velocity; the reward is the team reward. Episodes are truncated after
    ``episode_length`` slots and never terminate. ``info`` holds arrays: ``mean_aoi``,
    ``energy`` (N,), ``collided`` (N,), ``served`` (N,), ``aoi`` (K,) and the rest of the
    core's per-step quantities.

    :param config: the scenario (``None``: defaults).
    :param render_mode: ``None``, ``"rgb_array"`` or ``"human"``.
    :param overrides: UAVAoIConfig fields to change.
    """

    metadata = UAVAoIParallelEnv.metadata

    def __init__(
        self,
        config: UAVAoIConfig | None = None,
        render_mode: str | None = None,
        **overrides: Any,
    ) -> None:
        self.parallel_env = UAVAoIParallelEnv(config, render_mode=render_mode, **overrides)
        self.render_mode = render_mode
        cfg = self.config
        local = self.parallel_env.observation_space(self.parallel_env.possible_agents[0])
        self.observation_space = spaces.Box(
            np.tile(local.low, (cfg.num_uavs, 1)),
            np.tile(local.high, (cfg.num_uavs, 1)),
            dtype=np.float32,
        )
        self.action_space = spaces.Box(-1.0, 1.0, (cfg.num_uavs, 2), dtype=np.float32)

    @property
    def config(self) -> UAVAoIConfig:
        return self.parallel_env.config

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        seed = check_seed(seed)
        # The simulation draws from the core's single np_random, seeded here by the same seed.
        # The core checks the options before changing anything, so it goes first: a rejected
        # reset leaves both generators as they were.
        observations, _ = self.parallel_env.reset(seed=seed, options=options)
        super().reset(seed=seed)
        joint = np.stack([observations[agent] for agent in self.parallel_env.possible_agents])
        return joint, {"mean_aoi": float(self.parallel_env.aoi.mean())}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """One slot with the joint action ``(N, 2)``: real, finite values (TypeError or
        ValueError naming the agent otherwise; a rejected step changes nothing)."""
        obs, reward, truncated, info = self.parallel_env.step_joint(action)
        return obs, reward, False, truncated, info

    def render(self) -> np.ndarray | None:
        return self.parallel_env.render()

    def close(self) -> None:
        self.parallel_env.close()
