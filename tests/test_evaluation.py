"""evaluate_policy: hand-checked metrics, confidence intervals, seeding and input checks."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from envs import UAVAoIBatch, UAVAoIConfig
from sb3_uav.evaluation import (
    EVAL_SEED_OFFSET,
    METRICS,
    EvaluationResult,
    check_training_seed,
    confidence_half_width,
    evaluate_policy,
    evaluation_seed,
)
from sb3_uav.heuristics import GreedyPolicy, RandomPolicy


class Hover:
    """Every UAV hovers (zero action); counts its calls."""

    def __init__(self) -> None:
        self.calls = 0

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        self.calls += 1
        return np.zeros((observation.shape[0], 2), dtype=np.float32), None


def test_hand_checked_episode_of_a_hovering_uav():
    # A 1 m area keeps the lone UAV within 1.5 m of the lone SN: the SN is always active and
    # its rate, ~27.9 Mbit/s at H = 100 m, lies in [S/2, S) for S = 40 Mbit, so every upload
    # takes exactly two slots. AoI after each slot: 2, 1, 2, 1, ..., 2 (13 twos, 12 ones).
    config = UAVAoIConfig(
        area_size_m=1.0, num_uavs=1, num_sensors=1, wind_std_mps=0.0, data_size_bits=4.0e7
    )
    result = evaluate_policy(Hover(), config, n_episodes=3, seed=0)
    energy = config.min_energy_fraction
    np.testing.assert_allclose(result.mean_aoi, 38 / 25)
    np.testing.assert_allclose(result.mean_energy, energy)
    np.testing.assert_array_equal(result.collisions, 0)
    np.testing.assert_array_equal(result.served, 12)
    lam = config.aoi_weight
    np.testing.assert_allclose(result.episode_return, -(lam * 38 + (1 - lam) * 25 * energy))
    summary = result.summary()
    assert summary["mean_aoi"] == {"mean": pytest.approx(38 / 25), "ci95": pytest.approx(0.0)}


def test_collisions_count_uav_slots():
    # Two hovering UAVs 1 m apart (collision distance 5 m) collide in all 25 slots: 50.
    config = UAVAoIConfig(area_size_m=1.0, num_uavs=2, num_sensors=1, wind_std_mps=0.0)
    result = evaluate_policy(Hover(), config, n_episodes=2)
    np.testing.assert_array_equal(result.collisions, 2 * config.episode_length)


def test_confidence_half_width_by_hand():
    # n = 4, sample std sqrt(5/3), t_{0.975, 3} = 3.182446305284263 (t table).
    expected = 3.182446305284263 * math.sqrt(5.0 / 3.0) / math.sqrt(4.0)
    assert confidence_half_width(np.array([1.0, 2.0, 3.0, 4.0])) == pytest.approx(expected)
    assert math.isnan(confidence_half_width(np.array([1.0])))
    with pytest.raises(ValueError, match="confidence"):
        confidence_half_width(np.array([1.0, 2.0]), confidence=1.0)


def test_summary_and_json_dict():
    result = EvaluationResult(
        mean_aoi=[1.0, 2.0, 3.0, 4.0],
        mean_energy=[0.5] * 4,
        collisions=[0, 0, 1, 1],
        episode_return=[-1.0] * 4,
        served=[3, 3, 3, 3],
        seed=2,
    )
    summary = result.summary()
    assert set(summary) == set(METRICS)
    assert summary["mean_aoi"]["mean"] == pytest.approx(2.5)
    assert summary["mean_aoi"]["ci95"] == pytest.approx(confidence_half_width([1, 2, 3, 4]))
    assert summary["mean_energy"] == {"mean": 0.5, "ci95": 0.0}
    data = json.loads(json.dumps(result.to_dict()))
    assert data["n_episodes"] == 4 and data["seed"] == 2
    assert data["env_seed"] == EVAL_SEED_OFFSET + 2
    assert data["episodes"]["collisions"] == [0, 0, 1, 1]
    assert data["config"] == UAVAoIConfig().to_dict()
    with pytest.raises(ValueError):
        result.mean_aoi[0] = 9.0
    single = EvaluationResult([1.0], [1.0], [0], [-1.0], [0], seed=0).to_dict()
    assert single["summary"]["mean_aoi"]["ci95"] is None
    with pytest.raises(ValueError, match="same number"):
        EvaluationResult([1.0, 2.0], [1.0], [0], [-1.0], [0], seed=0)


def test_same_seed_same_results_and_seeds_differ():
    config = UAVAoIConfig()
    first = evaluate_policy(RandomPolicy(config, seed=1), config, n_episodes=4, seed=3)
    again = evaluate_policy(RandomPolicy(config, seed=1), config, n_episodes=4, seed=3)
    for name in METRICS:
        np.testing.assert_array_equal(getattr(first, name), getattr(again, name))
    other = evaluate_policy(RandomPolicy(config, seed=1), config, n_episodes=4, seed=4)
    assert not np.array_equal(first.mean_aoi, other.mean_aoi)


def test_layouts_come_from_the_offset_seed():
    config = UAVAoIConfig()
    result = evaluate_policy(GreedyPolicy(config), config, n_episodes=3, seed=5)
    core = UAVAoIBatch(config, num_envs=3)
    obs = core.reset(seed=EVAL_SEED_OFFSET + 5)
    aoi_sum = np.zeros(3)
    for _ in range(config.episode_length):
        actions, _ = GreedyPolicy(config).predict(obs.reshape(-1, obs.shape[-1]))
        obs, _, _, info = core.step(actions.reshape(3, config.num_uavs, 2))
        aoi_sum += info["aoi_mean"]
    np.testing.assert_allclose(result.mean_aoi, aoi_sum / config.episode_length)


def test_batches_are_chunked():
    config = UAVAoIConfig(num_uavs=2, num_sensors=3)
    hover = Hover()
    evaluate_policy(hover, config, n_episodes=5, max_envs_per_batch=2)
    assert hover.calls == 3 * config.episode_length
    result = evaluate_policy(GreedyPolicy(config), config, n_episodes=5, max_envs_per_batch=2)
    again = evaluate_policy(GreedyPolicy(config), config, n_episodes=5, max_envs_per_batch=2)
    assert result.n_episodes == 5
    np.testing.assert_array_equal(result.episode_return, again.episode_return)
    # Different layouts in every episode, including across chunks.
    assert np.unique(result.episode_return).size == 5


def test_observation_fn_feeds_the_policy():
    config = UAVAoIConfig()
    shapes = []

    def local(core):
        shapes.append(core.uav_positions_m.shape)
        return core.observe()

    default = evaluate_policy(GreedyPolicy(config), config, n_episodes=2)
    custom = evaluate_policy(GreedyPolicy(config), config, n_episodes=2, observation_fn=local)
    np.testing.assert_array_equal(default.mean_aoi, custom.mean_aoi)
    assert shapes == [(2, config.num_uavs, 2)] * config.episode_length
    with pytest.raises(ValueError, match="observation_fn must return"):
        evaluate_policy(Hover(), config, n_episodes=2, observation_fn=lambda core: np.zeros(3))


def test_seeds_are_disjoint_from_training_seeds():
    assert check_training_seed(0) == 0
    assert check_training_seed(EVAL_SEED_OFFSET - 1) == EVAL_SEED_OFFSET - 1
    for bad in (EVAL_SEED_OFFSET, -1, 1.5, True):
        with pytest.raises(ValueError, match="training seed"):
            check_training_seed(bad)
    assert evaluation_seed(0) == EVAL_SEED_OFFSET
    assert evaluation_seed(123) >= EVAL_SEED_OFFSET


def test_bad_arguments_raise():
    config = UAVAoIConfig()
    with pytest.raises(ValueError, match="n_episodes"):
        evaluate_policy(Hover(), config, n_episodes=0)
    with pytest.raises(ValueError, match="evaluation seed"):
        evaluate_policy(Hover(), config, n_episodes=1, seed=-1)
    with pytest.raises(ValueError, match="max_envs_per_batch"):
        evaluate_policy(Hover(), config, n_episodes=1, max_envs_per_batch=0)
    with pytest.raises(ValueError, match="config must be a UAVAoIConfig"):
        evaluate_policy(Hover(), config={"num_uavs": 2})

    class WrongShape:
        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            return np.zeros((1, 2)), None

    with pytest.raises(ValueError, match="expected \\(5, 2\\)"):
        evaluate_policy(WrongShape(), config, n_episodes=1)


def test_progress_bar_runs(capsys):
    evaluate_policy(Hover(), UAVAoIConfig(), n_episodes=1, progress_bar=True)
    assert "evaluate" in capsys.readouterr().err
