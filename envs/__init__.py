"""UAV-aided sensor-network environments (numpy only: no torch, no SB3).

``from sb3_uav.envs import uav_aoi_v0, UAVAoIConfig, UAVAoIBatch``. The source is the
repository's top-level ``envs/`` folder, installed as ``sb3_uav.envs`` only (pyproject.toml's
``package-dir``): a top-level ``envs`` is a name many projects give a folder of their own, and
theirs shadowed ours. Importing this package registers the centralized Gymnasium view as
``gymnasium.make("UAVAoICentralized-v0")`` (``register_envs``); in a process that has not
imported it, ``gymnasium.make("sb3_uav.envs:UAVAoICentralized-v0")`` imports it first
(Gymnasium 1.x has no plugin entry points: a ``module:`` prefix is its way).

The old name still works where the folder is importable as ``envs`` (a source checkout's root
on ``sys.path``, and no ``envs`` of the user's own before it): ``import envs`` and
``import envs.config`` give the ``sb3_uav.envs`` modules themselves, not copies, so
``envs.UAVAoIConfig is sb3_uav.envs.UAVAoIConfig``.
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
