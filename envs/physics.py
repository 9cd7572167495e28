"""Pure, vectorised functions of the paper's system model (section II).

Every function works on arrays with arbitrary leading (batch) dimensions and has no side
effects, so each formula can be unit-tested against a hand computation. Units are in the
names; dB/dBm quantities are converted to linear watts only here.
"""

from __future__ import annotations

import numpy as np


def db_to_linear(value_db: np.ndarray | float) -> np.ndarray | float:
    """10^(dB/10): a power ratio in dB as a linear factor."""
    return 10.0 ** (np.asarray(value_db, dtype=np.float64) / 10.0)


def dbm_to_w(power_dbm: np.ndarray | float) -> np.ndarray | float:
    """A power in dBm as watts (0 dBm = 1 mW)."""
    return 10.0 ** ((np.asarray(power_dbm, dtype=np.float64) - 30.0) / 10.0)


def project_to_unit_disc(actions: np.ndarray, max_abs: float | None = None) -> np.ndarray:
    """Scale each 2-D action with norm above 1 back onto the unit circle (``||v|| <= 1``).

    Projection (not clipping per axis) keeps the commanded heading, which is the paper's
    constraint ``||v_n,t|| <= 1``. Input ``(..., 2)`` (any finite values, however large),
    output float64 of the same shape; NaN/inf in a row give NaN in that row.

    :param max_abs: the largest ``|component|`` of ``actions``, if the caller has it (the
        core's action check computes it): saves a pass over the array.
    """
    actions = np.asarray(actions)
    if actions.dtype != np.float64:
        actions = actions.astype(np.float64)
    if max_abs is None:
        max_abs = np.abs(actions).max() if actions.size else 0.0
    # A component above ~1.3e154 would overflow x^2 (the norm would be inf and the action
    # would become 0, a hover): such rare inputs take the scaled path. One comparison here
    # is cheaper than np.hypot (no overflow, but ~3x slower on large batches).
    if max_abs > _SQUARE_SAFE:
        return _project_huge(actions)
    # sqrt(x^2 + y^2) is what np.linalg.norm computes here, without its reduction over a
    # length-2 axis (slow for many short rows).
    norm = np.sqrt(actions[..., 0] * actions[..., 0] + actions[..., 1] * actions[..., 1])
    return actions / np.maximum(norm, 1.0)[..., None]


# Components up to this magnitude square and add without overflow (x^2 + y^2 <= 2e300).
_SQUARE_SAFE = 1.0e150


def _project_huge(actions: np.ndarray) -> np.ndarray:
    """``project_to_unit_disc`` without overflow: each row outside ``[-1, 1]^2`` is first
    divided by its largest ``|component|``, so its norm is in ``[1, sqrt 2]`` before the
    projection; rows inside are projected as they are."""
    x, y = np.abs(actions[..., 0]), np.abs(actions[..., 1])
    scaled = actions / np.maximum(np.maximum(x, y), 1.0)[..., None]
    norm = np.sqrt(scaled[..., 0] * scaled[..., 0] + scaled[..., 1] * scaled[..., 1])
    return scaled / np.maximum(norm, 1.0)[..., None]


def move_uavs(
    positions_m: np.ndarray,
    velocities: np.ndarray,
    wind_mps: np.ndarray | float,
    max_speed_mps: float,
    slot_s: float,
    area_size_m: float,
) -> np.ndarray:
    """``c <- clip(c + (v V_max + w) delta, 0, area)``; v normalised, w the random term in m/s."""
    moved = positions_m + (velocities * max_speed_mps + wind_mps) * slot_s
    return np.clip(moved, 0.0, area_size_m)


def pairwise_distance_m(points_a_m: np.ndarray, points_b_m: np.ndarray) -> np.ndarray:
    """Horizontal distances ``(..., A, B)`` between points ``(..., A, 2)`` and ``(..., B, 2)``."""
    # One axis at a time, in place: a (..., A, B, 2) difference array followed by a reduction
    # over its short last axis is several times slower for the same values (dx^2 + dy^2).
    dx = points_a_m[..., :, None, 0] - points_b_m[..., None, :, 0]
    dy = points_a_m[..., :, None, 1] - points_b_m[..., None, :, 1]
    dx *= dx
    dy *= dy
    dx += dy
    return np.sqrt(dx, out=dx)


def uav_separation_m(uav_positions_m: np.ndarray) -> np.ndarray:
    """Distances ``(..., N, N)`` between UAVs, ``inf`` on the diagonal (a UAV is not its own
    neighbour); shared by the collision test and the nearest-other-UAV observation."""
    distance_m = pairwise_distance_m(uav_positions_m, uav_positions_m)
    diagonal = np.arange(uav_positions_m.shape[-2])
    distance_m[..., diagonal, diagonal] = np.inf
    return distance_m


def associate(
    uav_to_sensor_distance_m: np.ndarray, comm_radius_m: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nearest-UAV association of each SN.

    :param uav_to_sensor_distance_m: horizontal distances ``(..., N, K)``.
    :return: ``serving_uav`` ``(..., K)`` index of the nearest UAV (ties go to the lowest index,
        as ``argmin`` returns the first minimum), ``nearest_distance_m`` ``(..., K)`` and
        ``active`` ``(..., K)``: the nearest UAV is within ``comm_radius_m``.
    """
    serving_uav = np.argmin(uav_to_sensor_distance_m, axis=-2)
    # The minimum is the distance at the argmin; a reduction is cheaper than gathering it.
    nearest_distance_m = uav_to_sensor_distance_m.min(axis=-2)
    return serving_uav, nearest_distance_m, nearest_distance_m <= comm_radius_m


def elevation_angle_deg(horizontal_m: np.ndarray, altitude_m: float) -> np.ndarray:
    """theta = atan(H / horizontal) in degrees; 90 directly below the UAV."""
    return np.degrees(np.arctan2(altitude_m, horizontal_m))


def los_probability(elevation_deg: np.ndarray, los_a: float, los_b: float) -> np.ndarray:
    """Al-Hourani sigmoid ``P_LoS = 1 / (1 + a exp(-b (theta - a)))``, theta in degrees."""
    return 1.0 / (1.0 + los_a * np.exp(-los_b * (elevation_deg - los_a)))


def channel_gain(
    horizontal_m: np.ndarray,
    altitude_m: float,
    path_loss_exponent: float,
    los_loss_db: float,
    nlos_loss_db: float,
    los_a: float,
    los_b: float,
) -> np.ndarray:
    """Mean path gain ``h = d^-alpha (P_LoS mu_LoS + (1 - P_LoS) mu_NLoS)``, linear.

    d is the 3-D distance ``sqrt(horizontal^2 + H^2)``.
    """
    distance_3d_m = np.sqrt(horizontal_m**2 + altitude_m**2)
    p_los = los_probability(elevation_angle_deg(horizontal_m, altitude_m), los_a, los_b)
    mean_loss = p_los * db_to_linear(los_loss_db) + (1.0 - p_los) * db_to_linear(nlos_loss_db)
    return distance_3d_m ** (-path_loss_exponent) * mean_loss


def tdma_rate_bps(
    gain: np.ndarray,
    active: np.ndarray,
    bandwidth_hz: float,
    tx_power_w: float,
    noise_power_w: float,
) -> np.ndarray:
    """Eq. (1): ``R = W / |K_t| log2(1 + P h / sigma^2)`` for active SNs, 0 for inactive ones.

    :param gain: linear channel gain ``(..., K)``.
    :param active: ``(..., K)`` booleans; ``|K_t|`` is their count over the last axis.
    """
    num_active = np.maximum(active.sum(axis=-1, keepdims=True), 1)
    rate_bps = bandwidth_hz / num_active * np.log2(1.0 + tx_power_w * gain / noise_power_w)
    return np.where(active, rate_bps, 0.0)


def transmit(
    remaining_bits: np.ndarray,
    aoi_slots: np.ndarray,
    rate_bps: np.ndarray,
    active: np.ndarray,
    slot_s: float,
    data_size_bits: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Partial transmission and AoI update, eq. (2).

    An active SN whose remaining data fits in this slot (``S <= R delta``) completes: AoI
    becomes 1 and the "full buffer" refills to ``data_size_bits``. An active SN that does not
    complete sends ``R delta`` bits; every SN that did not complete ages by one slot.

    :return: ``(remaining_bits, aoi_slots, completed)``, each ``(..., K)``.
    """
    sent_bits = rate_bps * slot_s
    completed = active & (remaining_bits <= sent_bits)
    remaining_bits = np.where(
        completed, data_size_bits, np.where(active, remaining_bits - sent_bits, remaining_bits)
    )
    aoi_slots = np.where(completed, 1, aoi_slots + 1)
    return remaining_bits, aoi_slots, completed


def instant_rate_bps(active: np.ndarray) -> np.ndarray:
    """The rate of the instant uplink (the authors' code): ``inf`` for active SNs, 0 else.

    An infinite rate makes ``transmit`` complete every active SN's upload in the slot it is
    covered, whatever the number of active SNs, so eq. (2) and the full-buffer refill apply
    unchanged: the AoI of a covered SN resets to 1 at once.

    :param active: ``(..., K)`` booleans.
    """
    return np.where(active, np.inf, 0.0)


def normalised_energy(velocities: np.ndarray, speed_ratio_sq: float) -> np.ndarray:
    """``C_n / C_max = (1 + 3 ||v||^2 V_max^2 / U_tip^2) / (1 + 3 V_max^2 / U_tip^2)``.

    ``velocities`` are the projected, normalised commands ``(..., N, 2)`` (wind excluded: the
    paper's energy is that of the commanded flight). Returns ``(..., N)`` in
    ``[C_min / C_max, 1]``.
    """
    speed_sq = np.einsum("...d,...d->...", velocities, velocities)
    return (1.0 + 3.0 * speed_sq * speed_ratio_sq) / (1.0 + 3.0 * speed_ratio_sq)


def energy_cost(
    velocities: np.ndarray,
    speed_ratio_sq: float,
    normalisation: str = "max",
    weight: float = 1.0,
    over_uavs: str = "sum",
    energy_fraction: np.ndarray | None = None,
) -> np.ndarray:
    """Each UAV's share ``w_E e_n`` (``w_E e_n / N`` for a mean) of the reward's energy term.

    The team's energy term is the sum of the shares, so ``team_reward`` and
    ``difference_reward`` take them in place of ``C_n / C_max``. With the paper's choices
    (``"max"``, weight 1, ``"sum"``) the shares are ``C_n / C_max`` themselves, unchanged to
    the bit.

    :param velocities: the projected, normalised commands ``(..., N, 2)``.
    :param speed_ratio_sq: ``(V_max / U_tip)^2``.
    :param normalisation: ``"max"``: ``e_n = C_n / C_max`` (``normalised_energy``);
        ``"min-max"``: ``e_n = (C_n - C_min) / (C_max - C_min)``, which is ``||v_n||^2``
        exactly (computed so: no cancellation, and no 0/0 when V_max << U_tip).
    :param weight: w_E >= 0.
    :param over_uavs: ``"sum"``, or ``"mean"``: each share divided by N.
    :param energy_fraction: ``normalised_energy(velocities, speed_ratio_sq)`` if the caller
        has it (``"max"`` only).
    :return: ``(..., N)``.
    """
    if normalisation == "max":
        energy = (
            normalised_energy(velocities, speed_ratio_sq)
            if energy_fraction is None
            else energy_fraction
        )
    elif normalisation == "min-max":
        energy = np.einsum("...d,...d->...", velocities, velocities)
    else:
        raise ValueError(f"normalisation must be 'max' or 'min-max', got {normalisation!r}")
    if over_uavs == "mean":
        weight = weight / velocities.shape[-2]
    elif over_uavs != "sum":
        raise ValueError(f"over_uavs must be 'sum' or 'mean', got {over_uavs!r}")
    # Multiplying by 1.0 would not change a bit either; skipping it saves a pass.
    return energy if weight == 1.0 else energy * weight


def collisions(
    uav_positions_m: np.ndarray,
    collision_distance_m: float,
    separation_m: np.ndarray | None = None,
) -> np.ndarray:
    """``(..., N)`` booleans: another UAV is strictly closer than ``collision_distance_m``.

    :param separation_m: ``uav_separation_m(uav_positions_m)`` if the caller already has it.
    """
    if separation_m is None:
        separation_m = uav_separation_m(uav_positions_m)
    return np.any(separation_m < collision_distance_m, axis=-1)


def team_reward(
    aoi_slots: np.ndarray,
    energy_fraction: np.ndarray,
    collided: np.ndarray,
    aoi_weight: float,
    collision_penalty: float,
) -> np.ndarray:
    """``r = -(lambda mean_k AoI_k + (1 - lambda) sum_n C_n / C_max) - penalty * #colliding``.

    :param aoi_slots: ``(..., K)``; :param energy_fraction: ``(..., N)``, ``C_n / C_max`` or
        the shares of another energy weighting (``energy_cost``);
        :param collided: ``(..., N)``. Returns ``(...)``.
    """
    cost = aoi_weight * aoi_slots.mean(axis=-1) + (1.0 - aoi_weight) * energy_fraction.sum(axis=-1)
    return -cost - collision_penalty * collided.sum(axis=-1)


def without_each_uav(values: np.ndarray, fill: float = np.inf) -> np.ndarray:
    """``(..., N, N, ...)``: N copies of ``values (..., N, ...)``, copy n with UAV n's row set to
    ``fill`` (``inf`` distances: UAV n is absent, no SN associates with it).

    The UAV axis of ``values`` must be its ``-2`` axis (``(..., N, K)`` distances); the copies
    are inserted before it, so ``associate`` and the reductions over ``-2``/``-1`` apply as is.
    """
    num_uavs = values.shape[-2]
    copies = np.repeat(values[..., None, :, :], num_uavs, axis=-3)
    absent = np.arange(num_uavs)
    copies[..., absent, absent, :] = fill
    return copies


def difference_reward(
    aoi_slots: np.ndarray,
    shadow_aoi_slots: np.ndarray,
    energy_fraction: np.ndarray,
    collided: np.ndarray,
    collided_without: np.ndarray,
    aoi_weight: float,
    collision_penalty: float,
) -> np.ndarray:
    """``r - r_{-n}`` per UAV: the team reward minus that of the world without UAV n.

    ``r_{-n} = -(lambda mean_k AoI^{-n}_k + (1 - lambda) sum_{m != n} C_m / C_max)
    - penalty * #colliding^{-n}``, so UAV n's own energy enters with weight ``-(1 - lambda)``
    and the AoI it saves with ``+lambda``.

    :param aoi_slots: ``(..., K)`` the real AoI; :param shadow_aoi_slots: ``(..., N, K)`` AoI of
        the shadow worlds, row n without UAV n; :param energy_fraction: ``(..., N)``, as in
        ``team_reward``;
    :param collided: ``(..., N)`` real collisions; :param collided_without: ``(..., N, N)``
        row n: which UAVs collide when UAV n is absent (column n False).
    :return: ``(..., N)``.
    """
    aoi_saved = shadow_aoi_slots.mean(axis=-1) - aoi_slots.mean(axis=-1)[..., None]
    collisions_caused = collided.sum(axis=-1)[..., None] - collided_without.sum(axis=-1)
    return (
        aoi_weight * aoi_saved
        - (1.0 - aoi_weight) * energy_fraction
        - collision_penalty * collisions_caused
    )
