"""sb3-uav: Stable-Baselines3 tools for cooperative multi-UAV data collection.

The public API, importable from the package (each name is loaded on first use, so
``import sb3_uav`` stays light: no torch, no SB3)::

    from sb3_uav import make_model, evaluate_on_heldout
    from sb3_uav.envs import UAVAoIConfig

    config = UAVAoIConfig()
    model = make_model("cadtc", config=config, n_envs=32, seed=0)  # = sb3-uav train --algo cadtc
    model.learn(4_000)
    print(evaluate_on_heldout(model, config, n_episodes=100, seed=0).summary())

- learners: ``make_model``, ``LEARNERS``, ``CADTCPolicy``, ``CADTCnoSCPolicy``, ``MADDPG``,
  ``MATD3``;
- environments for SB3: ``UAVVecEnv``, ``make_uav_vec_env``, ``make_cadtc_vec_env``,
  ``make_centralized_vec_env`` and ``pettingzoo_vec_env(parallel_env, n_envs, seed)``, the
  generic PettingZoo -> SB3 parameter-sharing bridge (:mod:`sb3_uav.vec_env.pettingzoo_bridge`);
- evaluation: ``evaluate_on_heldout``, ``EvaluationResult``, ``check_model``;
- baselines: ``make_heuristic``, ``HEURISTICS``, ``RandomPolicy``, ``GreedyPolicy``,
  ``AuctionPolicy``, ``PlannerPolicy`` (an oracle);
- runs: ``TrainingRun``, ``train``, ``load_model``.
"""

from importlib import import_module
from typing import Any

__version__ = "0.1.0"

_EXPORTS: dict[str, str] = {
    "make_model": "sb3_uav.learners.factory",
    "LEARNERS": "sb3_uav.learners.registry",
    "CADTCPolicy": "sb3_uav.cadtc",
    "CADTCnoSCPolicy": "sb3_uav.cadtc",
    "MADDPG": "sb3_uav.maddpg",
    "MATD3": "sb3_uav.maddpg",
    "UAVVecEnv": "sb3_uav.vec_env",
    "make_uav_vec_env": "sb3_uav.vec_env",
    "make_cadtc_vec_env": "sb3_uav.vec_env",
    "make_centralized_vec_env": "sb3_uav.vec_env",
    "pettingzoo_vec_env": "sb3_uav.vec_env.pettingzoo_bridge",
    "evaluate_on_heldout": "sb3_uav.evaluation",
    "EvaluationResult": "sb3_uav.evaluation",
    "check_model": "sb3_uav.evaluation",
    "make_heuristic": "sb3_uav.baselines.heuristics",
    "HEURISTICS": "sb3_uav.baselines.heuristics",
    "RandomPolicy": "sb3_uav.baselines.heuristics",
    "GreedyPolicy": "sb3_uav.baselines.heuristics",
    "AuctionPolicy": "sb3_uav.baselines.heuristics",
    "PlannerPolicy": "sb3_uav.baselines.planner",
    "TrainingRun": "sb3_uav.training.run",
    "train": "sb3_uav.training.trainer",
    "load_model": "sb3_uav.learners.model_files",
}
"""Public name -> the module defining it, imported by ``__getattr__`` on first use."""

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    # Imported on first use: most of these load torch and SB3, which `import sb3_uav` should
    # not (the CLI's --help and the numpy-only tools start without them).
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_EXPORTS})
