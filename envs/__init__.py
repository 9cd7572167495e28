"""UAV-aided sensor-network environments (numpy only: no torch, no SB3).

``from sb3_uav.envs import uav_aoi_v0, UAVAoIConfig, UAVAoIBatch``. Importing the package
registers the centralized Gymnasium view as ``UAVAoICentralized-v0``; a fresh process can call
``gymnasium.make("sb3_uav.envs:UAVAoICentralized-v0")``. The model: docs/environment.md.
"""

if __name__ == "envs":
    # Loaded by the old name: hand out the installed package, and its modules as envs.X (no
    # later ``import envs.X`` loads a second copy from this folder, whose classes would fail
    # isinstance checks against the first's).
    from sb3_uav._aliases import alias_package

    alias_package("envs", "sb3_uav.envs")
else:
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
