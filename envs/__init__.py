"""UAV-aided sensor-network environments (numpy only: no torch, no SB3).

``from envs import uav_aoi_v0, UAVAoIConfig, UAVAoIBatch``. Importing this package registers
the centralized Gymnasium view as ``gymnasium.make("UAVAoICentralized-v0")`` (``register_envs``);
in a process that has not imported it, ``gymnasium.make("envs:UAVAoICentralized-v0")`` imports
it first (Gymnasium 1.x has no plugin entry points: a ``module:`` prefix is its way).
"""

import gymnasium

from envs.batch import UAVAoIBatch
from envs.config import UAVAoIConfig
from envs.observation import ObservationLayout
from envs.uav_aoi import uav_aoi_v0
from envs.uav_aoi.centralized import CENTRALIZED_ENV_ID, UAVAoICentralizedEnv


def register_envs() -> None:
    """Register ``UAVAoICentralized-v0`` with Gymnasium; a second call does nothing.

    ``max_episode_steps`` is the default ``episode_length`` (Gymnasium's ``TimeLimit``; the env
    also truncates by itself): ``gymnasium.make(ID, episode_length=L, max_episode_steps=L)``
    for another episode length.
    """
    if CENTRALIZED_ENV_ID in gymnasium.registry:
        return
    gymnasium.register(
        id=CENTRALIZED_ENV_ID,
        entry_point="envs.uav_aoi.centralized:UAVAoICentralizedEnv",
        max_episode_steps=UAVAoIConfig().episode_length,
        disable_env_checker=False,
    )


register_envs()

__all__ = [
    "CENTRALIZED_ENV_ID",
    "ObservationLayout",
    "UAVAoIBatch",
    "UAVAoICentralizedEnv",
    "UAVAoIConfig",
    "register_envs",
    "uav_aoi_v0",
]
