"""sb3-uav: Stable-Baselines3 tools for cooperative multi-UAV data collection.

``sb3_uav.pettingzoo_vec_env(parallel_env, n_envs, seed)`` is the generic PettingZoo -> SB3
parameter-sharing bridge (:mod:`sb3_uav.pettingzoo_bridge`), for any PettingZoo ParallelEnv.
"""

from typing import Any

__version__ = "0.1.0"


def __getattr__(name: str) -> Any:
    # Imported on first use: it loads SB3 and SuperSuit, which `import sb3_uav` should not.
    if name == "pettingzoo_vec_env":
        from sb3_uav.pettingzoo_bridge import pettingzoo_vec_env

        return pettingzoo_vec_env
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
