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

from . import physics
from .config import UAVAoIConfig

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

    @classmethod
    def from_size(cls, size: int, observed_uavs: int) -> ObservationLayout:
        """The layout whose observation has ``size`` entries with ``observed_uavs`` UAV slots,
        the inverse of :attr:`size`.

        :param size: the length of one local observation.
        :param observed_uavs: the number of nearest-other-UAV slots.
        :raises ValueError: no ``observed_sensors >= 1`` gives that size.
        """
        sensors, rest = divmod(size - OWN_FEATURES - UAV_FEATURES * observed_uavs, SENSOR_FEATURES)
        if sensors < 1 or rest:
            raise ValueError(
                f"no local observation with observed_uavs={observed_uavs} has {size} entries"
            )
        return cls(sensors, observed_uavs)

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

    Sorted by distance, ties to the lower index. A small ``count`` (the usual case) is found
    by repeated argmin, a larger one by a partial sort, so the cost per row is O(count M) or
    O(M + count log count) rather than O(M log M).
    """
    num_candidates = distance.shape[-1]
    count = min(count, num_candidates)
    if count == 0:
        return np.zeros((*distance.shape[:-1], 0), dtype=np.intp)
    if count <= _REPEATED_ARGMIN_MAX_COUNT:
        return _nearest_by_repeated_argmin(distance, count)
    if count < num_candidates:
        partition = np.argpartition(distance, count - 1, axis=-1)
        candidates = np.sort(partition[..., :count], axis=-1)
        # argpartition picks arbitrarily among entries tied with the count-th smallest value;
        # the (rare) rows with such a tie are redone with a stable full sort so that ties go to
        # the lower index, keeping the partial sort's cost everywhere else.
        kth_value = np.take_along_axis(distance, partition[..., count - 1 : count], axis=-1)
        tied_rows = (distance == kth_value).sum(axis=-1) > 1
        if tied_rows.any():
            stable = np.argsort(distance[tied_rows], axis=-1, kind="stable")[..., :count]
            candidates[tied_rows] = np.sort(stable, axis=-1)
    else:
        candidates = np.broadcast_to(np.arange(num_candidates), distance.shape).copy()
    order = np.argsort(np.take_along_axis(distance, candidates, axis=-1), axis=-1, kind="stable")
    return np.take_along_axis(candidates, order, axis=-1)


# Up to this many nearest entries (the paper observes 2 SNs and 2 UAVs) are found by repeated
# argmin, O(count M) per row, which beats argpartition's O(M) with its larger constant.
_REPEATED_ARGMIN_MAX_COUNT = 4


def _nearest_by_repeated_argmin(distance: np.ndarray, count: int) -> np.ndarray:
    """``nearest_indices`` for a small ``count``: pick the minimum, mask it, repeat.

    ``argmin`` returns the first minimum, so ties go to the lower index as required. A row
    with fewer than ``count`` finite entries would need ties among the ``inf`` entries
    (masked ones included); such rows are redone with a stable full sort.
    """
    num_candidates = distance.shape[-1]
    rows = distance.reshape(-1, num_candidates)
    remaining = rows.copy() if count > 1 else rows
    # Flat indices (row start + column) address single entries far cheaper than 2-D fancy
    # indexing.
    row_start = np.arange(0, rows.size, num_candidates)
    picks = np.empty((rows.shape[0], count), dtype=np.intp)
    # A loop over the few observed slots, not over agents or sensors.
    for slot in range(count):
        picks[:, slot] = remaining.argmin(axis=-1)
        if slot + 1 < count:
            remaining.reshape(-1)[row_start + picks[:, slot]] = np.inf
    hit_inf = np.isinf(rows.reshape(-1).take(row_start[:, None] + picks)).any(axis=-1)
    if hit_inf.any():
        picks[hit_inf] = np.argsort(rows[hit_inf], axis=-1, kind="stable")[:, :count]
    return picks.reshape(*distance.shape[:-1], count)


def _gather(values: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """``values[b, indices[b, ...]]`` for ``values`` ``(B, M, ...)`` and ``indices`` ``(B, ...)``.

    One ``take`` on the flattened batch is cheaper than two-array fancy indexing.
    """
    batch_size, num_values = values.shape[:2]
    offsets = (np.arange(batch_size) * num_values).reshape(-1, *([1] * (indices.ndim - 1)))
    flat_values = values.reshape(batch_size * num_values, *values.shape[2:])
    return np.take(flat_values, indices + offsets, axis=0)


def local_observations(
    uav_positions_m: np.ndarray,
    sensor_positions_m: np.ndarray,
    aoi_slots: np.ndarray,
    config: UAVAoIConfig,
    uav_to_sensor_distance_m: np.ndarray | None = None,
    uav_separation_m: np.ndarray | None = None,
) -> np.ndarray:
    """Observations ``(B, N, layout.size)`` float32 of every UAV in every env.

    :param uav_positions_m: ``(B, N, 2)``; :param sensor_positions_m: ``(B, K, 2)``;
    :param aoi_slots: ``(B, K)``;
    :param uav_to_sensor_distance_m: ``(B, N, K)`` if already computed by the step.
    :param uav_separation_m: ``physics.uav_separation_m(uav_positions_m)`` ``(B, N, N)`` if
        already computed by the step.
    """
    layout = ObservationLayout.from_config(config)
    batch_size, num_uavs, _ = uav_positions_m.shape
    area = config.area_size_m
    own = uav_positions_m / area

    if uav_to_sensor_distance_m is None:
        uav_to_sensor_distance_m = physics.pairwise_distance_m(uav_positions_m, sensor_positions_m)
    sensor_idx = nearest_indices(uav_to_sensor_distance_m, layout.observed_sensors)
    # float32 from the start: each entry is computed in float64 and rounded once, as before.
    sensors = np.zeros(
        (batch_size, num_uavs, layout.observed_sensors, SENSOR_FEATURES), dtype=np.float32
    )
    found = sensor_idx.shape[-1]
    sensors[..., :found, 0:2] = (
        _gather(sensor_positions_m, sensor_idx) - uav_positions_m[:, :, None, :]
    ) / area
    sensors[..., :found, 2] = _gather(aoi_slots, sensor_idx) / (config.episode_length + 1)
    sensors[..., :found, 3] = 1.0
    parts = [own, sensors.reshape(batch_size, num_uavs, -1)]

    if layout.observed_uavs > 0:
        others = np.zeros(
            (batch_size, num_uavs, layout.observed_uavs, UAV_FEATURES), dtype=np.float32
        )
        if num_uavs > 1:
            if uav_separation_m is None:
                uav_separation_m = physics.uav_separation_m(uav_positions_m)
            uav_idx = nearest_indices(uav_separation_m, min(layout.observed_uavs, num_uavs - 1))
            found = uav_idx.shape[-1]
            others[..., :found, 0:2] = (
                _gather(uav_positions_m, uav_idx) - uav_positions_m[:, :, None, :]
            ) / area
            others[..., :found, 2] = 1.0
        parts.append(others.reshape(batch_size, num_uavs, -1))
    return np.concatenate(parts, axis=-1, dtype=np.float32)


def nearest_other_uavs(
    uav_positions_m: np.ndarray, count: int, uav_separation_m: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Indices ``(B, N, count)`` of each UAV's nearest other UAVs and a validity mask.

    Missing neighbours (``N - 1 < count``) get index 0 and ``valid = False``. Used by the
    joint-observation view, where a message travels between these neighbours.

    :param uav_separation_m: ``physics.uav_separation_m(uav_positions_m)`` if already known.
    """
    batch_size, num_uavs, _ = uav_positions_m.shape
    indices = np.zeros((batch_size, num_uavs, count), dtype=np.intp)
    valid = np.zeros((batch_size, num_uavs, count), dtype=bool)
    if num_uavs > 1 and count > 0:
        if uav_separation_m is None:
            uav_separation_m = physics.uav_separation_m(uav_positions_m)
        found_idx = nearest_indices(uav_separation_m, min(count, num_uavs - 1))
        indices[..., : found_idx.shape[-1]] = found_idx
        valid[..., : found_idx.shape[-1]] = True
    return indices, valid


def global_state_size(config: UAVAoIConfig) -> int:
    """Length of :func:`global_states`' state: ``2 N + 4 K``."""
    return 2 * config.num_uavs + 4 * config.num_sensors


def global_states(
    uav_positions_m: np.ndarray,
    sensor_positions_m: np.ndarray,
    aoi_slots: np.ndarray,
    remaining_bits: np.ndarray,
    config: UAVAoIConfig,
) -> np.ndarray:
    """The global state ``(B, 2 N + 4 K)`` float32, every entry in [0, 1]::

        [ (x_n / A, y_n / A) * N,  (x_k / A, y_k / A) * K,  aoi_k / (T + 1) * K,
          remaining_k / D * K ]

    Training-time information only (a critic that sees the full state, MAPPO's value
    function): no UAV observes it.

    :param uav_positions_m: ``(B, N, 2)``.
    :param sensor_positions_m: ``(B, K, 2)``.
    :param aoi_slots: ``(B, K)`` AoI in slots.
    :param remaining_bits: ``(B, K)`` bits of the current packet not yet delivered.
    :param config: the scenario (area ``A``, episode length ``T``, packet size ``D``).
    """
    batch_size = uav_positions_m.shape[0]
    return np.concatenate(
        [
            uav_positions_m.reshape(batch_size, -1) / config.area_size_m,
            sensor_positions_m.reshape(batch_size, -1) / config.area_size_m,
            aoi_slots / (config.episode_length + 1),
            remaining_bits / config.data_size_bits,
        ],
        axis=-1,
    ).astype(np.float32)
