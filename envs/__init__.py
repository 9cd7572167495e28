"""UAV-aided sensor-network environments (numpy only: no torch, no SB3).

``from envs import uav_aoi_v0, UAVAoIConfig, UAVAoIBatch``. Importing this package registers
the centralized Gymnasium view as ``gymnasium.make("UAVAoICentralized-v0")``.
"""

import gymnasium

from envs.batch import UAVAoIBatch
from envs.config import UAVAoIConfig
from envs.observation import ObservationLayout
from envs.uav_aoi import uav_aoi_v0
from envs.uav_aoi.centralized import CENTRALIZED_ENV_ID, UAVAoICentralizedEnv

if CENTRALIZED_ENV_ID not in gymnasium.registry:
    gymnasium.register(
        id=CENTRALIZED_ENV_ID,
        entry_point="envs.uav_aoi.centralized:UAVAoICentralizedEnv",
        disable_env_checker=False,
    )

__all__ = [
    "CENTRALIZED_ENV_ID",
    "ObservationLayout",
    "UAVAoIBatch",
    "UAVAoICentralizedEnv",
    "UAVAoIConfig",
    "uav_aoi_v0",
]
