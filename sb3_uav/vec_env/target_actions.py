"""The target action space as a VecEnv wrapper any per-agent learner can train on."""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs, VecEnvStepReturn

from sb3_uav.envs import ObservationLayout, UAVAoIConfig
from sb3_uav.envs.target_actions import (
    DEFAULT_NUM_SPEEDS,
    target_action_space,
    target_velocities,
)


class TargetActions(VecEnvWrapper):
    """Each slot acts with a target action ``[target, speed]``
    (``sb3_uav.envs.target_actions``): one of its UAV's observed SNs or hover, and a speed
    level. The wrapper flies it with the fixed controller (``target_velocities``) on the
    slot's own local observation, the first block of its observation in the local and joint
    views, and steps the wrapped VecEnv with the velocities.

    Observations, rewards and infos are the wrapped VecEnv's. Works over any VecEnv whose
    slots are single UAVs (``sb3_uav.vec_env.LocalView``, ``JointView``) and whose
    ``config`` is the scenario.

    :param venv: the wrapped VecEnv (a per-agent ``UAVVecEnv``).
    :param num_speeds: speed levels (``(i + 1) / num_speeds`` of ``V_max``; >= 1).
    """

    def __init__(self, venv: VecEnv, num_speeds: int = DEFAULT_NUM_SPEEDS) -> None:
        config = getattr(venv, "config", None)
        if not isinstance(config, UAVAoIConfig):
            raise ValueError("TargetActions wraps a VecEnv of the UAV scenario (with a config)")
        if getattr(venv, "slots_per_env", config.num_uavs) != config.num_uavs:
            raise ValueError(
                "TargetActions needs one slot per UAV (the local or joint view), not the "
                "centralized view"
            )
        super().__init__(venv, action_space=target_action_space(config, num_speeds))
        self.config = config
        self.num_speeds = int(num_speeds)
        self._local_size = ObservationLayout.from_config(config).size
        self._observations: np.ndarray | None = None

    def reset(self) -> VecEnvObs:
        observations = self.venv.reset()
        self._observations = np.asarray(observations)
        return observations

    def step_async(self, actions: np.ndarray) -> None:
        if self._observations is None:
            raise RuntimeError("reset the VecEnv before stepping it")
        velocities = target_velocities(
            self._observations[:, : self._local_size],
            np.asarray(actions).reshape(self.num_envs, 2),
            self.config,
            self.num_speeds,
        )
        self.venv.step_async(velocities.astype(np.float32))

    def step_wait(self) -> VecEnvStepReturn:
        observations, rewards, dones, infos = self.venv.step_wait()
        # After an episode's end these are the next episode's first observations (SB3's
        # auto-reset), the ones its first action is chosen on.
        self._observations = np.asarray(observations)
        return observations, rewards, dones, infos
