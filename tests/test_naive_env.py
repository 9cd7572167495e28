"""The benchmark's naive loop env must do the same work as the batched core: same trajectory."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest
from sb3_uav.envs import UAVAoIBatch, UAVAoIConfig


def _load_naive_env():
    # perf/ is a folder of scripts, not an installed package: load the module by path.
    name = "perf_naive_env"
    if name not in sys.modules:
        path = Path(__file__).resolve().parents[1] / "perf" / "naive_env.py"
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name].NaiveUAVAoIEnv


NaiveUAVAoIEnv = _load_naive_env()


def _run_both(config: UAVAoIConfig, options: dict | None, actions: np.ndarray, seed: int = 0):
    """Step the core (B = 1) and the naive env from the same layout; yield both per step."""
    core = UAVAoIBatch(config, num_envs=1)
    core_obs = core.reset(seed=seed, options=options)
    naive = NaiveUAVAoIEnv(config)
    naive_obs = naive.reset(
        uav_positions=core.uav_positions_m[0].tolist(),
        sensor_positions=core.sensor_positions_m[0].tolist(),
    )
    np.testing.assert_allclose(np.asarray(naive_obs, dtype=np.float32), core_obs[0], atol=1e-6)
    for step_actions in actions:
        core_out = core.step(step_actions[None])
        naive_out = naive.step(step_actions.tolist())
        yield core, core_out, naive, naive_out


def _assert_same_step(core, core_out, naive, naive_out) -> None:
    obs, rewards, truncated, info = core_out
    naive_obs, naive_reward, naive_truncated, naive_info = naive_out
    np.testing.assert_array_equal(naive.aoi, core.aoi_slots[0])
    np.testing.assert_allclose(naive.uav_positions, core.uav_positions_m[0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(naive.remaining_bits, core.remaining_bits[0], rtol=1e-12)
    assert naive_reward == pytest.approx(float(rewards[0]), rel=1e-12, abs=1e-12)
    assert naive_truncated == bool(truncated[0])
    np.testing.assert_allclose(np.asarray(naive_obs, dtype=np.float32), obs[0], rtol=0, atol=1e-6)
    for key in ("aoi", "collided", "served", "active", "serving_uav", "completed"):
        np.testing.assert_array_equal(naive_info[key], info[key][0], err_msg=key)
    for key in ("mean_aoi", "energy", "rate_bps"):
        np.testing.assert_allclose(naive_info[key], info[key][0], rtol=1e-12, err_msg=key)


def test_naive_env_matches_core_on_a_random_episode():
    config = UAVAoIConfig(num_uavs=5, num_sensors=10, wind_std_mps=0.0)
    # Up to 1.5 per axis so that the unit-disc projection is exercised too.
    actions = np.random.default_rng(1).uniform(-1.5, 1.5, (config.episode_length, 5, 2))
    steps = 0
    for core, core_out, naive, naive_out in _run_both(config, None, actions):
        _assert_same_step(core, core_out, naive, naive_out)
        steps += 1
    assert steps == config.episode_length
    assert naive_out[2] is True


def test_naive_env_matches_core_when_serving_and_colliding():
    config = UAVAoIConfig(num_uavs=5, num_sensors=10, wind_std_mps=0.0)
    rng = np.random.default_rng(2)
    sensors = rng.uniform(20.0, 180.0, (10, 2))
    # UAVs 0-3 hover over sensors (some completing, some sharing the band and only partially
    # uploading); UAV 4 starts 3 m from UAV 0, inside the 5 m collision distance.
    uavs = np.vstack([sensors[:4], sensors[0] + [3.0, 0.0]])
    sensors[5] = sensors[1] + [2.0, 2.0]
    sensors[6] = sensors[1] + [-2.0, 1.0]
    actions = rng.uniform(-0.05, 0.05, (6, 5, 2))
    seen = {"completed": False, "partial": False, "inactive": False, "collided": False}
    options = {"uav_positions": uavs, "sensor_positions": sensors}
    for core, core_out, naive, naive_out in _run_both(config, options, actions):
        _assert_same_step(core, core_out, naive, naive_out)
        info = core_out[3]
        seen["completed"] |= bool(info["completed"].any())
        seen["partial"] |= bool((info["active"] & ~info["completed"]).any())
        seen["inactive"] |= bool((~info["active"]).any())
        seen["collided"] |= bool(info["collided"].any())
    assert all(seen.values()), seen


@pytest.mark.parametrize(
    ("num_uavs", "num_sensors", "observed_uavs"),
    [(3, 1, 2), (3, 1, 4), (1, 1, 2)],
)
def test_naive_env_matches_core_with_padding(num_uavs, num_sensors, observed_uavs):
    # K = 1 < observed_sensors = 2 pads the sensor slots; N - 1 < observed_uavs the UAV slots.
    config = UAVAoIConfig(
        num_uavs=num_uavs,
        num_sensors=num_sensors,
        observed_uavs=observed_uavs,
        area_size_m=60.0,
        wind_std_mps=0.0,
    )
    actions = np.random.default_rng(3).uniform(-1.0, 1.0, (5, num_uavs, 2))
    for core, core_out, naive, naive_out in _run_both(config, None, actions, seed=4):
        _assert_same_step(core, core_out, naive, naive_out)
        obs = np.asarray(naive_out[0])
        layout = core.layout
        sensors = obs[:, layout.sensors_slice].reshape(num_uavs, layout.observed_sensors, -1)
        uavs = obs[:, layout.uavs_slice].reshape(num_uavs, observed_uavs, -1)
        real_uavs = min(observed_uavs, num_uavs - 1)
        assert np.all(sensors[:, 0, 3] == 1.0) and np.all(sensors[:, 1:] == 0.0)
        assert np.all(uavs[:, :real_uavs, 2] == 1.0) and np.all(uavs[:, real_uavs:] == 0.0)


def test_naive_env_rejects_a_non_finite_action():
    naive = NaiveUAVAoIEnv(UAVAoIConfig(num_uavs=2, num_sensors=2))
    naive.reset(seed=0)
    with pytest.raises(ValueError, match="UAV 1"):
        naive.step([[0.0, 0.0], [float("nan"), 0.0]])
