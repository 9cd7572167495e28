"""API conformance of the three views (PettingZoo, Gymnasium, batched core) and bad inputs."""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test, state_test
from sb3_uav.envs import UAVAoIBatch, UAVAoICentralizedEnv, UAVAoIConfig, uav_aoi_v0
from sb3_uav.envs.observation import ObservationLayout
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from sb3_uav import envs

# (N, K, observed_sensors, observed_uavs): the defaults, a lone UAV and SN, more UAVs than are
# observed, and fewer SNs / other UAVs than are observed (padding).
SIZES = [(5, 10, 2, 2), (1, 1, 2, 2), (7, 3, 5, 2), (2, 12, 3, 4)]


def sizes_kwargs(num_uavs, num_sensors, observed_sensors, observed_uavs):
    return {
        "num_uavs": num_uavs,
        "num_sensors": num_sensors,
        "observed_sensors": observed_sensors,
        "observed_uavs": observed_uavs,
        "episode_length": 8,
    }


@pytest.fixture(autouse=True)
def _quiet_unknown_option_warning():
    # PettingZoo's tests pass reset options of their own, which the env ignores with a warning.
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="ignoring unknown reset option")
        yield


# -- PettingZoo --------------------------------------------------------------------------------
@pytest.mark.parametrize("sizes", SIZES)
def test_parallel_api(sizes):
    parallel_api_test(uav_aoi_v0.parallel_env(**sizes_kwargs(*sizes)), num_cycles=20)


@pytest.mark.parametrize("sizes", SIZES)
def test_parallel_seed(sizes):
    parallel_seed_test(lambda: uav_aoi_v0.parallel_env(**sizes_kwargs(*sizes)), num_cycles=10)


@pytest.mark.parametrize("sizes", SIZES)
def test_aec_api(sizes):
    # api_test (unlike parallel_api_test) checks that observations lie in their space.
    api_test(uav_aoi_v0.env(**sizes_kwargs(*sizes)), num_cycles=20)


def test_entry_points_and_agent_names():
    env = uav_aoi_v0.parallel_env(num_uavs=3)
    assert isinstance(env, uav_aoi_v0.raw_env)
    assert env.possible_agents == ["uav_0", "uav_1", "uav_2"]
    assert env.metadata["name"] == "uav_aoi_v0"
    config = UAVAoIConfig(num_uavs=2)
    assert uav_aoi_v0.parallel_env(config).config is config
    assert uav_aoi_v0.parallel_env(config, num_sensors=4).config == config.replace(num_sensors=4)
    aec = uav_aoi_v0.env(num_uavs=2)
    aec.reset(seed=0)
    assert aec.possible_agents == ["uav_0", "uav_1"]
    assert set(envs.__all__) >= {"UAVAoIConfig", "UAVAoIBatch", "uav_aoi_v0"}


def test_spaces_are_cached_and_an_unknown_agent_raises():
    env = uav_aoi_v0.parallel_env()
    assert env.observation_space("uav_0") is env.observation_space("uav_4")
    assert env.action_space("uav_0") == gymnasium.spaces.Box(-1, 1, (2,), np.float32)
    with pytest.raises(ValueError, match="uav_9"):
        env.observation_space("uav_9")


# -- Gymnasium / SB3 ---------------------------------------------------------------------------
def test_centralized_view_is_registered_and_passes_the_checkers():
    assert "UAV" in envs.CENTRALIZED_ENV_ID
    assert envs.CENTRALIZED_ENV_ID in gymnasium.registry
    env = gymnasium.make(envs.CENTRALIZED_ENV_ID).unwrapped
    assert isinstance(env, envs.UAVAoICentralizedEnv)
    gym_check_env(env, skip_render_check=True)
    with warnings.catch_warnings():
        # The joint observation is (N, obs_dim) by design; SB3 merely suggests flattening.
        warnings.filterwarnings("ignore", message="Your observation")
        sb3_check_env(env)


def test_centralized_view_matches_the_parallel_view():
    central = gymnasium.make(envs.CENTRALIZED_ENV_ID, num_uavs=3, num_sensors=4).unwrapped
    parallel = uav_aoi_v0.parallel_env(num_uavs=3, num_sensors=4)
    joint, _ = central.reset(seed=3)
    obs, _ = parallel.reset(seed=3)
    np.testing.assert_array_equal(joint, np.stack([obs[a] for a in parallel.possible_agents]))
    assert central.observation_space.shape == (3, parallel.core.observation_size)
    actions = np.random.default_rng(0).uniform(-1, 1, (8, 3, 2)).astype(np.float32)
    for t, action in enumerate(actions):
        joint, reward, terminated, truncated, info = central.step(action)
        obs, rewards, _, truncations, _ = parallel.step(
            dict(zip(parallel.agents, action, strict=True))
        )
        np.testing.assert_array_equal(joint, np.stack([obs[a] for a in parallel.possible_agents]))
        assert reward == rewards["uav_0"]
        assert terminated is False
        assert truncated == truncations["uav_0"] == (t == 24)
        assert info["energy"].shape == (3,)


# -- reset options ------------------------------------------------------------------------------
def test_reset_options_place_uavs_and_sensors():
    env = uav_aoi_v0.parallel_env(num_uavs=2, num_sensors=3)
    uavs = np.array([[0.0, 0.0], [200.0, 200.0]])
    sensors = np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    env.reset(seed=0, options={"uav_positions": uavs, "sensor_positions": sensors})
    np.testing.assert_array_equal(env.uav_positions, uavs)
    np.testing.assert_array_equal(env.sensor_positions, sensors)
    # Either key alone: the other is drawn, and the drawn sensors do not depend on the UAVs.
    env.reset(seed=1, options={"uav_positions": uavs})
    np.testing.assert_array_equal(env.uav_positions, uavs)
    drawn_sensors = env.sensor_positions.copy()
    env.reset(seed=1)
    np.testing.assert_array_equal(env.sensor_positions, drawn_sensors)
    assert np.all((env.uav_positions >= 0) & (env.uav_positions <= 200))


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("uav_positions", np.zeros((3, 2)), "shape"),
        ("uav_positions", np.zeros(4), "shape"),
        ("sensor_positions", np.zeros((2, 3)), "shape"),
        ("uav_positions", [[-1.0, 5.0], [5.0, 5.0]], "inside the area"),
        ("sensor_positions", [[0.0, 0.0], [0.0, 0.0], [0.0, 200.5]], "inside the area"),
        ("sensor_positions", [[0.0, 0.0], [0.0, np.nan], [1.0, 1.0]], "inside the area"),
    ],
)
def test_reset_options_are_validated(key, value, message):
    env = uav_aoi_v0.parallel_env(num_uavs=2, num_sensors=3)
    with pytest.raises(ValueError, match=f"{key}.*{message}"):
        env.reset(seed=0, options={key: value})


def test_unknown_reset_option_warns():
    env = uav_aoi_v0.parallel_env()
    with pytest.warns(UserWarning, match="uav_position"):
        env.reset(seed=0, options={"uav_position": np.zeros((5, 2))})


# -- read-only state, info, episode end ---------------------------------------------------------
def test_state_is_read_only():
    env = uav_aoi_v0.parallel_env()
    env.reset(seed=0)
    for name in ("uav_positions", "sensor_positions", "aoi", "remaining_bits"):
        array = getattr(env, name)
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 1
        with pytest.raises(AttributeError):
            setattr(env, name, array)
    with pytest.raises(AttributeError):
        env.config = UAVAoIConfig()
    assert env.aoi.shape == (10,) and env.remaining_bits.shape == (10,)
    assert env.uav_positions.shape == (5, 2) and env.sensor_positions.shape == (10, 2)


def test_info_keys_per_agent():
    env = uav_aoi_v0.parallel_env(num_uavs=3)
    env.reset(seed=0)
    _, _, _, _, infos = env.step({a: env.action_space(a).sample() for a in env.agents})
    assert set(infos) == {"uav_0", "uav_1", "uav_2"}
    for info in infos.values():
        assert {"mean_aoi", "energy", "collided", "served"} <= set(info)
        assert isinstance(info["mean_aoi"], float) and isinstance(info["energy"], float)
        assert isinstance(info["collided"], bool) and isinstance(info["served"], int)
        assert info["mean_aoi"] == pytest.approx(env.aoi.mean())


def test_episode_ends_by_truncation_and_stepping_after_raises():
    env = uav_aoi_v0.parallel_env(episode_length=4)
    env.reset(seed=0)
    for t in range(4):
        assert env.agents == env.possible_agents
        _, _, terminations, truncations, _ = env.step({a: np.zeros(2) for a in env.agents})
        assert not any(terminations.values())
        assert all(truncations.values()) == (t == 3) and any(truncations.values()) == (t == 3)
    assert env.agents == []
    with pytest.raises(RuntimeError, match="reset"):
        env.step({a: np.zeros(2) for a in env.possible_agents})
    with pytest.raises(RuntimeError, match="reset"):
        env.step_joint(np.zeros((5, 2)))
    env.reset(seed=0)
    assert env.agents == env.possible_agents


def test_core_refuses_to_step_before_reset_and_after_truncation():
    core = UAVAoIBatch(UAVAoIConfig(episode_length=1), num_envs=2)
    with pytest.raises(RuntimeError, match="reset"):
        core.step(np.zeros((2, 5, 2)))
    core.reset(seed=0)
    *_, truncated, _ = core.step(np.zeros((2, 5, 2)))
    assert truncated.tolist() == [True, True]
    with pytest.raises(RuntimeError, match="reset"):
        core.step(np.zeros((2, 5, 2)))


# -- bad actions --------------------------------------------------------------------------------
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_action_names_the_agent(bad):
    env = uav_aoi_v0.parallel_env(num_uavs=3)
    env.reset(seed=0)
    actions = {a: np.zeros(2) for a in env.agents}
    actions["uav_1"] = np.array([0.0, bad])
    with pytest.raises(ValueError, match="uav_1"):
        env.step(actions)


@pytest.mark.parametrize("bad", [np.zeros(3), np.zeros((1, 2)), np.float32(0.5)])
def test_misshapen_action_names_the_agent(bad):
    env = uav_aoi_v0.parallel_env(num_uavs=3)
    env.reset(seed=0)
    actions = {a: np.zeros(2) for a in env.agents}
    actions["uav_2"] = bad
    with pytest.raises(ValueError, match=r"uav_2.*shape"):
        env.step(actions)


def test_missing_and_unknown_agents_are_named():
    env = uav_aoi_v0.parallel_env(num_uavs=2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="uav_1"):
        env.step({"uav_0": np.zeros(2)})
    with pytest.raises(ValueError, match="uav_7"):
        env.step({"uav_0": np.zeros(2), "uav_1": np.zeros(2), "uav_7": np.zeros(2)})


def test_bad_joint_actions_raise():
    env = gymnasium.make(envs.CENTRALIZED_ENV_ID, num_uavs=3).unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros((2, 2)))
    action = np.zeros((3, 2))
    action[2, 0] = np.nan
    with pytest.raises(ValueError, match="uav_2"):
        env.step(action)
    core = UAVAoIBatch(UAVAoIConfig(num_uavs=3), num_envs=2)
    core.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        core.step(np.zeros((3, 2)))
    actions = np.zeros((2, 3, 2))
    actions[1, 2, 1] = np.inf
    with pytest.raises(ValueError, match="UAV 2 in env 1"):
        core.step(actions)


def test_out_of_range_finite_action_is_projected_not_rejected():
    env = uav_aoi_v0.parallel_env(num_uavs=1, num_sensors=1, wind_std_mps=0.0)
    env.reset(seed=0, options={"uav_positions": [[100.0, 100.0]]})
    _, _, _, _, infos = env.step({"uav_0": np.array([30.0, 40.0])})
    np.testing.assert_allclose(env.uav_positions[0], [124.0, 132.0], atol=1e-9)
    assert infos["uav_0"]["energy"] == pytest.approx(1.0)


@pytest.mark.parametrize("num_envs", [0, -1, 1.5, True])
def test_core_rejects_a_bad_batch_size(num_envs):
    with pytest.raises(ValueError, match="num_envs"):
        UAVAoIBatch(UAVAoIConfig(), num_envs=num_envs)


def test_config_argument_must_be_a_config():
    with pytest.raises(ValueError, match="config"):
        uav_aoi_v0.parallel_env(config={"num_uavs": 2})
    with pytest.raises(ValueError, match="num_uavs"):
        uav_aoi_v0.parallel_env(num_uavs=0)


# -- batched core ------------------------------------------------------------------------------
def test_batch_of_one_equals_the_parallel_env_for_the_same_seed():
    config = UAVAoIConfig(num_uavs=4, num_sensors=6, episode_length=10)
    core = UAVAoIBatch(config, num_envs=1)
    env = uav_aoi_v0.parallel_env(config)
    core_obs = core.reset(seed=11)
    obs, _ = env.reset(seed=11)
    np.testing.assert_array_equal(core_obs[0], np.stack([obs[a] for a in env.possible_agents]))
    actions = np.random.default_rng(5).uniform(-1.5, 1.5, (10, 4, 2))
    for action in actions:
        core_obs, rewards, truncated, info = core.step(action[None])
        obs, env_rewards, _, truncations, infos = env.step(
            dict(zip(env.agents, action, strict=True))
        )
        np.testing.assert_array_equal(core_obs[0], np.stack([obs[a] for a in env.possible_agents]))
        np.testing.assert_array_equal(core.uav_positions_m[0], env.uav_positions)
        assert rewards[0] == env_rewards["uav_0"]
        assert truncated[0] == truncations["uav_0"]
        assert info["served"][0].tolist() == [infos[a]["served"] for a in env.possible_agents]


def test_batch_steps_like_separate_cores():
    config = UAVAoIConfig(num_uavs=3, num_sensors=5, wind_std_mps=0.0, episode_length=6)
    rng = np.random.default_rng(2)
    batch_size = 4
    uavs = rng.uniform(0, 200, (batch_size, 3, 2))
    sensors = rng.uniform(0, 200, (batch_size, 5, 2))
    actions = rng.uniform(-1.2, 1.2, (6, batch_size, 3, 2))
    batch = UAVAoIBatch(config, num_envs=batch_size)
    obs = batch.reset(seed=0, options={"uav_positions": uavs, "sensor_positions": sensors})
    singles = [UAVAoIBatch(config, num_envs=1) for _ in range(batch_size)]
    single_obs = [
        core.reset(seed=100 + b, options={"uav_positions": uavs[b], "sensor_positions": sensors[b]})
        for b, core in enumerate(singles)
    ]
    np.testing.assert_array_equal(obs, np.concatenate(single_obs))
    for action in actions:
        obs, rewards, truncated, info = batch.step(action)
        for b, core in enumerate(singles):
            one_obs, one_rewards, one_truncated, one_info = core.step(action[b : b + 1])
            np.testing.assert_array_equal(obs[b], one_obs[0])
            assert rewards[b] == one_rewards[0] and truncated[b] == one_truncated[0]
            for key, value in info.items():
                np.testing.assert_array_equal(value[b], one_info[key][0], err_msg=key)
    assert truncated.all() and batch.time_step == 6


def test_batch_info_shapes_and_shared_layout_option():
    core = UAVAoIBatch(UAVAoIConfig(num_uavs=3, num_sensors=4), num_envs=5)
    sensors = np.full((4, 2), 50.0)
    obs = core.reset(seed=0, options={"sensor_positions": sensors})
    assert obs.shape == (5, 3, core.observation_size) and obs.dtype == np.float32
    assert np.all(core.sensor_positions_m == 50.0)
    # Drawn UAV layouts differ between the envs of the batch.
    assert not np.allclose(core.uav_positions_m[0], core.uav_positions_m[1])
    obs, rewards, truncated, info = core.step(np.zeros((5, 3, 2)))
    assert rewards.shape == (5,) and truncated.shape == (5,)
    expected = {
        "aoi": (5, 4),
        "mean_aoi": (5,),
        "energy": (5, 3),
        "collided": (5, 3),
        "served": (5, 3),
        "active": (5, 4),
        "serving_uav": (5, 4),
        "rate_bps": (5, 4),
        "completed": (5, 4),
        "agent_reward": (5, 3),
    }
    assert {key: value.shape for key, value in info.items()} == expected


# -- observation layout, padding, precision ------------------------------------------------------
def test_observation_layout_and_padding_with_few_sensors_and_uavs():
    config = UAVAoIConfig(num_uavs=2, num_sensors=1, observed_sensors=3, observed_uavs=2)
    layout = ObservationLayout.from_config(config)
    assert layout.size == 2 + 4 * 3 + 3 * 2
    env = uav_aoi_v0.parallel_env(config)
    obs, _ = env.reset(
        seed=0,
        options={"uav_positions": [[20.0, 40.0], [60.0, 20.0]], "sensor_positions": [[40.0, 40.0]]},
    )
    o = obs["uav_0"]
    np.testing.assert_allclose(o[layout.own_slice], [0.1, 0.2], rtol=1e-6)
    sensors = o[layout.sensors_slice].reshape(3, 4)
    np.testing.assert_allclose(sensors[0], [0.1, 0.0, 1 / 26, 1.0], rtol=1e-6)
    np.testing.assert_array_equal(sensors[1:], 0.0)
    others = o[layout.uavs_slice].reshape(2, 3)
    np.testing.assert_allclose(others[0], [0.2, -0.1, 1.0], rtol=1e-6)
    np.testing.assert_array_equal(others[1], 0.0)


def test_observation_of_a_lone_uav_has_all_uav_slots_empty():
    env = uav_aoi_v0.parallel_env(num_uavs=1, num_sensors=1)
    obs, _ = env.reset(seed=0)
    layout = env.core.layout
    np.testing.assert_array_equal(obs["uav_0"][layout.uavs_slice], 0.0)
    assert env.observation_space("uav_0").contains(obs["uav_0"])


def test_observation_orders_by_distance_with_ties_to_the_lower_index():
    # SN 4 is 5 m from the UAV; SNs 1, 2, 3, 5 and 6 are all exactly 10 m away; SN 0 is 30 m
    # away. Of the three observed, the two 10 m slots must go to SNs 1 and 2.
    sensors = [[130, 100], [110, 100], [100, 110], [90, 100], [100, 95], [100, 90], [106, 108]]
    env = uav_aoi_v0.parallel_env(num_uavs=1, num_sensors=7, observed_sensors=3)
    obs, _ = env.reset(
        seed=0, options={"uav_positions": [[100.0, 100.0]], "sensor_positions": sensors}
    )
    observed = obs["uav_0"][env.core.layout.sensors_slice].reshape(3, 4)[:, :2]
    np.testing.assert_allclose(observed, [[0.0, -0.025], [0.05, 0.0], [0.0, 0.05]], atol=1e-7)


def test_float32_observations_agree_with_float64_maths():
    env = uav_aoi_v0.parallel_env(num_uavs=4, num_sensors=7)
    env.reset(seed=4)
    for _ in range(5):
        obs, *_ = env.step({a: env.action_space(a).sample() for a in env.agents})
    layout, area = env.core.layout, env.config.area_size_m
    uavs, sensors, aoi = env.uav_positions, env.sensor_positions, env.aoi
    for n, agent in enumerate(env.possible_agents):
        o = obs[agent]
        assert o.dtype == np.float32
        np.testing.assert_allclose(o[layout.own_slice], uavs[n] / area, rtol=1e-6, atol=1e-7)
        order = np.argsort(np.linalg.norm(sensors - uavs[n], axis=1), kind="stable")[:2]
        expected = np.column_stack(
            [(sensors[order] - uavs[n]) / area, aoi[order] / 26.0, np.ones(2)]
        ).ravel()
        np.testing.assert_allclose(o[layout.sensors_slice], expected, rtol=1e-6, atol=1e-7)
        others = np.delete(np.arange(4), n)
        nearest = others[np.argsort(np.linalg.norm(uavs[others] - uavs[n], axis=1))[:2]]
        expected = np.column_stack([(uavs[nearest] - uavs[n]) / area, np.ones(2)]).ravel()
        np.testing.assert_allclose(o[layout.uavs_slice], expected, rtol=1e-6, atol=1e-7)


# -- bad input names what was expected and changes nothing ------------------------------------
def core_state(core: UAVAoIBatch) -> dict:
    """Everything a step or reset changes, copied (the generator's state included)."""
    return {
        "uav_positions_m": core.uav_positions_m.copy(),
        "sensor_positions_m": core.sensor_positions_m.copy(),
        "aoi_slots": core.aoi_slots.copy(),
        "remaining_bits": core.remaining_bits.copy(),
        "shadow_aoi_slots": core.shadow_aoi_slots.copy(),
        "time_step": core.time_step,
        "rng": core.np_random.bit_generator.state,
    }


def assert_unchanged(core: UAVAoIBatch, before: dict) -> None:
    after = core_state(core)
    for key, value in before.items():
        np.testing.assert_equal(after[key], value, err_msg=key)


def test_aec_refuses_a_bad_action_in_its_own_step_and_stays_usable():
    # Before: PettingZoo's parallel_to_aec stored uav_0's NaN and raised only when the last
    # agent stepped, and then at every further step until reset().
    env = uav_aoi_v0.env(num_uavs=3, episode_length=3)
    env.reset(seed=0)
    core = env.unwrapped.core
    before = core_state(core)
    with pytest.raises(ValueError, match=r"action of uav_0 is not finite: \[nan, 0.0\]"):
        env.step(np.array([np.nan, 0.0]))
    assert env.agent_selection == "uav_0"
    env.step(np.array([0.5, 0.0]))
    for bad, error, match in [
        (np.array([True, False]), TypeError, r"action of uav_1 must be real numbers.*bool"),
        (["a", "b"], TypeError, r"action of uav_1 must be real numbers of shape \(2,\)"),
        (np.zeros(3), ValueError, r"action of uav_1 must have shape \(2,\), got \(3,\)"),
        (None, TypeError, r"action of uav_1 must be real numbers.*None"),
    ]:
        with pytest.raises(error, match=match):
            env.step(bad)
        assert env.agent_selection == "uav_1"
    assert_unchanged(core, before)
    env.step(np.array([0.0, 0.5]))
    env.step(np.array([-0.5, 0.0]))  # the last agent: the joint step
    assert core.time_step == 1
    # The bad attempts left no trace: the same as a clean parallel step from the same seed.
    clean = uav_aoi_v0.parallel_env(num_uavs=3, episode_length=3)
    clean.reset(seed=0)
    clean.step_joint(np.array([[0.5, 0.0], [0.0, 0.5], [-0.5, 0.0]]))
    np.testing.assert_array_equal(core.uav_positions_m[0], clean.uav_positions)


def test_aec_step_after_the_episode_ends_says_what_is_valid():
    # Before: a bare AssertionError from inside PettingZoo's parallel_to_aec.
    env = uav_aoi_v0.env(num_uavs=2, episode_length=1)
    env.reset(seed=0)
    env.step(np.zeros(2))
    env.step(np.zeros(2))
    assert all(env.truncations.values())
    with pytest.raises(ValueError, match=r"uav_0 is done .* the only valid action is None.*reset"):
        env.step(np.zeros(2))
    env.step(None)
    env.step(None)
    assert env.agents == []
    env.reset(seed=1)
    assert env.agents == ["uav_0", "uav_1"]
    env.step(np.zeros(2))


@pytest.mark.parametrize(
    ("actions", "error", "match"),
    [
        (
            [np.zeros(2), np.zeros(2)],
            TypeError,
            r"actions must be a dict mapping each agent in env.agents to its action of shape "
            r"\(2,\), got .*\(list\)",
        ),
        (None, TypeError, r"must be a dict mapping .*, got None"),
        (np.zeros((2, 2)), TypeError, r"must be a dict .*step_joint\(\) takes one \(N, 2\) array"),
        ({"uav_0": ["a", "b"], "uav_1": [0, 0]}, TypeError, r"action of uav_0 must be real"),
        ({"uav_0": [0, 0], "uav_1": np.array([True, False])}, TypeError, r"uav_1.*dtype bool"),
        ({"uav_0": np.array([1j, 0]), "uav_1": [0, 0]}, TypeError, r"uav_0.*complex128"),
        ({"uav_0": np.array(["1", "0"]), "uav_1": [0, 0]}, TypeError, r"uav_0.*<U1"),
        ({"uav_0": [[0, 1], [0]], "uav_1": [0, 0]}, ValueError, r"action of uav_0 .*ragged"),
        ({"uav_0": [0, 0], "uav_1": [0, np.inf]}, ValueError, r"action of uav_1 is not finite"),
        ({"uav_0": [0, 0]}, ValueError, r"missing actions for agents \['uav_1'\]: give one"),
        ({"uav_0": [0, 0], "uav_1": [0, 0], 3: [0, 0]}, ValueError, r"unknown .*agents \[3\]"),
    ],
)
def test_parallel_step_says_what_it_expected_and_changes_nothing(actions, error, match):
    env = uav_aoi_v0.parallel_env(num_uavs=2)
    env.reset(seed=0)
    before = core_state(env.core)
    with pytest.raises(error, match=match):
        env.step(actions)
    assert_unchanged(env.core, before)
    env.step({"uav_0": [0.1, 0.0], "uav_1": np.float32([0.0, 0.1])})  # still usable
    assert env.core.time_step == 1


@pytest.mark.parametrize("dtype", [bool, complex, str, object])
def test_actions_that_are_not_real_numbers_are_rejected_by_every_array_view(dtype):
    # Before: bool and complex actions were cast silently (complex lost its imaginary part).
    core = UAVAoIBatch(UAVAoIConfig(num_uavs=2), num_envs=2)
    core.reset(seed=0)
    before = core_state(core)
    with pytest.raises(TypeError, match=r"actions must be real numbers of shape \(2, 2, 2\)"):
        core.step(np.ones((2, 2, 2), dtype=dtype))
    assert_unchanged(core, before)
    centralized = UAVAoICentralizedEnv(num_uavs=2)
    centralized.reset(seed=0)
    with pytest.raises(TypeError, match=r"joint action must be real numbers of shape \(2, 2\)"):
        centralized.step(np.ones((2, 2), dtype=dtype))
    core.step(np.ones((2, 2, 2), dtype=np.int64))  # integers are real numbers


BAD_RESETS = [
    ({"seed": True}, ValueError, r"seed must be None or an integer >= 0, got True \(bool\)"),
    ({"seed": 1.5}, ValueError, r"seed must be None or an integer >= 0, got 1.5"),
    ({"seed": "3"}, ValueError, r"seed must be None or an integer >= 0, got '3'"),
    ({"seed": -1}, ValueError, r"seed must be None or an integer >= 0, got -1"),
    (
        {"options": "x"},
        TypeError,
        r"reset options must be None or a dict with keys among \['uav_positions', "
        r"'sensor_positions'\], got 'x'",
    ),
    (
        {"options": {"uav_positions": [["a", "b"], [1, 1]]}},
        TypeError,
        r"reset option 'uav_positions' \(positions in metres\) must be real numbers",
    ),
    # A valid sensor layout with an invalid UAV one: before, the sensors had moved already.
    (
        {"seed": 5, "options": {"sensor_positions": np.ones((10, 2)), "uav_positions": 1.0}},
        ValueError,
        r"'uav_positions' must have shape \(2, 2\)",
    ),
]


@pytest.mark.parametrize(("kwargs", "error", "match"), BAD_RESETS)
def test_bad_reset_arguments_raise_before_anything_changes(kwargs, error, match):
    core = UAVAoIBatch(UAVAoIConfig(num_uavs=2), num_envs=1)
    parallel = uav_aoi_v0.parallel_env(num_uavs=2)
    centralized = UAVAoICentralizedEnv(num_uavs=2)
    for env, env_core in [(core, core), (parallel, parallel.core)]:
        env.reset(seed=0)
        before = core_state(env_core)
        with pytest.raises(error, match=match):
            env.reset(**kwargs)
        assert_unchanged(env_core, before)
    centralized.reset(seed=0)
    before = core_state(centralized.parallel_env.core)
    gym_rng = centralized.np_random.bit_generator.state
    with pytest.raises(error, match=match):
        centralized.reset(**kwargs)
    assert_unchanged(centralized.parallel_env.core, before)
    assert centralized.np_random.bit_generator.state == gym_rng


def test_numpy_integer_seeds_are_accepted_like_ints():
    env = UAVAoICentralizedEnv(num_uavs=2)
    first, _ = env.reset(seed=np.int64(7))
    second, _ = env.reset(seed=7)
    np.testing.assert_array_equal(first, second)


def test_pettingzoos_state_test_passes():
    """The env declares ``state_space``, so PettingZoo's own check of ``state()`` runs."""
    env = uav_aoi_v0.env(**sizes_kwargs(3, 4, 2, 2))
    parallel = uav_aoi_v0.parallel_env(**sizes_kwargs(3, 4, 2, 2))
    assert parallel.state_space.shape == (2 * 3 + 4 * 4,)
    state_test(env, parallel, num_cycles=20)
