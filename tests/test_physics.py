"""Hand-computed checks of every formula of the system model (paper section II, issue 2 §1).

Expected values are derived here with ``math`` from the paper's formulas and the defaults, never
by calling the function under test; the env-level tests place UAVs and SNs through
``reset(options=...)`` and switch the wind off so every number is deterministic.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from sb3_uav.envs import UAVAoIBatch, UAVAoIConfig, physics, uav_aoi_v0

# The paper's section IV channel and our defaults (W = 1 MHz, Al-Hourani urban a, b).
ALTITUDE_M = 100.0
BANDWIDTH_HZ = 1.0e6
TX_POWER_W = 0.5  # 500 mW
NOISE_W = 1.0e-13  # -100 dBm = 1e-10 mW
MU_LOS = 10.0 ** (-3.0 / 10.0)
MU_NLOS = 10.0 ** (-23.0 / 10.0)
LOS_A, LOS_B = 9.61, 0.16
SPEED_RATIO_SQ = (40.0 / 200.0) ** 2  # (V_max / U_tip)^2 = 0.04
MIN_ENERGY = 1.0 / (1.0 + 3.0 * SPEED_RATIO_SQ)  # hovering: 1 / 1.12


def hand_gain(horizontal_m: float) -> float:
    """h = d^-2 (P_LoS mu_LoS + (1 - P_LoS) mu_NLoS), theta = atan(H / horizontal) in degrees."""
    theta_deg = 90.0 if horizontal_m == 0 else math.degrees(math.atan(ALTITUDE_M / horizontal_m))
    p_los = 1.0 / (1.0 + LOS_A * math.exp(-LOS_B * (theta_deg - LOS_A)))
    return (p_los * MU_LOS + (1.0 - p_los) * MU_NLOS) / (horizontal_m**2 + ALTITUDE_M**2)


def hand_rate_bps(horizontal_m: float, num_active: int) -> float:
    """Eq. (1): R = W / |K_t| log2(1 + P h / sigma^2)."""
    snr = TX_POWER_W * hand_gain(horizontal_m) / NOISE_W
    return BANDWIDTH_HZ / num_active * math.log2(1.0 + snr)


def placed_env(uavs, sensors, **overrides):
    """A windless ParallelEnv reset with the given UAV and SN positions (metres)."""
    overrides.setdefault("wind_std_mps", 0.0)
    env = uav_aoi_v0.parallel_env(num_uavs=len(uavs), num_sensors=len(sensors), **overrides)
    env.reset(seed=0, options={"uav_positions": uavs, "sensor_positions": sensors})
    return env


def hover(env) -> np.ndarray:
    return np.zeros((env.config.num_uavs, 2))


# -- units -----------------------------------------------------------------------------------
def test_db_and_dbm_conversions():
    assert physics.db_to_linear(-3.0) == pytest.approx(0.501187, rel=1e-6)
    assert physics.db_to_linear(-23.0) == pytest.approx(0.00501187, rel=1e-6)
    assert physics.dbm_to_w(-100.0) == pytest.approx(1e-13, rel=1e-12)
    assert physics.dbm_to_w(30.0) == pytest.approx(1.0)


# -- channel and rate, eq. (1) ---------------------------------------------------------------
def test_elevation_angle_directly_below_at_radius_and_at_45_degrees():
    theta = physics.elevation_angle_deg(np.array([0.0, 20.0, 100.0]), ALTITUDE_M)
    np.testing.assert_allclose(theta, [90.0, math.degrees(math.atan(5.0)), 45.0], rtol=1e-12)
    assert theta[1] == pytest.approx(78.690068, abs=1e-6)


def test_los_probability_matches_al_hourani_sigmoid():
    p_below = 1.0 / (1.0 + 9.61 * math.exp(-0.16 * (90.0 - 9.61)))
    p_45 = 1.0 / (1.0 + 9.61 * math.exp(-0.16 * (45.0 - 9.61)))
    got = physics.los_probability(np.array([90.0, 45.0]), LOS_A, LOS_B)
    np.testing.assert_allclose(got, [p_below, p_45], rtol=1e-12)
    assert p_below == pytest.approx(0.999975, abs=1e-6)
    # At theta = a the sigmoid is exactly 1 / (1 + a).
    assert physics.los_probability(np.array(LOS_A), LOS_A, LOS_B) == pytest.approx(1 / 10.61)


@pytest.mark.parametrize("horizontal_m", [0.0, 20.0, 75.0])
def test_channel_gain(horizontal_m):
    got = physics.channel_gain(np.array(horizontal_m), ALTITUDE_M, 2.0, -3.0, -23.0, LOS_A, LOS_B)
    assert got == pytest.approx(hand_gain(horizontal_m), rel=1e-12)


def test_channel_gain_known_values():
    # d^-2 = 1e-4 directly below and the link is almost surely LoS: h ~ 1e-4 * 10^-0.3.
    assert hand_gain(0.0) == pytest.approx(1e-4 * (0.99997507 * MU_LOS + 2.493e-5 * MU_NLOS))
    assert hand_gain(0.0) == pytest.approx(5.01175e-05, rel=1e-5)
    assert hand_gain(20.0) == pytest.approx(4.81838e-05, rel=1e-5)


def test_tdma_rate_single_and_two_active():
    gain = np.array([hand_gain(0.0), hand_gain(20.0), hand_gain(50.0)])
    one = physics.tdma_rate_bps(gain, np.array([True, False, False]), 1e6, 0.5, 1e-13)
    assert one[0] == pytest.approx(hand_rate_bps(0.0, 1), rel=1e-12)
    assert one[1] == 0.0 and one[2] == 0.0
    two = physics.tdma_rate_bps(gain, np.array([True, True, False]), 1e6, 0.5, 1e-13)
    assert two[0] == pytest.approx(one[0] / 2, rel=1e-12)
    assert two[1] == pytest.approx(hand_rate_bps(20.0, 2), rel=1e-12)
    # The figures quoted in docs/environment.md.
    assert hand_rate_bps(0.0, 1) == pytest.approx(27.901e6, rel=1e-4)
    assert hand_rate_bps(20.0, 1) == pytest.approx(27.844e6, rel=1e-4)


@pytest.mark.parametrize("horizontal_m", [0.0, 20.0])
def test_env_rate_of_a_lone_sn(horizontal_m):
    env = placed_env([[100.0, 100.0]], [[100.0 + horizontal_m, 100.0]])
    _, _, _, info = env.step_joint(hover(env))
    assert info["active"].tolist() == [True]
    assert info["rate_bps"][0] == pytest.approx(hand_rate_bps(horizontal_m, 1), rel=1e-9)


def test_env_rate_halves_with_two_active_sns_and_is_zero_outside_the_radius():
    sensors = [[100.0, 100.0], [120.0, 100.0], [100.0, 120.5]]
    env = placed_env([[100.0, 100.0]], sensors)
    _, _, _, info = env.step_joint(hover(env))
    assert info["active"].tolist() == [True, True, False]
    np.testing.assert_allclose(
        info["rate_bps"], [hand_rate_bps(0.0, 2), hand_rate_bps(20.0, 2), 0.0], rtol=1e-9
    )


def test_active_sns_are_counted_over_all_uavs():
    # |K_t| counts every active SN, whichever UAV serves it: two UAVs, one SN below each.
    env = placed_env([[30.0, 30.0], [170.0, 170.0]], [[30.0, 30.0], [170.0, 170.0]])
    _, _, _, info = env.step_joint(hover(env))
    np.testing.assert_allclose(info["rate_bps"], [hand_rate_bps(0.0, 2)] * 2, rtol=1e-9)
    assert info["serving_uav"].tolist() == [0, 1]


# -- association -----------------------------------------------------------------------------
def test_nearest_uav_tie_goes_to_the_lowest_index():
    distance = np.array([[10.0, 3.0], [10.0, 3.0], [12.0, 2.0]])  # (N = 3, K = 2)
    serving, nearest, active = physics.associate(distance, comm_radius_m=5.0)
    assert serving.tolist() == [0, 2]
    assert nearest.tolist() == [10.0, 2.0]
    assert active.tolist() == [False, True]


def test_env_tie_between_two_uavs_is_served_by_uav_0():
    # The SN is 10 m from both UAVs (UAV 0 to its right, UAV 1 to its left).
    env = placed_env([[110.0, 100.0], [90.0, 100.0]], [[100.0, 100.0]])
    _, _, _, info = env.step_joint(hover(env))
    assert info["serving_uav"].tolist() == [0]
    assert info["served"].tolist() == [1, 0]


def test_sn_exactly_at_the_radius_is_active():
    env = placed_env([[100.0, 100.0]], [[100.0, 120.0], [100.0, 79.9]])
    _, _, _, info = env.step_joint(hover(env))
    assert info["active"].tolist() == [True, False]
    assert info["serving_uav"].tolist() == [0, -1]


# -- AoI and partial transmission, eq. (2) ---------------------------------------------------
def test_aoi_under_a_hovering_uav_vs_an_uncovered_sn():
    # Default S = 20 Mbit < 27.9 Mbit/s: the covered SN completes every slot.
    env = placed_env([[50.0, 50.0]], [[50.0, 50.0], [180.0, 180.0]])
    assert env.aoi.tolist() == [1, 1]
    for t in range(1, 6):
        _, _, _, info = env.step_joint(hover(env))
        assert env.aoi.tolist() == [1, 1 + t]
        assert info["completed"].tolist() == [True, False]
        assert env.remaining_bits.tolist() == [2.0e7, 2.0e7]
        assert info["mean_aoi"] == pytest.approx((1 + 1 + t) / 2)


@pytest.mark.parametrize("slots_needed", [2, 3])
def test_partial_transmission_over_several_slots(slots_needed):
    rate = hand_rate_bps(0.0, 1)
    data_bits = (slots_needed - 0.5) * rate  # completes in the middle of the last slot
    env = placed_env([[100.0, 100.0]], [[100.0, 100.0]], data_size_bits=data_bits)
    expected_aoi = [*range(2, slots_needed + 1), 1] * 2
    expected_bits = [data_bits - j * rate for j in range(1, slots_needed)] + [data_bits]
    expected_bits = expected_bits * 2
    for aoi, bits in zip(expected_aoi, expected_bits, strict=True):
        _, _, _, info = env.step_joint(hover(env))
        assert env.aoi.tolist() == [aoi]
        assert env.remaining_bits[0] == pytest.approx(bits, rel=1e-9)
        assert info["completed"].tolist() == [aoi == 1]
        assert info["served"].tolist() == [int(aoi == 1)]


def test_inactive_sn_keeps_its_partial_data():
    rate = hand_rate_bps(0.0, 1)
    env = placed_env([[100.0, 100.0]], [[100.0, 100.0]], data_size_bits=2.5 * rate)
    env.step_joint(hover(env))
    # Fly away at full speed (40 m/s): the SN is out of range and its buffer stays put.
    env.step_joint(np.array([[1.0, 0.0]]))
    assert env.aoi.tolist() == [3]
    assert env.remaining_bits[0] == pytest.approx(1.5 * rate, rel=1e-9)


def test_transmit_formula_directly():
    remaining, aoi, completed = physics.transmit(
        remaining_bits=np.array([10.0, 10.0, 10.0, 4.0]),
        aoi_slots=np.array([3, 5, 7, 2]),
        rate_bps=np.array([10.0, 4.0, 0.0, 2.0]),
        active=np.array([True, True, False, True]),
        slot_s=2.0,
        data_size_bits=10.0,
    )
    # Sent per slot R * delta: 20 (completes), 8 (partial), inactive, 4 (exactly fits).
    assert remaining.tolist() == [10.0, 2.0, 10.0, 10.0]
    assert aoi.tolist() == [1, 6, 8, 1]
    assert completed.tolist() == [True, False, False, True]


# -- motion and energy -----------------------------------------------------------------------
@pytest.mark.parametrize(
    ("action", "speed"),
    [([0.0, 0.0], 0.0), ([0.3, -0.4], 0.5), ([0.6, 0.8], 1.0), ([3.0, 4.0], 1.0)],
)
def test_energy_and_move_for_a_commanded_speed(action, speed):
    env = placed_env([[100.0, 100.0]], [[0.0, 0.0]])
    _, _, _, info = env.step_joint(np.array([action]))
    expected = (1.0 + 3.0 * speed**2 * SPEED_RATIO_SQ) / (1.0 + 3.0 * SPEED_RATIO_SQ)
    assert info["energy"][0] == pytest.approx(expected, rel=1e-12)
    # [3, 4] is projected onto the unit circle, [0.6, 0.8]: a 40 m move along it.
    direction = np.asarray(action) / max(1.0, math.hypot(*action))
    np.testing.assert_allclose(env.uav_positions[0], 100.0 + 40.0 * direction, atol=1e-9)


def test_energy_known_values():
    assert MIN_ENERGY == pytest.approx(0.8928571428571428)
    velocities = np.array([[0.0, 0.0], [0.5, 0.0], [0.0, -1.0]])
    got = physics.normalised_energy(velocities, SPEED_RATIO_SQ)
    np.testing.assert_allclose(got, [1 / 1.12, 1.03 / 1.12, 1.0], rtol=1e-12)
    config = UAVAoIConfig()
    assert config.max_energy_j == pytest.approx(580.0 * 1.12)
    assert config.min_energy_fraction == pytest.approx(1 / 1.12)


def test_projection_keeps_heading_and_leaves_the_disc_alone():
    got = physics.project_to_unit_disc(np.array([[3.0, 4.0], [0.3, -0.4], [-2.0, 0.0]]))
    np.testing.assert_allclose(got, [[0.6, 0.8], [0.3, -0.4], [-1.0, 0.0]], rtol=1e-12)


LARGEST = float(np.finfo(np.float64).max)
any_finite = st.floats(-LARGEST, LARGEST, allow_nan=False, allow_infinity=False)
huge = st.floats(1e150, LARGEST) | st.floats(-LARGEST, -1e150)


def unit_vectors(actions: np.ndarray) -> np.ndarray:
    """``a / ||a||`` per row, computed without overflow: rows scaled by their max |component|."""
    peak = np.abs(actions).max(axis=-1, keepdims=True)
    scaled = actions / np.where(peak > 0, peak, 1.0)
    return scaled / np.linalg.norm(scaled, axis=-1, keepdims=True)


@settings(max_examples=300, deadline=None, derandomize=True, database=None)
@given(
    arrays(np.float64, st.tuples(st.integers(1, 6), st.just(2)), elements=any_finite),
    st.booleans(),
)
def test_projection_of_any_finite_action_keeps_its_direction(actions, with_peak):
    # Before: a component above ~1.3e154 overflowed x*x, the norm became inf and the action 0.
    peak = float(np.abs(actions).max()) if with_peak else None  # what the core passes
    got = physics.project_to_unit_disc(actions, max_abs=peak)
    assert got.shape == actions.shape and np.all(np.isfinite(got))
    with np.errstate(over="ignore"):  # inf only above the largest float
        norm = np.hypot(actions[:, 0], actions[:, 1])
    assert np.all(np.hypot(got[:, 0], got[:, 1]) <= 1.0 + 1e-15)
    inside = norm <= 1.0 - 1e-12
    np.testing.assert_array_equal(got[inside], actions[inside])  # left alone, bit for bit
    outside = norm > 1.0
    np.testing.assert_allclose(got[outside], unit_vectors(actions[outside]), rtol=1e-12, atol=1e-15)


@settings(max_examples=100, deadline=None, derandomize=True, database=None)
@given(huge, any_finite)
def test_a_huge_action_is_its_unit_vector(big, other):
    actions = np.array([[big, other], [other, big]])
    got = physics.project_to_unit_disc(actions)
    np.testing.assert_allclose(got, unit_vectors(actions), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(np.hypot(got[:, 0], got[:, 1]), 1.0, rtol=1e-15)


@pytest.mark.parametrize(
    ("action", "direction"),
    [
        ([1e155, 0.0], [1.0, 0.0]),
        ([-1e300, 1e300], [-math.sqrt(0.5), math.sqrt(0.5)]),
        ([LARGEST, LARGEST], [math.sqrt(0.5), math.sqrt(0.5)]),
        ([0.0, -LARGEST], [0.0, -1.0]),
    ],
)
def test_huge_finite_action_flies_at_full_speed(action, direction):
    # Before: the UAV hovered at [100, 100], charged the hover energy.
    env = placed_env([[100.0, 100.0]], [[0.0, 0.0]])
    _, _, _, info = env.step_joint(np.array([action]))
    np.testing.assert_allclose(env.uav_positions[0], 100.0 + 40.0 * np.array(direction), atol=1e-9)
    assert info["energy"][0] == pytest.approx(1.0, rel=1e-12)


def test_positions_are_clipped_to_the_area():
    env = placed_env([[199.0, 1.0], [5.0, 150.0]], [[100.0, 100.0]])
    env.step_joint(np.array([[1.0, -1.0], [-1.0, 0.0]]))
    np.testing.assert_allclose(env.uav_positions, [[200.0, 0.0], [0.0, 150.0]], atol=1e-12)


def test_wind_moves_the_uav_but_not_its_energy():
    env = placed_env([[100.0, 100.0]], [[0.0, 0.0]], wind_std_mps=2.0)
    start = env.uav_positions.copy()
    _, _, _, info = env.step_joint(hover(env))
    assert not np.allclose(env.uav_positions, start)
    # One slot of N(0, 2^2) per axis is, with overwhelming probability, well under 20 m.
    assert np.abs(env.uav_positions - start).max() < 20.0
    assert info["energy"][0] == pytest.approx(MIN_ENERGY, rel=1e-12)


def test_wind_is_reproducible_for_a_seed():
    moved = []
    for _ in range(2):
        env = placed_env([[100.0, 100.0]], [[0.0, 0.0]], wind_std_mps=1.0)
        env.step_joint(np.array([[0.5, 0.5]]))
        moved.append(env.uav_positions.copy())
    np.testing.assert_array_equal(moved[0], moved[1])


# -- collisions and reward -------------------------------------------------------------------
def test_collisions_are_strictly_closer_than_the_distance():
    positions = np.array([[0.0, 0.0], [4.0, 0.0], [9.0, 0.0], [50.0, 50.0]])
    assert physics.collisions(positions, 5.0).tolist() == [True, True, False, False]
    assert physics.collisions(positions, 4.0).tolist() == [False, False, False, False]
    assert physics.collisions(positions[:1], 5.0).tolist() == [False]


def test_team_reward_hand_built_case_with_collision():
    # Two UAVs 1 m apart (collision distance 5 m); SN 0 below UAV 0, SN 1 far from both.
    env = placed_env(
        [[50.0, 50.0], [51.0, 50.0]],
        [[50.0, 50.0], [180.0, 180.0]],
        collision_distance_m=5.0,
        aoi_weight=0.5,
        collision_penalty=1.0,
    )
    _, rewards, terminations, truncations, infos = env.step(
        {"uav_0": np.zeros(2), "uav_1": np.zeros(2)}
    )
    mean_aoi = (1 + 2) / 2  # SN 0 delivered (AoI 1), SN 1 waited (AoI 2)
    energy_sum = 2 * MIN_ENERGY
    expected = -(0.5 * mean_aoi + 0.5 * energy_sum) - 1.0 * 2
    assert rewards == {"uav_0": pytest.approx(expected), "uav_1": pytest.approx(expected)}
    assert infos["uav_0"] == {
        "mean_aoi": pytest.approx(1.5),
        "energy": pytest.approx(MIN_ENERGY),
        "collided": True,
        "served": 1,
        "active_sensors": 1,
        "team_reward": pytest.approx(expected),
    }
    assert infos["uav_1"]["served"] == 0 and infos["uav_1"]["collided"] is True
    assert not any(terminations.values()) and not any(truncations.values())


def test_difference_reward_hand_built_case():
    # UAV 0 hovers above SN 0, UAV 1 far from both SNs. Without UAV 0, SN 0 is not served (AoI
    # 2 instead of 1); without UAV 1 nothing changes. Each UAV also pays its own energy.
    env = placed_env(
        [[50.0, 50.0], [150.0, 150.0]],
        [[50.0, 50.0], [180.0, 20.0]],
        aoi_weight=0.5,
        reward_mode="difference",
    )
    _, rewards, _, _, infos = env.step({"uav_0": np.zeros(2), "uav_1": np.zeros(2)})
    team = -(0.5 * (1 + 2) / 2 + 0.5 * 2 * MIN_ENERGY)
    assert infos["uav_0"]["team_reward"] == pytest.approx(team)
    assert rewards["uav_0"] == pytest.approx(0.5 * ((2 + 2) / 2 - 1.5) - 0.5 * MIN_ENERGY)
    assert rewards["uav_1"] == pytest.approx(-0.5 * MIN_ENERGY)
    # The shadow world without UAV 0 keeps its own AoI over the episode: SN 0 stays unserved.
    _, rewards, _, _, _ = env.step({"uav_0": np.zeros(2), "uav_1": np.zeros(2)})
    assert rewards["uav_0"] == pytest.approx(0.5 * ((3 + 3) / 2 - (1 + 3) / 2) - 0.5 * MIN_ENERGY)


def test_difference_reward_counts_the_collisions_a_uav_causes():
    # UAVs 0 and 1 collide, UAV 2 is far away: removing 0 (or 1) removes both collisions.
    core = UAVAoIBatch(
        UAVAoIConfig(num_uavs=3, num_sensors=1, wind_std_mps=0.0, reward_mode="difference"),
        num_envs=1,
    )
    core.reset(
        options={
            "uav_positions": [[50.0, 50.0], [51.0, 50.0], [150.0, 150.0]],
            "sensor_positions": [[10.0, 190.0]],
        }
    )
    _, team, _, info = core.step(np.zeros((1, 3, 2)))
    energy = (1 - 0.5) * MIN_ENERGY
    np.testing.assert_allclose(info["agent_reward"][0], [-2 - energy, -2 - energy, -energy])
    # The team reward is unchanged by the reward mode.
    assert team[0] == pytest.approx(-(0.5 * 2 + 0.5 * 3 * MIN_ENERGY) - 2)


def test_team_reward_formula_directly():
    reward = physics.team_reward(
        aoi_slots=np.array([[1, 2, 3, 6]]),
        energy_fraction=np.array([[1.0, 0.5, 0.25]]),
        collided=np.array([[True, False, True]]),
        aoi_weight=0.25,
        collision_penalty=2.0,
    )
    assert reward.tolist() == [pytest.approx(-(0.25 * 3.0 + 0.75 * 1.75) - 4.0)]
