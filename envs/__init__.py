"""UAV-aided sensor-network environments (numpy only: no torch, no SB3).

``from sb3_uav.envs import uav_aoi_v0, UAVAoIConfig, UAVAoIBatch``. Importing the package
registers the centralized Gymnasium view (``gymnasium.make("sb3_uav.envs:UAVAoICentralized-v0")``
imports it first in a fresh process).
"""

from .batch import UAVAoIBatch
from .config import UAVAoIConfig
from .observation import ObservationLayout
from .uav_aoi import uav_aoi_v0
from .uav_aoi.centralized import CENTRALIZED_ENV_ID, UAVAoICentralizedEnv, register_envs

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
