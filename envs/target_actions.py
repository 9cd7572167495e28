"""An action space of targets: each UAV picks an observed SN (or hover) and a speed.

The default action of a UAV is a normalised velocity in the unit disc. A *target action*
``(target, speed)`` instead names one of the ``observed_sensors`` SN slots of the UAV's own
local observation (``sb3_uav.envs.observation``), or ``observed_sensors`` for *hover*, and
one of ``num_speeds`` speed levels ``(i + 1) / num_speeds`` of ``V_max``. A fixed controller,
the one the planner and the auction fly with, turns it into a velocity: straight at the SN,
at the chosen speed until the UAV is less than one slot of that flight away, then at the
speed that stops it right above the SN. An empty SN slot (``valid = 0``) hovers.

The controller reads only the UAV's own observation, so a policy of targets is exactly as
decentralized as one of velocities. Numpy only, like the rest of ``sb3_uav.envs``.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from .config import UAVAoIConfig
from .observation import SENSOR_FEATURES, ObservationLayout

DEFAULT_NUM_SPEEDS = 2
"""Speed levels of the default target action space: half and full ``V_max``."""


def target_action_space(
    config: UAVAoIConfig, num_speeds: int = DEFAULT_NUM_SPEEDS
) -> spaces.MultiDiscrete:
    """One UAV's target action space: ``MultiDiscrete([observed_sensors + 1, num_speeds])``.

    :param config: the scenario (its ``observed_sensors``).
    :param num_speeds: speed levels (>= 1).
    """
    if isinstance(num_speeds, bool) or not isinstance(num_speeds, int) or num_speeds < 1:
        raise ValueError(f"num_speeds must be an integer >= 1, got {num_speeds!r}")
    return spaces.MultiDiscrete([config.observed_sensors + 1, num_speeds])


def is_target_action_space(space: spaces.Space, config: UAVAoIConfig) -> bool:
    """Whether ``space`` is a target action space of ``config`` (any number of speeds)."""
    return (
        isinstance(space, spaces.MultiDiscrete)
        and space.shape == (2,)
        and int(space.nvec[0]) == config.observed_sensors + 1
    )


def speed_levels(num_speeds: int) -> np.ndarray:
    """The speeds, as fractions of ``V_max``, of the ``num_speeds`` levels: ``(i + 1) / S``."""
    return (np.arange(num_speeds) + 1.0) / num_speeds


def target_velocities(
    local_observations: np.ndarray,
    actions: np.ndarray,
    config: UAVAoIConfig,
    num_speeds: int = DEFAULT_NUM_SPEEDS,
) -> np.ndarray:
    """Normalised velocities ``(..., 2)`` that fly target actions.

    :param local_observations: each UAV's local observation ``(..., d)`` (its own block of a
        joint observation, or the local one; entries after ``d`` are ignored).
    :param actions: target actions ``(..., 2)`` of ints: ``[target, speed]``, ``target`` in
        ``[0, observed_sensors]`` (the last is hover), ``speed`` in ``[0, num_speeds)``.
    :param config: the scenario the observations come from.
    :param num_speeds: speed levels of the action space.
    :raises ValueError: an action out of range, or shapes that do not match.
    """
    layout = ObservationLayout.from_config(config)
    actions = np.asarray(actions)
    observations = np.asarray(local_observations)
    if actions.shape[-1:] != (2,) or actions.shape[:-1] != observations.shape[:-1]:
        raise ValueError(
            f"target actions must have shape (..., 2) matching observations {observations.shape}, "
            f"got {actions.shape}"
        )
    target = actions[..., 0].astype(np.int64)
    speed = actions[..., 1].astype(np.int64)
    hover = layout.observed_sensors
    if (target < 0).any() or (target > hover).any() or (speed < 0).any():
        raise ValueError(f"a target must be in [0, {hover}] and a speed >= 0, got {actions}")
    if (speed >= num_speeds).any():
        raise ValueError(f"a speed must be in [0, {num_speeds}), got {actions}")
    sensors = observations[..., layout.sensors_slice].reshape(
        *observations.shape[:-1], layout.observed_sensors, SENSOR_FEATURES
    )
    chosen = np.take_along_axis(sensors, np.minimum(target, hover - 1)[..., None, None], axis=-2)[
        ..., 0, :
    ]
    flies = (target < hover) & (chosen[..., 3] > 0.5)
    # Offsets in slots of full-speed flight: a norm of 1 is reached in exactly one slot.
    flight_m = config.max_speed_mps * config.slot_s
    offset = chosen[..., 0:2].astype(np.float64) * (config.area_size_m / flight_m)
    distance = np.sqrt(offset[..., 0] ** 2 + offset[..., 1] ** 2)
    top = speed_levels(num_speeds)[speed]
    scale = np.where(
        flies & (distance > 0), np.minimum(1.0, top / np.maximum(distance, 1e-12)), 0.0
    )
    return offset * scale[..., None]
