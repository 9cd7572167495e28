"""Scenario configuration of the UAV Age-of-Information environment.

Every physical quantity carries its unit in its name. Defaults are the paper's section IV
values; the paper leaves the bandwidth, the data size, the LoS-model constants, the collision
distance and the wind unspecified, and the defaults chosen for those are explained next to
each field (and in docs/environment.md).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from . import physics


@dataclass(frozen=True)
class UAVAoIConfig:
    """Parameters of one UAV-aided sensor-network scenario.

    :param area_size_m: side of the square area ``[0, area_size_m]^2`` (paper: 200 m).
    :param num_uavs: number of UAVs N (paper: 5).
    :param num_sensors: number of ground sensor nodes K (paper: 10).
    :param altitude_m: constant flight altitude H (paper: 100 m).
    :param comm_radius_m: horizontal discovery/communication radius D_max of an SN (paper: 20 m).
    :param max_speed_mps: maximal UAV speed V_max (paper: 40 m/s).
    :param rotor_tip_speed_mps: rotor blade tip speed U_tip (paper: 200 m/s).
    :param blade_power_w: blade profile power P0 (paper: 580 W).
    :param slot_s: duration of one time slot delta (paper: 1 s).
    :param bandwidth_hz: total uplink bandwidth W shared by TDMA among active SNs. Not in the
        paper; 1 MHz gives ~28 Mbit/s to a lone SN below a UAV at the paper's channel values.
    :param data_size_bits: size S of one sensed data packet. Not in the paper; 20 Mbit means a
        lone SN finishes in one slot while two or more sharing the band need several slots, so
        the partial-transmission branch of eq. (2) is exercised.
    :param tx_power_mw: SN transmit power P (paper: 500 mW).
    :param noise_power_dbm: receiver noise power sigma^2 (paper: -100 dBm).
    :param path_loss_exponent: alpha (paper: 2).
    :param los_loss_db: mean additional LoS loss mu_LoS (paper: -3 dB).
    :param nlos_loss_db: mean additional NLoS loss mu_NLoS (paper: -23 dB).
    :param los_a: constant a of the sigmoid LoS probability (Al-Hourani urban: 9.61).
    :param los_b: constant b of the sigmoid LoS probability (Al-Hourani urban: 0.16).
    :param aoi_weight: lambda in [0, 1], weight of the mean AoI against the energy term.
    :param collision_distance_m: two UAVs closer than this collide. Not in the paper; 5 m is a
        rotor span plus GPS error for a small quadcopter.
    :param collision_penalty: penalty per colliding UAV in the team reward (paper: 1).
    :param wind_std_mps: standard deviation per axis of the random velocity term w. Not in the
        paper; 1 m/s is a light gust, small against V_max = 40 m/s.
    :param episode_length: number of slots T per episode (authors' code: 25).
    :param observed_sensors: M_d^SN, nearest SNs in an observation (paper: 2).
    :param observed_uavs: M_d^UAV, nearest other UAVs in an observation (paper: 2).
    :param reward_mode: what each UAV is trained on. ``"team"`` (the paper): every UAV gets
        the team reward r. ``"difference"``: UAV n gets ``r - r_{-n}``, where ``r_{-n}`` is the
        team reward of a shadow copy of the SNs' AoI and buffers that evolves all episode as
        if UAV n were absent (its propulsion energy and collisions left out too), so a UAV's
        reward measures its own contribution. The team reward is always reported in
        ``info["team_reward"]`` and is what evaluation scores.
    """

    area_size_m: float = 200.0
    num_uavs: int = 5
    num_sensors: int = 10
    altitude_m: float = 100.0
    comm_radius_m: float = 20.0
    max_speed_mps: float = 40.0
    rotor_tip_speed_mps: float = 200.0
    blade_power_w: float = 580.0
    slot_s: float = 1.0
    bandwidth_hz: float = 1.0e6
    data_size_bits: float = 2.0e7
    tx_power_mw: float = 500.0
    noise_power_dbm: float = -100.0
    path_loss_exponent: float = 2.0
    los_loss_db: float = -3.0
    nlos_loss_db: float = -23.0
    los_a: float = 9.61
    los_b: float = 0.16
    aoi_weight: float = 0.5
    collision_distance_m: float = 5.0
    collision_penalty: float = 1.0
    wind_std_mps: float = 1.0
    episode_length: int = 25
    observed_sensors: int = 2
    observed_uavs: int = 2
    reward_mode: str = "team"
    uplink: str = "tdma"
    energy_normalisation: str = "max"
    energy_weight: float = 1.0
    energy_over_uavs: str = "sum"

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if field.name in _CHOICES:
                if value not in _CHOICES[field.name]:
                    raise ValueError(
                        f"UAVAoIConfig.{field.name} must be one of "
                        f"{list(_CHOICES[field.name])}, got {value!r}"
                    )
                continue
            kind, low, high, low_open = _RANGES[field.name]
            _check_field(field.name, value, kind, low, high, low_open)

    def replace(self, **changes: Any) -> UAVAoIConfig:
        """Return a copy with ``changes`` applied (validated like the constructor).

        :param changes: field names and their new values.
        """
        unknown = sorted(set(changes) - {f.name for f in dataclasses.fields(self)})
        if unknown:
            raise ValueError(
                f"unknown UAVAoIConfig field(s) {unknown}; valid fields: {field_names()}"
            )
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """All fields as a plain dict (YAML/JSON friendly)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> UAVAoIConfig:
        """Build from a dict such as one read from YAML; unknown keys raise ValueError.

        :param values: field names and values.
        """
        return cls().replace(**values)

    @property
    def max_energy_j(self) -> float:
        """C_max, the propulsion energy of one slot at full speed."""
        return self.blade_power_w * (1.0 + 3.0 * self.speed_ratio_sq) * self.slot_s

    @property
    def min_energy_fraction(self) -> float:
        """C_min / C_max: the normalised energy of a slot spent hovering."""
        return 1.0 / (1.0 + 3.0 * self.speed_ratio_sq)

    @property
    def tx_power_w(self) -> float:
        """The SN transmit power P in watts."""
        return self.tx_power_mw / 1000.0

    @property
    def noise_power_w(self) -> float:
        """The noise power sigma^2 in watts."""
        return float(physics.dbm_to_w(self.noise_power_dbm))

    @property
    def speed_ratio_sq(self) -> float:
        """(V_max / U_tip)^2, the factor of the speed term in the propulsion power."""
        return (self.max_speed_mps / self.rotor_tip_speed_mps) ** 2


def field_names() -> list[str]:
    """Names of all UAVAoIConfig fields, in declaration order."""
    return [f.name for f in dataclasses.fields(UAVAoIConfig)]


_INF = math.inf
# field -> (kind, low, high, low_open): allowed range [low, high], or (low, high] if low_open.
#
# Every physical field is bounded, generously around physical values, so that no valid
# config can make a step overflow (an inf/NaN in a position, rate, energy or reward) or
# warn: the bounds below keep every intermediate finite (see the notes per field). Lower
# bounds of 0 (open) are kept where a tiny value is harmless.
_RANGES: dict[str, tuple[str, float, float, bool]] = {
    # 1 mm to 1,000 km square: positions, distances and their squares stay far from
    # overflow, and dividing by the side (the observations) from underflow.
    "area_size_m": ("float", 1.0e-3, 1.0e6, False),
    "num_uavs": ("int", 1, 10_000, False),
    "num_sensors": ("int", 1, 100_000, False),
    # 1 mm to 100 km: the 3-D distance to an SN is >= H, so d^-alpha <= 1e30 (alpha <= 10).
    "altitude_m": ("float", 1.0e-3, 1.0e5, False),
    # Beyond the largest area's diagonal (1.4e6 m) a larger radius changes nothing.
    "comm_radius_m": ("float", 0.0, 1.0e7, True),
    # Up to 1 km/s (faster than sound): (V_max / U_tip)^2 <= 1e6 with the tip speed below.
    "max_speed_mps": ("float", 0.0, 1.0e3, True),
    # 1 m/s to 1 km/s (real rotors: 100 to 250 m/s); V_max / U_tip would overflow its square
    # for a tip speed near 0.
    "rotor_tip_speed_mps": ("float", 1.0, 1.0e3, False),
    # Up to 10 MW, above any rotorcraft.
    "blade_power_w": ("float", 0.0, 1.0e7, True),
    # Up to ~3 hours per slot: a move (V_max + wind) * delta stays finite before the clip.
    "slot_s": ("float", 0.0, 1.0e4, True),
    # Up to 1 THz: the rate W log2(1 + SNR) stays below ~1e15 bit/s (SNR <= 1e66).
    "bandwidth_hz": ("float", 0.0, 1.0e12, True),
    # Up to a petabit per packet.
    "data_size_bits": ("float", 0.0, 1.0e15, True),
    # Up to 1 kW: with d^-alpha <= 1e30 and noise >= 1e-33 W, the SNR is <= 1e66.
    "tx_power_mw": ("float", 0.0, 1.0e6, True),
    "noise_power_dbm": ("float", -300.0, 100.0, False),
    "path_loss_exponent": ("float", 0.0, 10.0, True),
    "los_loss_db": ("float", -200.0, 0.0, False),
    "nlos_loss_db": ("float", -200.0, 0.0, False),
    # Al-Hourani's fitted constants lie in a in [4.88, 27.23], b in [0.08, 0.43]; with
    # a <= 100 and b <= 5 the sigmoid's exp(-b (theta - a)) <= exp(500) stays finite.
    "los_a": ("float", 0.0, 100.0, False),
    "los_b": ("float", 0.0, 5.0, False),
    "aoi_weight": ("float", 0.0, 1.0, False),
    "collision_distance_m": ("float", 0.0, 1.0e7, False),
    # Up to 1e6 per colliding UAV: the reward stays far from overflow with 10,000 UAVs.
    "collision_penalty": ("float", 0.0, 1.0e6, False),
    # Up to 1 km/s per axis: far above any wind, and a gust times a slot stays finite.
    "wind_std_mps": ("float", 0.0, 1.0e3, False),
    "episode_length": ("int", 1, 1_000_000, False),
    "observed_sensors": ("int", 1, 1_000, False),
    "observed_uavs": ("int", 0, 1_000, False),
    # Up to 1e6, as collision_penalty: the energy term of 10,000 UAVs stays far from overflow.
    "energy_weight": ("float", 0.0, 1.0e6, False),
}


REWARD_MODES = ("team", "difference")
UPLINK_MODES = ("tdma", "instant")
ENERGY_NORMALISATIONS = ("max", "min-max")
ENERGY_AGGREGATIONS = ("sum", "mean")
_CHOICES: dict[str, tuple[str, ...]] = {
    "reward_mode": REWARD_MODES,
    "uplink": UPLINK_MODES,
    "energy_normalisation": ENERGY_NORMALISATIONS,
    "energy_over_uavs": ENERGY_AGGREGATIONS,
}


def _format_bound(value: float) -> str:
    """A range bound as the messages show it: ``0.0``, ``200.0``, ``1e+06``, ``inf``."""
    if isinstance(value, int) or value == 0 or 1.0e-3 <= abs(value) < 1.0e6:
        return repr(value)
    return f"{value:g}"


def _check_field(name: str, value: Any, kind: str, low: float, high: float, low_open: bool) -> None:
    bracket = "(" if low_open else "["
    # An infinite upper bound is open: non-finite values are rejected below.
    allowed = f"{bracket}{_format_bound(low)}, {_format_bound(high)}{')' if high == _INF else ']'}"
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            raise ValueError(f"UAVAoIConfig.{name} must be an integer in {allowed}, got {value!r}")
    else:
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise ValueError(f"UAVAoIConfig.{name} must be a number in {allowed}, got {value!r}")
        if not math.isfinite(value):
            raise ValueError(f"UAVAoIConfig.{name} must be finite, in {allowed}, got {value!r}")
    too_low = value <= low if low_open else value < low
    if too_low or value > high:
        raise ValueError(f"UAVAoIConfig.{name} must be in {allowed}, got {value!r}")


MEMORY_FRACTION = 0.5
"""The share of this machine's memory the batched core's arrays may take
(:func:`check_core_memory`); the rest is the learner's (networks, replay buffer) and other
processes' (a benchmark's workers each build a core)."""

FALLBACK_MEMORY_BYTES = 16 * 2**30
"""The memory assumed where the machine's cannot be read (:func:`machine_memory_bytes`)."""


def core_memory_bytes(config: UAVAoIConfig, batch_size: int) -> int:
    """Estimated peak bytes of the numpy arrays of a batched core (``UAVAoIBatch``) of
    ``batch_size`` copies of ``config``, over its construction, reset and steps.

    A pure function of the sizes B, N, K and the reward mode, counting the arrays that grow
    with their products (measured with tracemalloc: within 2% from a few MB up); those of
    size ``B (N + K)`` are left out.

    - ``(B, N, K)``, 34 bytes an entry: the shadow AoI and buffers (int64 and float64, kept
      in every reward mode), a step's UAV-to-SN distances and the temporary of their
      computation or of the nearest-SN search (float64 each), and their boolean masks;
    - ``(B, N, N)``, 16 bytes an entry: the UAV separations and their temporary;
    - with ``reward_mode="difference"``, the N shadow worlds: the distances without each UAV
      ``(B, N, N, K)`` and their uplink (16 bytes an entry), or, after them, the separations
      without each UAV ``(B, N, N, N)`` and their collision mask (9 bytes an entry),
      whichever is larger.

    :param config: the scenario.
    :param batch_size: B, the copies stepped together (>= 1).
    """
    b, n, k = int(batch_size), config.num_uavs, config.num_sensors
    total = 34 * b * n * k + 16 * b * n * n
    if config.reward_mode == "difference":
        total += max(16 * b * n * n * k, 9 * b * n**3)
    return total


@functools.cache
def machine_memory_bytes() -> int | None:
    """This machine's physical memory, or its container's limit (cgroup v2 ``memory.max``)
    where that is lower; None where neither can be read. Read once per process."""
    known = []
    try:
        known.append(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, OSError, ValueError):
        pass  # no sysconf (Windows)
    try:
        # "max" (no limit) does not parse.
        known.append(int(Path("/sys/fs/cgroup/memory.max").read_text().split()[0]))
    except (OSError, ValueError, IndexError):
        pass
    known = [value for value in known if value > 0]
    return min(known) if known else None


class ScenarioTooLarge(ValueError):
    """A batched core whose arrays would not fit in this machine's memory
    (:func:`check_core_memory`)."""


def check_core_memory(
    config: UAVAoIConfig, batch_size: int, memory_bytes: int | None = None
) -> None:
    """Refuse a batched core whose arrays (:func:`core_memory_bytes`) would take more than
    :data:`MEMORY_FRACTION` of the machine's memory, before any is allocated: a scenario
    inside every field's bounds can still be too big for the machine (N = 10,000 UAVs and
    K = 100,000 SNs need 33 GiB for one copy).

    :param config: the scenario.
    :param batch_size: B, the copies stepped together.
    :param memory_bytes: the memory to compare with (default: :func:`machine_memory_bytes`,
        else :data:`FALLBACK_MEMORY_BYTES`).
    :raises ScenarioTooLarge: one line with the estimate, the limit and what to change.
    """
    needed = core_memory_bytes(config, batch_size)
    memory = memory_bytes if memory_bytes is not None else machine_memory_bytes()
    where = "this machine's"
    if memory is None:
        memory, where = FALLBACK_MEMORY_BYTES, "an assumed (this machine's is unknown)"
    limit = MEMORY_FRACTION * memory
    if needed <= limit:
        return
    gib = 2**30
    count, verb = ("1 copy", "needs") if batch_size == 1 else (f"{batch_size:,} copies", "need")
    fewer = ", or step fewer copies at once" if batch_size > 1 else ""
    if config.reward_mode == "difference":
        fewer += ", or reward_mode 'team' (the difference rewards' shadow worlds hold N x N x K)"
    raise ScenarioTooLarge(
        f"the scenario is too big for {where} memory: {count} of N={config.num_uavs:,} UAVs "
        f"and K={config.num_sensors:,} SNs ({config.reward_mode} rewards) {verb} an estimated "
        f"{needed / gib:,.1f} GiB of arrays, more than {MEMORY_FRACTION:.0%} of its "
        f"{memory / gib:,.1f} GiB ({limit / gib:,.1f} GiB): lower num_uavs or num_sensors{fewer}"
    )
