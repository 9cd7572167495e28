"""Random, greedy and auction baselines: hand-computed actions, invariants, predict shapes."""

from __future__ import annotations

import numpy as np
import pytest
from sb3_uav.envs import ObservationLayout, UAVAoIBatch, UAVAoIConfig
from sb3_uav.envs.observation import SENSOR_FEATURES, local_observations

from sb3_uav.baselines.heuristics import (
    AuctionPolicy,
    GreedyPolicy,
    RandomPolicy,
    make_heuristic,
)
from sb3_uav.evaluation import evaluate_on_heldout


def observe(config: UAVAoIConfig, uavs_m, sensors_m, aoi) -> np.ndarray:
    """Local observations ``(N, obs_dim)`` of one env with the given state."""
    return local_observations(
        np.asarray(uavs_m, dtype=np.float64)[None],
        np.asarray(sensors_m, dtype=np.float64)[None],
        np.asarray(aoi)[None],
        config,
    )[0]


def nearest_sensor(core: UAVAoIBatch, points_m: np.ndarray) -> np.ndarray:
    """Index ``(B, P)`` of the SN nearest to each point ``(B, P, 2)``."""
    gap = points_m[:, :, None, :] - core.sensor_positions_m[:, None, :, :]
    return np.linalg.norm(gap, axis=-1).argmin(axis=-1)


def test_heuristics_beat_random_on_mean_aoi():
    config = UAVAoIConfig()
    random_aoi = evaluate_on_heldout(RandomPolicy(config, seed=0), config, n_episodes=50).mean_aoi
    for policy in (GreedyPolicy(config), AuctionPolicy(config)):
        aoi = evaluate_on_heldout(policy, config, n_episodes=50, seed=0).mean_aoi
        assert aoi.mean() < random_aoi.mean(), type(policy).__name__


def test_greedy_heads_at_full_speed_to_the_nearest_sensor():
    config = UAVAoIConfig(num_uavs=1, num_sensors=2)
    # Nearest SN 50 m away along (30, 40): heading (0.6, 0.8); the other is 113 m away.
    obs = observe(config, [[100.0, 100.0]], [[20.0, 20.0], [130.0, 140.0]], [1, 1])
    action, state = GreedyPolicy(config).predict(obs[0])
    assert state is None
    np.testing.assert_allclose(action, [0.6, 0.8], atol=1e-6)
    assert np.linalg.norm(action) == pytest.approx(1.0, abs=1e-6)


def test_greedy_hovers_on_top_of_its_sensor():
    config = UAVAoIConfig(num_uavs=1, num_sensors=1)
    obs = observe(config, [[57.0, 91.0]], [[57.0, 91.0]], [3])
    action, _ = GreedyPolicy(config).predict(obs)
    np.testing.assert_array_equal(action, [[0.0, 0.0]])


def test_auction_gives_a_shared_sensor_to_one_uav_only():
    config = UAVAoIConfig(num_uavs=2, num_sensors=3)
    # SN A (80, 100) is the nearest SN of both UAVs and the stalest. UAV 1 is closer to it
    # (10 m against 40 m), so it bids more and wins A; UAV 0 falls back to its other SN, B.
    uavs = [[40.0, 100.0], [70.0, 100.0]]
    sensors = [[80.0, 100.0], [40.0, 160.0], [70.0, 20.0]]
    obs = observe(config, uavs, sensors, [20, 1, 1])
    actions, _ = AuctionPolicy(config).predict(obs)
    np.testing.assert_allclose(actions[1], [1.0, 0.0], atol=1e-6)  # UAV 1 -> A
    np.testing.assert_allclose(actions[0], [0.0, 1.0], atol=1e-6)  # UAV 0 -> B
    # Greedy sends both UAVs to A.
    greedy, _ = GreedyPolicy(config).predict(obs)
    np.testing.assert_allclose(greedy, [[1.0, 0.0], [1.0, 0.0]], atol=1e-6)


def test_auction_loser_with_only_claimed_sensors_hovers():
    config = UAVAoIConfig(num_uavs=3, num_sensors=2)
    # All three UAVs observe the same two SNs; UAVs 0 and 1 are nearest and win them.
    uavs = [[100.0, 100.0], [120.0, 100.0], [160.0, 100.0]]
    sensors = [[90.0, 100.0], [130.0, 100.0]]
    obs = observe(config, uavs, sensors, [5, 5])
    actions, _ = AuctionPolicy(config).predict(obs)
    np.testing.assert_allclose(actions, [[-1.0, 0.0], [1.0, 0.0], [0.0, 0.0]], atol=1e-6)


@pytest.mark.parametrize("num_sensors", [2, 10])
def test_auction_targets_are_distinct_sensors_along_episodes(num_sensors):
    config = UAVAoIConfig(num_uavs=5, num_sensors=num_sensors)
    core = UAVAoIBatch(config, num_envs=32)
    obs = core.reset(seed=0)
    policy = AuctionPolicy(config)
    sensors_slice = policy.layout.sensors_slice
    for _ in range(config.episode_length):
        offsets, won = policy.assign(obs.astype(np.float64))
        won_sensor = nearest_sensor(core, core.uav_positions_m + offsets * config.area_size_m)
        observed = obs[..., sensors_slice].reshape(*obs.shape[:2], -1, SENSOR_FEATURES)[..., 0:2]
        seen_m = core.uav_positions_m[:, :, None, :] + observed * config.area_size_m
        seen_sensor = nearest_sensor(core, seen_m.reshape(core.num_envs, -1, 2))
        seen_sensor = seen_sensor.reshape(*obs.shape[:2], -1)
        for env in range(core.num_envs):
            claimed = won_sensor[env][won[env]]
            assert len(set(claimed.tolist())) == claimed.size
            # A UAV wins nothing only when every SN it sees is claimed by another.
            for uav in np.flatnonzero(~won[env]):
                assert set(seen_sensor[env, uav].tolist()) <= set(claimed.tolist())
        actions, _ = policy.predict(obs.reshape(-1, obs.shape[-1]))
        obs, *_ = core.step(actions.reshape(core.num_envs, config.num_uavs, 2))


def test_auction_treats_env_copies_independently():
    config = UAVAoIConfig()
    obs = UAVAoIBatch(config, num_envs=3).reset(seed=1)
    policy = AuctionPolicy(config)
    together, _ = policy.predict(obs.reshape(-1, obs.shape[-1]))
    alone = np.concatenate([policy.predict(copy)[0] for copy in obs])
    np.testing.assert_array_equal(together, alone)


@pytest.mark.parametrize("name", ["random", "greedy", "auction"])
def test_predict_shapes_and_bounds(name):
    config = UAVAoIConfig()
    policy = make_heuristic(name, config, seed=0)
    core = UAVAoIBatch(config, num_envs=4)
    obs = core.reset(seed=0).reshape(-1, core.observation_size)
    actions, state = policy.predict(obs)
    assert state is None
    assert actions.shape == (20, 2) and actions.dtype == np.float32
    assert (np.abs(actions) <= 1.0).all()
    single, _ = policy.predict(obs[0])
    assert single.shape == (2,) and single.dtype == np.float32
    with pytest.raises(ValueError, match="observation must have shape"):
        policy.predict(obs[:, :-1])


def test_auction_needs_whole_env_copies():
    config = UAVAoIConfig()
    obs = UAVAoIBatch(config, num_envs=1).reset(seed=0)[0]
    with pytest.raises(ValueError, match="multiple of num_uavs = 5"):
        AuctionPolicy(config).predict(obs[:3])


def test_random_policy_is_reproducible_from_its_seed():
    config = UAVAoIConfig()
    obs = np.zeros((5, ObservationLayout.from_config(config).size), dtype=np.float32)
    first = RandomPolicy(config, seed=7).predict(obs)[0]
    again = RandomPolicy(config, seed=7).predict(obs)[0]
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, RandomPolicy(config, seed=8).predict(obs)[0])


def test_bad_arguments_raise():
    with pytest.raises(ValueError, match="distance_weight"):
        AuctionPolicy(UAVAoIConfig(), distance_weight=-1.0)
    with pytest.raises(ValueError, match="match_tolerance"):
        AuctionPolicy(UAVAoIConfig(), match_tolerance=0.0)
    with pytest.raises(ValueError, match="unknown heuristic policy 'ppo'"):
        make_heuristic("ppo")
    with pytest.raises(ValueError, match="config must be a UAVAoIConfig"):
        GreedyPolicy({"num_uavs": 3})
