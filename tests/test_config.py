"""UAVAoIConfig: defaults, validation messages, immutability, dict round trip."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from sb3_uav.envs import UAVAoIConfig
from sb3_uav.envs.config import _RANGES, field_names

# (field, bad value, the allowed range the message must quote)
OUT_OF_RANGE = [
    ("num_uavs", 0, "[1, 10000]"),
    ("num_uavs", -3, "[1, 10000]"),
    ("num_sensors", 0, "[1, 100000]"),
    ("comm_radius_m", 0.0, "(0.0, 1e+07]"),
    ("comm_radius_m", -5.0, "(0.0, 1e+07]"),
    ("area_size_m", 0.0, "[0.001, 1e+06]"),
    ("altitude_m", -1.0, "[0.001, 100000.0]"),
    ("max_speed_mps", 0.0, "(0.0, 1000.0]"),
    ("slot_s", 0.0, "(0.0, 10000.0]"),
    ("bandwidth_hz", -1e6, "(0.0, 1e+12]"),
    ("data_size_bits", 0.0, "(0.0, 1e+15]"),
    ("aoi_weight", -0.01, "[0.0, 1.0]"),
    ("aoi_weight", 1.5, "[0.0, 1.0]"),
    ("los_loss_db", 3.0, "[-200.0, 0.0]"),
    ("path_loss_exponent", 0.0, "(0.0, 10.0]"),
    ("collision_distance_m", -1.0, "[0.0, 1e+07]"),
    ("collision_penalty", -1.0, "[0.0, 1e+06]"),
    ("wind_std_mps", -0.5, "[0.0, 1000.0]"),
    ("episode_length", 0, "[1, 1000000]"),
    ("observed_sensors", 0, "[1, 1000]"),
    ("observed_uavs", -1, "[0, 1000]"),
    # Finite values that passed before and overflowed at the first step (or warned): every
    # physical field now has a finite upper bound.
    ("max_speed_mps", 1e200, "(0.0, 1000.0]"),
    ("rotor_tip_speed_mps", 1e-200, "[1.0, 1000.0]"),
    ("rotor_tip_speed_mps", 0.5, "[1.0, 1000.0]"),
    ("bandwidth_hz", 1e308, "(0.0, 1e+12]"),
    ("area_size_m", 1e300, "[0.001, 1e+06]"),
    ("altitude_m", 1e-300, "[0.001, 100000.0]"),
    ("altitude_m", 2e5, "[0.001, 100000.0]"),
    ("blade_power_w", 1e300, "(0.0, 1e+07]"),
    ("slot_s", 1e300, "(0.0, 10000.0]"),
    ("data_size_bits", 1e300, "(0.0, 1e+15]"),
    ("tx_power_mw", 1e300, "(0.0, 1e+06]"),
    ("los_a", 500.0, "[0.0, 100.0]"),
    ("los_b", 50.0, "[0.0, 5.0]"),
    ("collision_penalty", 1e308, "[0.0, 1e+06]"),
    ("wind_std_mps", 1e300, "[0.0, 1000.0]"),
    ("comm_radius_m", 1e300, "(0.0, 1e+07]"),
    ("collision_distance_m", 1e300, "[0.0, 1e+07]"),
]


def test_defaults_are_the_paper_values_and_our_documented_choices():
    config = UAVAoIConfig()
    paper = {
        "area_size_m": 200.0,
        "num_uavs": 5,
        "num_sensors": 10,
        "altitude_m": 100.0,
        "comm_radius_m": 20.0,
        "max_speed_mps": 40.0,
        "rotor_tip_speed_mps": 200.0,
        "blade_power_w": 580.0,
        "slot_s": 1.0,
        "tx_power_mw": 500.0,
        "noise_power_dbm": -100.0,
        "path_loss_exponent": 2.0,
        "los_loss_db": -3.0,
        "nlos_loss_db": -23.0,
        "aoi_weight": 0.5,
        "collision_penalty": 1.0,
        "episode_length": 25,
        "observed_sensors": 2,
        "observed_uavs": 2,
        "uplink": "tdma",
        "energy_normalisation": "max",
        "energy_weight": 1.0,
        "energy_over_uavs": "sum",
    }
    ours = {
        "bandwidth_hz": 1.0e6,
        "data_size_bits": 2.0e7,
        "los_a": 9.61,
        "los_b": 0.16,
        "collision_distance_m": 5.0,
        "wind_std_mps": 1.0,
        "reward_mode": "team",
    }
    assert config.to_dict() == {**paper, **ours}


def test_reward_mode_must_be_a_known_choice():
    assert UAVAoIConfig(reward_mode="difference").reward_mode == "difference"
    with pytest.raises(ValueError, match=r"reward_mode must be one of \['team', 'difference'\]"):
        UAVAoIConfig(reward_mode="selfish")


@pytest.mark.parametrize(("field", "value", "allowed"), OUT_OF_RANGE)
def test_out_of_range_value_names_field_and_range(field, value, allowed):
    with pytest.raises(ValueError) as error:
        UAVAoIConfig(**{field: value})
    message = str(error.value)
    assert field in message and allowed in message and repr(value) in message
    with pytest.raises(ValueError, match=field):
        UAVAoIConfig().replace(**{field: value})


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("field", ["area_size_m", "aoi_weight", "noise_power_dbm", "wind_std_mps"])
def test_non_finite_float_is_rejected(field, value):
    with pytest.raises(ValueError, match=rf"{field} must be finite, in [\[(]"):
        UAVAoIConfig(**{field: value})


@pytest.mark.parametrize("field", ["num_uavs", "num_sensors", "episode_length", "observed_uavs"])
@pytest.mark.parametrize("value", [True, False, 2.0, 2.5, "3", None])
def test_int_field_rejects_bool_float_and_other_types(field, value):
    with pytest.raises(ValueError, match=rf"{field} must be an integer in \["):
        UAVAoIConfig(**{field: value})


@pytest.mark.parametrize("field", ["area_size_m", "comm_radius_m", "aoi_weight"])
@pytest.mark.parametrize("value", [True, "200", None, [1.0], 1 + 2j])
def test_float_field_rejects_bool_and_other_types(field, value):
    with pytest.raises(ValueError, match=rf"{field} must be a number in "):
        UAVAoIConfig(**{field: value})


def test_numpy_scalars_and_ints_for_floats_are_accepted():
    config = UAVAoIConfig(num_uavs=np.int64(3), area_size_m=np.float32(150.0), comm_radius_m=25)
    assert config.num_uavs == 3 and config.area_size_m == 150.0 and config.comm_radius_m == 25


def test_boundaries_are_inclusive_where_documented():
    UAVAoIConfig(aoi_weight=0.0)
    UAVAoIConfig(aoi_weight=1.0)
    UAVAoIConfig(collision_distance_m=0.0, wind_std_mps=0.0, observed_uavs=0)
    UAVAoIConfig(num_uavs=1, num_sensors=1, episode_length=1, observed_sensors=1)
    UAVAoIConfig(altitude_m=1e-3, rotor_tip_speed_mps=1.0, los_a=0.0, los_b=0.0)


def test_every_physical_field_has_a_finite_upper_bound():
    # A finite bound on every float field: a valid config cannot overflow a step (the
    # property test in tests/test_env_properties.py steps configs from the whole ranges).
    floats = {name: high for name, (kind, _, high, _) in _RANGES.items() if kind == "float"}
    assert set(floats) == {
        f for f in field_names() if isinstance(getattr(UAVAoIConfig(), f), float)
    }
    assert all(math.isfinite(high) for high in floats.values())
    UAVAoIConfig(**floats)
    fastest = UAVAoIConfig(max_speed_mps=1e3, rotor_tip_speed_mps=1.0, blade_power_w=1e7)
    assert fastest.speed_ratio_sq == pytest.approx(1e6) and math.isfinite(fastest.max_energy_j)


def test_unknown_field_in_replace_and_from_dict():
    with pytest.raises(ValueError, match=r"unknown UAVAoIConfig field\(s\) \['num_drones'\]"):
        UAVAoIConfig().replace(num_drones=3)
    with pytest.raises(ValueError, match=r"\['colour', 'speed'\].*valid fields.*num_uavs"):
        UAVAoIConfig.from_dict({"num_uavs": 3, "speed": 1.0, "colour": "red"})


def test_to_dict_from_dict_round_trip_through_json():
    config = UAVAoIConfig(num_uavs=7, aoi_weight=0.25, wind_std_mps=0.0, los_a=5.0)
    restored = UAVAoIConfig.from_dict(json.loads(json.dumps(config.to_dict())))
    assert restored == config
    assert list(config.to_dict()) == field_names()
    assert UAVAoIConfig.from_dict({}) == UAVAoIConfig()


def test_from_dict_validates_values():
    with pytest.raises(ValueError, match="num_sensors"):
        UAVAoIConfig.from_dict({"num_sensors": 0})


def test_replace_returns_a_new_validated_copy():
    base = UAVAoIConfig()
    changed = base.replace(num_uavs=3, comm_radius_m=30.0)
    assert (changed.num_uavs, changed.comm_radius_m) == (3, 30.0)
    assert base.num_uavs == 5
    assert base.replace() == base


def test_config_is_frozen_and_hashable():
    config = UAVAoIConfig()
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.num_uavs = 3  # type: ignore[misc]
    assert hash(config) == hash(UAVAoIConfig())


def test_derived_energy_quantities():
    config = UAVAoIConfig(max_speed_mps=20.0, rotor_tip_speed_mps=100.0, blade_power_w=100.0)
    assert config.speed_ratio_sq == pytest.approx(0.04)
    assert config.max_energy_j == pytest.approx(100.0 * 1.12 * 1.0)
    assert config.min_energy_fraction == pytest.approx(1.0 / 1.12)
