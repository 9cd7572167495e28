"""The local observation of a UAV: its layout (defined once) and its vectorised computation.

Layout of ``o_n`` (float32, every entry normalised), for ``M_s = observed_sensors`` and
``M_u = observed_uavs``::

    [ x_n / A, y_n / A,                                       own position, in [0, 1]
      (dx / A, dy / A, aoi / (T + 1), valid) * M_s,           nearest SNs, by distance
      (dx / A, dy / A, valid) * M_u ]                         nearest other UAVs, by distance

``dx, dy`` are positions relative to UAV n (in [-1, 1] since everything stays in the area),
``aoi`` is the SN's current AoI in slots (1 <= aoi <= T + 1 within an episode, so the scaled
value is in (0, 1]). When fewer SNs or other UAVs exist than are observed, the missing slots
are all zeros, ``valid = 0`` included; a real entry has ``valid = 1``. Ties in distance go to
the lower index.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from envs.config import UAVAoIConfig
from envs.physics import pairwise_distance_m

SENSOR_FEATURES = 4
UAV_FEATURES = 3
OWN_FEATURES = 2


@dataclass(frozen=True)
class ObservationLayout:
    """Where each part of a UAV's local observation lies.

    :param observed_sensors: number of nearest-SN slots.
    :param observed_uavs: number of nearest-other-UAV slots.
    """

    observed_sensors: int
    observed_uavs: int

    @classmethod
    def from_config(cls, config: UAVAoIConfig) -> ObservationLayout:
        return cls(config.observed_sensors, config.observed_uavs)

    @property
    def own_slice(self) -> slice:
        return slice(0, OWN_FEATURES)

    @property
    def sensors_slice(self) -> slice:
        return slice(OWN_FEATURES, OWN_FEATURES + SENSOR_FEATURES * self.observed_sensors)

    @property
    def uavs_slice(self) -> slice:
        start = self.sensors_slice.stop
        return slice(start, start + UAV_FEATURES * self.observed_uavs)

    @property
    def size(self) -> int:
        return self.uavs_slice.stop

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """``(low, high)`` float32 arrays of shape ``(size,)``; the observations lie inside."""
        low = np.zeros(self.size, dtype=np.float32)
        high = np.ones(self.size, dtype=np.float32)
        sensor_low = np.array([-1.0, -1.0, 0.0, 0.0], dtype=np.float32)
        uav_low = np.array([-1.0, -1.0, 0.0], dtype=np.float32)
        low[self.sensors_slice] = np.tile(sensor_low, self.observed_sensors)
        low[self.uavs_slice] = np.tile(uav_low, self.observed_uavs)
        return low, high


def nearest_indices(distance: np.ndarray, count: int) -> np.ndarray:
    """Indices ``(..., min(count, M))`` of the ``count`` smallest entries of ``(..., M)``.

    Sorted by distance, ties to the lower index. Uses a partial sort so the cost is
    O(M + count log count) per row rather than O(M log M).
    """
    num_candidates = distance.shape[-1]
    count = min(count, num_candidates)
    if count == 0:
        return np.zeros((*distance.shape[:-1], 0), dtype=np.intp)
    if count < num_candidates:
        candidates = np.argpartition(distance, count - 1, axis=-1)[..., :count]
        # argpartition's order is arbitrary; re-sorting by (distance, index) restores ties to
        # the lower index among the selected ones.
        candidates = np.sort(candidates, axis=-1)
    else:
        candidates = np.broadcast_to(np.arange(num_candidates), distance.shape).copy()
    order = np.argsort(np.take_along_axis(distance, candidates, axis=-1), axis=-1, kind="stable")
    return np.take_along_axis(candidates, order, axis=-1)


def _gather_relative(
    targets_m: np.ndarray, indices: np.ndarray, uav_positions_m: np.ndarray, area_size_m: float
) -> np.ndarray:
    """Positions of ``targets_m[b, indices[b, n, j]]`` relative to UAV n, over the area size."""
    batch = np.arange(targets_m.shape[0])[:, None, None]
    return (targets_m[batch, indices] - uav_positions_m[:, :, None, :]) / area_size_m


def local_observations(
    uav_positions_m: np.ndarray,
    sensor_positions_m: np.ndarray,
    aoi_slots: np.ndarray,
    config: UAVAoIConfig,
    uav_to_sensor_distance_m: np.ndarray | None = None,
) -> np.ndarray:
    """Observations ``(B, N, layout.size)`` float32 of every UAV in every env.

    :param uav_positions_m: ``(B, N, 2)``; :param sensor_positions_m: ``(B, K, 2)``;
    :param aoi_slots: ``(B, K)``;
    :param uav_to_sensor_distance_m: ``(B, N, K)`` if already computed by the step.
    """
    layout = ObservationLayout.from_config(config)
    batch_size, num_uavs, _ = uav_positions_m.shape
    area = config.area_size_m
    obs = np.zeros((batch_size, num_uavs, layout.size), dtype=np.float32)
    obs[..., layout.own_slice] = uav_positions_m / area

    if uav_to_sensor_distance_m is None:
        uav_to_sensor_distance_m = pairwise_distance_m(uav_positions_m, sensor_positions_m)
    sensor_idx = nearest_indices(uav_to_sensor_distance_m, layout.observed_sensors)
    sensors = np.zeros((batch_size, num_uavs, layout.observed_sensors, SENSOR_FEATURES))
    found = sensor_idx.shape[-1]
    sensors[..., :found, 0:2] = _gather_relative(
        sensor_positions_m, sensor_idx, uav_positions_m, area
    )
    batch = np.arange(batch_size)[:, None, None]
    sensors[..., :found, 2] = aoi_slots[batch, sensor_idx] / (config.episode_length + 1)
    sensors[..., :found, 3] = 1.0
    obs[..., layout.sensors_slice] = sensors.reshape(batch_size, num_uavs, -1)

    if layout.observed_uavs > 0:
        uav_idx, uav_valid = nearest_other_uavs(uav_positions_m, layout.observed_uavs)
        others = np.zeros((batch_size, num_uavs, layout.observed_uavs, UAV_FEATURES))
        relative = _gather_relative(uav_positions_m, uav_idx, uav_positions_m, area)
        others[..., 0:2] = np.where(uav_valid[..., None], relative, 0.0)
        others[..., 2] = uav_valid
        obs[..., layout.uavs_slice] = others.reshape(batch_size, num_uavs, -1)
    return obs


def nearest_other_uavs(uav_positions_m: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """Indices ``(B, N, count)`` of each UAV's nearest other UAVs and a validity mask.

    Missing neighbours (``N - 1 < count``) get index 0 and ``valid = False``. Used by the
    joint-observation view, where a message travels between these neighbours.
    """
    batch_size, num_uavs, _ = uav_positions_m.shape
    indices = np.zeros((batch_size, num_uavs, count), dtype=np.intp)
    valid = np.zeros((batch_size, num_uavs, count), dtype=bool)
    if num_uavs > 1 and count > 0:
        distance_m = pairwise_distance_m(uav_positions_m, uav_positions_m)
        distance_m[:, np.arange(num_uavs), np.arange(num_uavs)] = np.inf
        found_idx = nearest_indices(distance_m, min(count, num_uavs - 1))
        indices[..., : found_idx.shape[-1]] = found_idx
        valid[..., : found_idx.shape[-1]] = True
    return indices, valid
