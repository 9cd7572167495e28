"""Invariants of the simulator over random valid configs and random (also out-of-range) actions.

Each example plays one short episode of the PettingZoo view (over the B = 1 core) or of a small
batch and checks every step: AoI >= 1 and either +1 or reset to 1, the association rule, the
area, the energy range, the observation Box, the served counts and the reward formula.
"""

from __future__ import annotations

import warnings

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from sb3_uav.envs import UAVAoIBatch, UAVAoIConfig, uav_aoi_v0
from sb3_uav.envs.config import _RANGES
from sb3_uav.envs.physics import pairwise_distance_m

MAX_STEPS = 6
# Derandomised and without an example database: the same examples on every run and machine.
DETERMINISTIC = {
    "deadline": None,
    "derandomize": True,
    "database": None,
    "suppress_health_check": [HealthCheck.too_slow],
}
finite = st.floats(-3.0, 3.0, allow_nan=False, allow_infinity=False, width=32)


@st.composite
def configs(draw) -> UAVAoIConfig:
    area = draw(st.floats(5.0, 500.0))
    return UAVAoIConfig(
        area_size_m=area,
        num_uavs=draw(st.integers(1, 6)),
        num_sensors=draw(st.integers(1, 12)),
        altitude_m=draw(st.floats(5.0, 200.0)),
        comm_radius_m=draw(st.floats(0.5, area)),
        max_speed_mps=draw(st.floats(0.5, 60.0)),
        bandwidth_hz=draw(st.floats(1e4, 1e7)),
        data_size_bits=draw(st.floats(1e4, 1e8)),
        aoi_weight=draw(st.floats(0.0, 1.0)),
        collision_distance_m=draw(st.floats(0.0, area / 2)),
        collision_penalty=draw(st.floats(0.0, 5.0)),
        wind_std_mps=draw(st.sampled_from([0.0, 0.5, 3.0])),
        episode_length=draw(st.integers(1, MAX_STEPS)),
        observed_sensors=draw(st.integers(1, 4)),
        observed_uavs=draw(st.integers(0, 3)),
    )


@st.composite
def scenarios(draw) -> tuple[UAVAoIConfig, np.ndarray, int]:
    config = draw(configs())
    actions = draw(arrays(np.float64, (config.episode_length, config.num_uavs, 2), elements=finite))
    return config, actions, draw(st.integers(0, 2**16))


def check_step(config, before_aoi, info, reward, uavs, sensors):
    """Every per-step invariant for one env; ``info`` holds that env's core arrays."""
    aoi = info["aoi"]
    assert aoi.min() >= 1
    assert np.all((aoi == before_aoi + 1) | (aoi == 1))
    assert np.array_equal(aoi == 1, info["completed"])
    assert np.all(info["completed"] <= info["active"])

    assert np.all((uavs >= 0.0) & (uavs <= config.area_size_m))

    distance = pairwise_distance_m(uavs, sensors)  # (N, K)
    nearest = distance.min(axis=0)
    active = info["active"]
    assert np.array_equal(active, nearest <= config.comm_radius_m)
    serving = info["serving_uav"]
    assert np.all(serving[~active] == -1)
    # The one serving UAV of an active SN is the nearest one (lowest index among ties) and lies
    # within the radius.
    first_nearest = np.argmax(distance == nearest, axis=0)
    assert np.array_equal(serving[active], first_nearest[active])
    served_by = serving[None, :] == np.arange(config.num_uavs)[:, None]
    assert served_by.sum(axis=0).max() <= 1
    assert np.all(distance[served_by] <= config.comm_radius_m)
    assert np.all(info["rate_bps"][active] > 0) and np.all(info["rate_bps"][~active] == 0)

    assert np.array_equal(info["served"], (served_by & info["completed"]).sum(axis=1))
    assert info["served"].sum() == info["completed"].sum()

    energy = info["energy"]
    assert np.all(energy >= config.min_energy_fraction - 1e-12)
    assert np.all(energy <= 1.0 + 1e-12)

    expected = (
        -(config.aoi_weight * aoi.mean() + (1 - config.aoi_weight) * energy.sum())
        - config.collision_penalty * info["collided"].sum()
    )
    assert np.isclose(reward, expected, rtol=1e-12, atol=1e-12)


@settings(max_examples=300, **DETERMINISTIC)
@given(scenarios())
def test_parallel_env_invariants(scenario):
    config, actions, seed = scenario
    env = uav_aoi_v0.parallel_env(config)
    observations, _ = env.reset(seed=seed)
    space = env.observation_space("uav_0")
    assert all(space.contains(o) for o in observations.values())
    assert np.all(env.aoi == 1) and np.all(env.remaining_bits == config.data_size_bits)
    for t, joint in enumerate(actions):
        before_aoi = env.aoi.copy()
        observations, reward, truncated, info = env.step_joint(joint)
        assert truncated == (t == config.episode_length - 1)
        check_step(config, before_aoi, info, reward, env.uav_positions, env.sensor_positions)
        for n in range(config.num_uavs):
            assert space.contains(observations[n])
        bits = env.remaining_bits
        assert np.all((bits > 0) & (bits <= config.data_size_bits))
    assert env.agents == []


@settings(max_examples=100, **DETERMINISTIC)
@given(scenarios(), st.integers(1, 4))
def test_batched_core_invariants(scenario, batch_size):
    config, actions, seed = scenario
    core = UAVAoIBatch(config, num_envs=batch_size)
    obs = core.reset(seed=seed)
    low, high = core.observation_low, core.observation_high
    rng = np.random.default_rng(seed)
    for t in range(config.episode_length):
        # Each env gets its own actions: the drawn ones scaled by a per-env factor in [0, 2].
        joint = actions[t][None] * rng.uniform(0.0, 2.0, (batch_size, 1, 1))
        before_aoi = core.aoi_slots.copy()
        obs, rewards, truncated, info = core.step(joint)
        assert obs.dtype == np.float32 and np.all((obs >= low) & (obs <= high))
        assert truncated.tolist() == [t == config.episode_length - 1] * batch_size
        for b in range(batch_size):
            check_step(
                config,
                before_aoi[b],
                {key: value[b] for key, value in info.items()},
                rewards[b],
                core.uav_positions_m[b],
                core.sensor_positions_m[b],
            )


# -- configs from the whole valid ranges ------------------------------------------------------
def _whole_range(name: str) -> st.SearchStrategy[float]:
    """Any valid value of a float field: its bounds, and floats of every magnitude between."""
    _, low, high, low_open = _RANGES[name]
    bounds = [high] if low_open else [low, high]
    return st.one_of(st.sampled_from(bounds), st.floats(low, high, exclude_min=low_open))


PHYSICAL_FIELDS = [name for name, (kind, *_) in _RANGES.items() if kind == "float"]
# Finite actions of any size, out-of-disc and huge ones included (they are projected).
any_finite = st.floats(allow_nan=False, allow_infinity=False)


@st.composite
def whole_range_scenarios(draw) -> tuple[UAVAoIConfig, np.ndarray, int]:
    values = {name: draw(_whole_range(name)) for name in PHYSICAL_FIELDS}
    config = UAVAoIConfig(
        **values,
        num_uavs=draw(st.integers(1, 4)),
        num_sensors=draw(st.integers(1, 6)),
        episode_length=draw(st.sampled_from([1, 3, 1_000_000])),
        observed_sensors=draw(st.integers(1, 1_000)),
        observed_uavs=draw(st.integers(0, 1_000)),
        reward_mode=draw(st.sampled_from(["team", "difference"])),
    )
    slots = min(config.episode_length, 3)
    actions = draw(arrays(np.float64, (slots, 2, config.num_uavs, 2), elements=any_finite))
    return config, actions, draw(st.integers(0, 2**16))


@settings(max_examples=200, **DETERMINISTIC)
@given(whole_range_scenarios())
def test_any_valid_config_steps_to_finite_values_inside_the_area(scenario):
    # Before the physical fields were bounded, max_speed_mps=1e200 or rotor_tip_speed_mps=1e-200
    # raised OverflowError at the first step and bandwidth_hz=1e308 put inf into the rates.
    config, actions, seed = scenario
    core = UAVAoIBatch(config, num_envs=2)
    low, high = core.observation_low, core.observation_high
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # no overflow or invalid value anywhere
        obs = core.reset(seed=seed)
        assert np.all((obs >= low) & (obs <= high))
        for joint in actions:
            obs, rewards, _, info = core.step(joint)
            assert obs.dtype == np.float32 and np.all((obs >= low) & (obs <= high))
            assert np.all(np.isfinite(rewards))
            for key, value in info.items():
                assert np.all(np.isfinite(value)), key
            positions = core.uav_positions_m
            assert np.all((positions >= 0.0) & (positions <= config.area_size_m))
            assert np.all(np.isfinite(core.remaining_bits)) and np.all(core.remaining_bits > 0)
            assert np.all((info["energy"] >= 0.0) & (info["energy"] <= 1.0 + 1e-12))


def test_a_second_episode_starts_from_clean_shadow_worlds():
    """State a reset should clear (the difference reward's shadow worlds): the second episode
    of a core equals the first episode of a fresh core reset with the same seed."""
    config = UAVAoIConfig(num_uavs=3, num_sensors=6, episode_length=6, reward_mode="difference")
    actions = np.random.default_rng(0).uniform(-1, 1, (2, config.episode_length, 4, 3, 2))
    used = UAVAoIBatch(config, num_envs=4)
    used.reset(seed=1)
    for t in range(config.episode_length):
        used.step(actions[0, t])
    fresh = UAVAoIBatch(config, num_envs=4)
    for core in (used, fresh):
        core.reset(seed=2)
    for t in range(config.episode_length):
        _, rewards_used, _, info_used = used.step(actions[1, t])
        _, rewards_fresh, _, info_fresh = fresh.step(actions[1, t])
        np.testing.assert_array_equal(rewards_used, rewards_fresh)
        np.testing.assert_array_equal(info_used["agent_reward"], info_fresh["agent_reward"])
