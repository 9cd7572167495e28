"""``uav_aoi_v0``: PettingZoo entry points (``env``, ``raw_env``, ``parallel_env``)."""

from __future__ import annotations

from typing import Any

from pettingzoo.utils.conversions import parallel_to_aec

from envs.config import UAVAoIConfig
from envs.uav_aoi.uav_aoi import UAVAoIParallelEnv

raw_env = UAVAoIParallelEnv


def parallel_env(
    config: UAVAoIConfig | None = None, render_mode: str | None = None, **overrides: Any
) -> UAVAoIParallelEnv:
    """The ParallelEnv; ``overrides`` are UAVAoIConfig fields (e.g. ``num_uavs=3``)."""
    return raw_env(config, render_mode=render_mode, **overrides)


def env(config: UAVAoIConfig | None = None, render_mode: str | None = None, **overrides: Any):
    """The AEC view (agents act in turn; the joint step happens after the last one)."""
    return parallel_to_aec(parallel_env(config, render_mode=render_mode, **overrides))
