"""The SB3 VecEnvs: the native UAVVecEnv (local, joint and centralized views over the batched
core) and the generic SuperSuit bridge (``sb3_uav.pettingzoo_vec_env``) with its fixes."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from pettingzoo.utils.wrappers import BaseParallelWrapper
from sb3_uav.envs import UAVAoIBatch, UAVAoICentralizedEnv, UAVAoIConfig, uav_aoi_v0
from sb3_uav.envs.uav_aoi.joint_observation import JointObservationWrapper, core_joint_observations
from stable_baselines3 import DDPG, TD3
from stable_baselines3.common import env_checker
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, VecCheckNan, VecMonitor

import sb3_uav
from sb3_uav.maddpg import make_centralized_vec_env as maddpg_make_centralized_vec_env
from sb3_uav.vec_env import (
    VIEWS,
    LocalView,
    UAVVecEnv,
    make_cadtc_vec_env,
    make_centralized_vec_env,
    make_uav_vec_env,
)
from sb3_uav.vec_env.pettingzoo_bridge import AgentSlotVecEnv, pettingzoo_vec_env

# Small and fast: 2 UAVs, 3 sensors, episodes of 5 steps.
SMALL = {"episode_length": 5, "num_uavs": 2, "num_sensors": 3}
N = SMALL["num_uavs"]
FACTORIES = {
    "local": make_uav_vec_env,
    "joint": make_cadtc_vec_env,
    "centralized": make_centralized_vec_env,
}


def small_vec_env(n_envs: int = 2, seed: int | None = 0, **kwargs):
    return make_uav_vec_env(n_envs=n_envs, seed=seed, **SMALL, **kwargs)


def small_bridge(n_envs: int = 2, seed: int | None = 0, wrapper=None, **kwargs):
    parallel_env = uav_aoi_v0.parallel_env(**{**SMALL, **kwargs})
    if wrapper is not None:
        parallel_env = wrapper(parallel_env)
    return pettingzoo_vec_env(parallel_env, n_envs=n_envs, seed=seed)


def stacked(observations: dict[str, np.ndarray], env) -> np.ndarray:
    return np.stack([observations[agent] for agent in env.possible_agents])


def random_actions(rng: np.random.Generator, venv) -> np.ndarray:
    return rng.uniform(-1.0, 1.0, (venv.num_envs, *venv.action_space.shape)).astype(np.float32)


def rollout(venv, steps: int, action_seed: int = 0) -> list[tuple]:
    """``(obs, rewards, dones, infos)`` of ``steps`` steps after ``reset()``."""
    rng = np.random.default_rng(action_seed)
    transitions = [(venv.reset(), None, None, None)]
    for _ in range(steps):
        transitions.append(venv.step(random_actions(rng, venv)))
    return transitions


def assert_same_infos(infos_a: list[dict], infos_b: list[dict]) -> None:
    """Same keys and values, ``episode["t"]`` (wall time) aside."""
    for info_a, info_b in zip(infos_a, infos_b, strict=True):
        assert info_a.keys() == info_b.keys()
        for key, value in info_a.items():
            if key == "episode":
                assert value["l"] == info_b[key]["l"]
                assert value["r"] == pytest.approx(info_b[key]["r"], rel=1e-6)
            else:
                np.testing.assert_array_equal(value, info_b[key], err_msg=key)


def assert_same_rollouts(first: list[tuple], second: list[tuple]) -> None:
    for (obs_a, rew_a, done_a, infos_a), (obs_b, rew_b, done_b, infos_b) in zip(
        first, second, strict=True
    ):
        np.testing.assert_array_equal(obs_a, obs_b)
        np.testing.assert_array_equal(rew_a, rew_b)
        np.testing.assert_array_equal(done_a, done_b)
        assert_same_infos(infos_a or [], infos_b or [])


def sleeping_layout() -> dict[str, np.ndarray]:
    """UAVs 30 m apart in one corner, SNs far outside their 20 m radius in the other: with zero
    actions and no wind nobody moves, uploads or collides."""
    return {
        "uav_positions": np.array([[10.0, 10.0], [10.0, 40.0]]),
        "sensor_positions": np.array([[150.0, 150.0], [180.0, 180.0], [150.0, 190.0]]),
    }


# -- SB3 learns on it --------------------------------------------------------------------------


@pytest.mark.parametrize("algo", [TD3, DDPG])
def test_off_policy_learns_with_seed_on_default_scenario(algo):
    venv = make_uav_vec_env(n_envs=2, seed=0)
    assert isinstance(venv, UAVVecEnv)
    assert venv.num_envs == 2 * UAVAoIConfig().num_uavs
    model = algo("MlpPolicy", venv, seed=0, learning_starts=50, batch_size=32, buffer_size=1000)
    model.learn(100)
    assert model.num_timesteps == 100


@pytest.mark.parametrize("algo", [TD3, DDPG])
def test_replay_buffer_matches_the_core_with_timeouts_terminal_obs_and_episodes(algo):
    """Every stored transition equals a replay of its actions on ``UAVAoIBatch(config, 2)``
    reset with the model's seed; at the time limit ``timeouts == dones`` and next_obs is the
    terminal observation, not the next episode's first one; ``ep_info_buffer`` holds one
    episode per slot and episode with length T and return the sum of that slot's rewards."""
    n_envs, steps_per_slot = 2, 25  # five episodes of 5 steps
    venv = small_vec_env(n_envs=n_envs, seed=0)
    model = algo("MlpPolicy", venv, seed=0, learning_starts=50, batch_size=32, buffer_size=1000)
    model.learn(n_envs * N * steps_per_slot)
    buffer = model.replay_buffer
    assert buffer.pos == steps_per_slot
    rows = slice(0, steps_per_slot)

    time_limit = (np.arange(steps_per_slot) + 1) % SMALL["episode_length"] == 0
    np.testing.assert_array_equal(buffer.dones[rows], np.repeat(time_limit[:, None], 4, 1))
    np.testing.assert_array_equal(buffer.timeouts[rows], buffer.dones[rows])

    core = UAVAoIBatch(UAVAoIConfig(**SMALL), num_envs=n_envs)
    obs = core.reset(seed=0)  # TD3(seed=0) seeds the env with 0 before its first reset
    for t in range(steps_per_slot):
        np.testing.assert_array_equal(buffer.observations[t], obs.reshape(4, -1))
        sent = model.policy.unscale_action(buffer.actions[t])
        obs, _, truncated, info = core.step(sent.reshape(n_envs, N, 2))
        np.testing.assert_array_equal(buffer.next_observations[t], obs.reshape(4, -1))
        np.testing.assert_array_equal(
            buffer.rewards[t], info["agent_reward"].reshape(-1).astype(np.float32)
        )
        assert truncated.all() == time_limit[t]
        if time_limit[t]:
            obs = core.reset()
            if t + 1 < steps_per_slot:
                # The next row starts the new episode: it must not be what was stored.
                assert not np.allclose(buffer.next_observations[t], buffer.observations[t + 1])

    episodes = list(model.ep_info_buffer)
    num_episodes = steps_per_slot // SMALL["episode_length"]
    assert len(episodes) == num_episodes * n_envs * N
    for k, episode in enumerate(episodes):
        e, slot = divmod(k, n_envs * N)
        length = SMALL["episode_length"]
        assert episode["l"] == length
        expected = buffer.rewards[e * length : (e + 1) * length, slot].sum()
        assert episode["r"] == pytest.approx(expected, rel=1e-5)


@pytest.mark.parametrize("view", sorted(VIEWS))
def test_upstream_checks_pass_on_every_view(view):
    """SB3's own observation check (env_checker) on every slot of every step, VecCheckNan
    around the env, float32 rewards and bool dones of length num_envs."""
    venv = VecCheckNan(FACTORIES[view](n_envs=3, seed=1, **SMALL), raise_exception=True)
    for obs, rewards, dones, _ in rollout(venv, steps=12):
        assert obs.shape == (venv.num_envs, *venv.observation_space.shape)
        for slot_obs in obs:
            env_checker._check_obs(slot_obs, venv.observation_space, "step")
        if rewards is not None:
            assert rewards.dtype == np.float32 and rewards.shape == (venv.num_envs,)
            assert dones.dtype == bool and dones.shape == (venv.num_envs,)


# -- hand-computed rewards and episode statistics ------------------------------------------------


@pytest.mark.parametrize("reward_mode", ["team", "difference"])
def test_rewards_and_episode_return_by_hand(reward_mode):
    """Hovering UAVs that serve nobody: AoI is 1 + t after step t and each UAV spends
    ``e0 = C_min / C_max = 1 / (1 + 3 (40/200)^2) = 1 / 1.12``, so with lambda = 0.5 the team
    reward is ``-(0.5 (1 + t) + 0.5 * 2 * e0)`` and each UAV's difference reward ``-0.5 e0``
    (it saves no AoI and causes no collision). ``episode["r"]`` is the sum of the slot's own
    rewards: ``-(0.5 * (2 + 3 + 4 + 5 + 6) + 5 e0) = -14.4642857`` for the team reward,
    ``-2.5 e0 = -2.2321429`` for the difference reward."""
    e0 = 1.0 / 1.12
    venv = small_vec_env(n_envs=2, seed=0, wind_std_mps=0.0, reward_mode=reward_mode)
    venv.set_options(sleeping_layout())
    venv.reset()
    zeros = np.zeros((venv.num_envs, 2), dtype=np.float32)
    for t in range(1, 6):
        _, rewards, dones, infos = venv.step(zeros)
        team = -(0.5 * (1 + t) + e0)
        expected = team if reward_mode == "team" else -0.5 * e0
        np.testing.assert_allclose(rewards, np.full(4, expected, dtype=np.float32), rtol=1e-6)
        assert [info["team_reward"] for info in infos] == pytest.approx([team] * 4)
        assert [info["mean_aoi"] for info in infos] == [1.0 + t] * 4
        assert [info["energy"] for info in infos] == pytest.approx([e0] * 4)
        assert [info["served"] for info in infos] == [0] * 4
        assert [info["active_sensors"] for info in infos] == [0] * 4
        assert not any(info["collided"] for info in infos)
    assert dones.all()
    expected_return = -14.4642857 if reward_mode == "team" else -2.2321429
    for info in infos:
        assert info["episode"]["l"] == 5
        assert info["episode"]["r"] == pytest.approx(expected_return, abs=1e-6)
        assert info["episode"]["t"] >= 0.0


def test_centralized_reward_is_the_team_reward_and_infos_hold_arrays():
    e0 = 1.0 / 1.12
    venv = make_centralized_vec_env(n_envs=2, seed=0, wind_std_mps=0.0, **SMALL)
    venv.set_options(sleeping_layout())
    venv.reset()
    _, rewards, _, infos = venv.step(np.zeros((2, N, 2), dtype=np.float32))
    np.testing.assert_allclose(rewards, np.full(2, -(0.5 * 2 + e0), dtype=np.float32), rtol=1e-6)
    assert infos[1]["aoi"].tolist() == [2, 2, 2]
    assert infos[1]["energy"] == pytest.approx([e0, e0])
    assert infos[1]["served"].tolist() == [0, 0]


# -- seeding and distinct copies ---------------------------------------------------------------


def test_slots_are_copy_major_and_the_batch_is_seeded_once():
    venv = small_vec_env(n_envs=3, seed=10)
    per_copy = venv.split_slots(venv.reset())
    assert per_copy.shape == (3, N, venv.observation_space.shape[0])
    np.testing.assert_array_equal(
        per_copy, UAVAoIBatch(UAVAoIConfig(**SMALL), num_envs=3).reset(seed=10)
    )
    # With one copy the env is the PettingZoo env with the same seed.
    single = small_vec_env(n_envs=1, seed=10)
    env = uav_aoi_v0.parallel_env(**SMALL)
    np.testing.assert_array_equal(single.reset(), stacked(env.reset(seed=10)[0], env))


@pytest.mark.parametrize("seed", [0, None])
def test_copies_differ_after_reset_and_after_steps(seed):
    venv = small_vec_env(n_envs=2, seed=seed)
    transitions = rollout(venv, steps=8)  # crosses the episode boundary at step 5
    for obs, _, _, _ in transitions:
        per_copy = venv.split_slots(obs)
        assert not np.allclose(per_copy[0], per_copy[1])
    rewards = np.stack([venv.split_slots(r)[:, 0] for _, r, _, _ in transitions[1:]])
    assert not np.allclose(rewards[:, 0], rewards[:, 1])


def test_same_seed_gives_identical_trajectories_and_other_seed_differs():
    first = rollout(small_vec_env(seed=3), steps=12)
    assert_same_rollouts(first, rollout(small_vec_env(seed=3), steps=12))
    other = rollout(small_vec_env(seed=4), steps=12)
    assert not np.allclose(first[0][0], other[0][0])


def test_vec_env_seed_then_reset_reproduces_and_applies_once():
    venv = small_vec_env(seed=None)
    assert venv.seed(7) == [7, 7, 7, 7]
    first = rollout(venv, steps=7)
    venv.seed(7)
    assert_same_rollouts(first, rollout(venv, steps=7))
    # Without a new seed() the next reset continues the RNG instead of repeating the layout.
    assert not np.allclose(venv.reset(), first[0][0])
    assert_same_rollouts(first, rollout(small_vec_env(seed=7), steps=7))


def test_unseeded_env_follows_the_global_numpy_seed():
    np.random.seed(11)  # noqa: NPY002 (SB3's set_random_seed seeds the global RNG)
    first = small_vec_env(seed=None).reset()
    np.random.seed(11)  # noqa: NPY002
    np.testing.assert_array_equal(small_vec_env(seed=None).reset(), first)


def test_model_set_random_seed_reseeds_the_vec_env():
    model = TD3("MlpPolicy", small_vec_env(seed=123), seed=5, learning_starts=10, buffer_size=100)
    model.learn(4 * 3)  # reset happens after SB3 seeded the env with 5
    expected = UAVAoIBatch(UAVAoIConfig(**SMALL), num_envs=2).reset(seed=5)
    np.testing.assert_array_equal(model.replay_buffer.observations[0], expected.reshape(4, -1))


# -- truncation, terminal observation and infos ------------------------------------------------


def test_time_limit_sets_truncated_terminal_observation_and_keeps_step_infos():
    venv = small_vec_env(n_envs=2, seed=0, monitor=False)
    core = UAVAoIBatch(UAVAoIConfig(**SMALL), num_envs=2)
    core.reset(seed=0)
    obs = venv.reset()
    assert venv.reset_infos == [{"mean_aoi": 1.0}] * 4
    rng = np.random.default_rng(0)
    for t in range(SMALL["episode_length"]):
        actions = random_actions(rng, venv)
        obs, _, dones, infos = venv.step(actions)
        core_obs, _, _, core_info = core.step(venv.split_slots(actions))
        last = t == SMALL["episode_length"] - 1
        assert dones.dtype == bool
        np.testing.assert_array_equal(dones, np.full(4, last))
        assert all(("TimeLimit.truncated" in info) == last for info in infos)
        assert all(("terminal_observation" in info) == last for info in infos)
        assert not any("episode" in info for info in infos)  # monitor=False
    assert all(info["TimeLimit.truncated"] is True for info in infos)
    terminal = np.stack([info["terminal_observation"] for info in infos])
    np.testing.assert_array_equal(terminal, core_obs.reshape(4, -1))
    np.testing.assert_array_equal(obs, core.reset().reshape(4, -1))
    # The last step's own mean_aoi, not the value after the reset.
    final_aoi = np.repeat(core_info["mean_aoi"], N).tolist()
    assert min(final_aoi) > 1.0
    assert [info["mean_aoi"] for info in infos] == final_aoi
    assert venv.reset_infos == [{"mean_aoi": 1.0}] * 4


def test_infos_have_the_keys_of_the_previous_vec_envs():
    """Per slot, the PettingZoo agent's info keys; per copy (centralized), the core's."""
    local = small_vec_env(n_envs=1)
    local.reset()
    env = uav_aoi_v0.parallel_env(**SMALL)
    env.reset(seed=0)
    env_infos = env.step({agent: np.zeros(2) for agent in env.agents})[4]
    infos = local.step(np.zeros((N, 2), dtype=np.float32))[3]
    assert [info.keys() for info in infos] == [info.keys() for info in env_infos.values()]
    centralized = make_centralized_vec_env(n_envs=1, seed=0, **SMALL)
    centralized.reset()
    gym_env = UAVAoICentralizedEnv(**SMALL)
    gym_env.reset(seed=0)
    gym_info = gym_env.step(np.zeros((N, 2)))[4]
    info = centralized.step(np.zeros((1, N, 2), dtype=np.float32))[3][0]
    assert info.keys() == gym_info.keys()


def test_reset_infos_reachable_through_vec_monitor():
    venv = VecMonitor(small_vec_env(monitor=False))
    assert isinstance(venv.unwrapped, UAVVecEnv)
    venv.reset()
    assert venv.unwrapped.reset_infos == [{"mean_aoi": 1.0}] * 4
    bridge = small_bridge()
    assert isinstance(bridge, VecMonitor) and isinstance(bridge.unwrapped, AgentSlotVecEnv)
    bridge.reset()
    assert [info["mean_aoi"] for info in bridge.unwrapped.reset_infos] == [1.0] * 4


# -- attributes, methods, wrappers -------------------------------------------------------------


def test_get_set_attr_env_method_and_env_is_wrapped():
    config = UAVAoIConfig(**SMALL)
    venv = make_uav_vec_env(config, n_envs=2, seed=0)
    venv.reset()
    assert venv.get_attr("config") == [config] * 4
    assert venv.get_attr("render_mode") == [None] * 4
    assert venv.get_attr("index", indices=[0, 1, 2, 3]) == [0, 0, 1, 1]
    assert venv.has_attr("config") and not venv.has_attr("no_such_attribute")
    with pytest.raises(AttributeError):
        venv.get_attr("no_such_attribute")
    positions = venv.get_attr("uav_positions", indices=[1, 2])
    np.testing.assert_array_equal(positions[0], venv.core.uav_positions_m[0])
    np.testing.assert_array_equal(positions[1], venv.core.uav_positions_m[1])
    assert not positions[0].flags.writeable

    single = make_uav_vec_env(config, n_envs=1, seed=0)
    single.reset()
    env = uav_aoi_v0.parallel_env(config)
    env.reset(seed=0)
    np.testing.assert_array_equal(single.env_method("state", indices=[1])[0], env.state())
    states = venv.env_method("state", indices=[0, 1, 2])
    np.testing.assert_array_equal(states[0], states[1])
    assert not np.allclose(states[0], states[2])

    venv.set_attr("label", "copy one", indices=[3])
    assert venv.get_attr("label", indices=[2, 3]) == ["copy one"] * 2
    assert not venv.has_attr("label")  # copy 0 was not touched
    with pytest.raises(ValueError, match="slot indices"):
        venv.get_attr("config", indices=[4])

    assert venv.env_is_wrapped(Monitor) == [False] * 4
    assert venv.env_is_wrapped(JointObservationWrapper, indices=[0]) == [False]


def test_bridge_get_set_attr_env_method_and_env_is_wrapped():
    """Fix (d) of AgentSlotVecEnv: they act on each copy's ParallelEnv."""
    config = UAVAoIConfig(**SMALL)
    venv = pettingzoo_vec_env(uav_aoi_v0.parallel_env(config), n_envs=2, seed=0)
    venv.reset()
    assert venv.get_attr("config") == [config] * 4
    assert venv.has_attr("config") and not venv.has_attr("no_such_attribute")
    states = venv.env_method("state", indices=[0, 1, 2])
    env = uav_aoi_v0.parallel_env(config)
    env.reset(seed=0)
    np.testing.assert_array_equal(states[0], env.state())
    np.testing.assert_array_equal(states[1], env.state())
    assert not np.allclose(states[0], states[2])
    venv.set_attr("label", "copy one", indices=[3])
    assert venv.get_attr("label", indices=[2, 3]) == ["copy one"] * 2
    assert not venv.has_attr("label")
    assert venv.env_is_wrapped(Monitor) == [False] * 4
    joint = small_bridge(wrapper=JointObservationWrapper)
    assert joint.env_is_wrapped(JointObservationWrapper) == [True] * 4
    assert joint.get_attr("config") == [config] * 4


def test_joint_view_is_the_wrappers_and_the_cores_joint_observation():
    venv = make_cadtc_vec_env(n_envs=2, seed=4, **SMALL)
    env = JointObservationWrapper(uav_aoi_v0.parallel_env(**SMALL))
    assert venv.observation_space == env.observation_space("uav_0")
    assert venv.action_space == env.action_space("uav_0")
    core = UAVAoIBatch(UAVAoIConfig(**SMALL), num_envs=2)
    core.reset(seed=4)
    np.testing.assert_array_equal(venv.split_slots(venv.reset()), core_joint_observations(core))
    rng = np.random.default_rng(0)
    for _ in range(3):
        actions = random_actions(rng, venv)
        core.step(venv.split_slots(actions))
        np.testing.assert_array_equal(
            venv.split_slots(venv.step(actions)[0]), core_joint_observations(core)
        )
    single = make_cadtc_vec_env(n_envs=1, seed=4, **SMALL)
    np.testing.assert_array_equal(single.reset(), stacked(env.reset(seed=4)[0], env))


def test_pettingzoo_wrapper_hook_goes_through_the_bridge():
    venv = make_uav_vec_env(n_envs=2, seed=4, pettingzoo_wrapper=JointObservationWrapper, **SMALL)
    assert isinstance(venv.unwrapped, AgentSlotVecEnv)
    env = JointObservationWrapper(uav_aoi_v0.parallel_env(**SMALL))
    assert venv.observation_space == env.observation_space("uav_0")
    per_copy = venv.unwrapped.split_slots(venv.reset())
    np.testing.assert_array_equal(per_copy[1], stacked(env.reset(seed=5)[0], env))


def test_set_options_per_copy_for_next_reset_only():
    venv = small_vec_env(n_envs=2, seed=0)
    layouts = [np.array([[10.0, 20.0], [30.0, 40.0]]), np.array([[50.0, 60.0], [70.0, 80.0]])]
    venv.set_options([{"uav_positions": layout} for layout in layouts])
    venv.reset()
    for copy, layout in enumerate(layouts):
        np.testing.assert_array_equal(venv.get_attr("uav_positions", copy * N)[0], layout)
    venv.reset()
    assert not np.allclose(venv.get_attr("uav_positions", 0)[0], layouts[0])
    # SB3's form: one dict per slot, copy i takes slot i * N's.
    venv.set_options([{"uav_positions": layouts[s // N]} for s in range(venv.num_envs)])
    venv.reset()
    np.testing.assert_array_equal(venv.get_attr("uav_positions", 2)[0], layouts[1])
    # One dict for every copy, positions shared or per copy.
    venv.set_options({"uav_positions": layouts[0]})
    venv.reset()
    np.testing.assert_array_equal(venv.core.uav_positions_m, np.stack([layouts[0]] * 2))
    venv.set_options({"uav_positions": np.stack(layouts[::-1])})
    venv.reset()
    np.testing.assert_array_equal(venv.core.uav_positions_m, np.stack(layouts[::-1]))
    with pytest.raises(ValueError, match="options"):
        venv.set_options([{}, {}, {}])
    with pytest.raises(ValueError, match="every copy or for none"):
        venv.set_options([{"uav_positions": layouts[0]}, {}])
    with pytest.raises(ValueError, match="same shape"):
        venv.set_options([{"uav_positions": layouts[0]}, {"uav_positions": np.zeros((3, 2))}])


def test_bridge_set_options_per_copy_for_next_reset_only():
    venv = small_bridge(n_envs=2, seed=0)
    layouts = [np.array([[10.0, 20.0], [30.0, 40.0]]), np.array([[50.0, 60.0], [70.0, 80.0]])]
    venv.set_options([{"uav_positions": layout} for layout in layouts])
    venv.reset()
    for copy, layout in enumerate(layouts):
        np.testing.assert_array_equal(venv.get_attr("uav_positions", copy * N)[0], layout)
    venv.reset()
    assert not np.allclose(venv.get_attr("uav_positions", 0)[0], layouts[0])


# -- shapes, slot helpers, checks --------------------------------------------------------------


@pytest.mark.parametrize(("n_envs", "overrides"), [(1, {}), (3, {"num_uavs": 2}), (2, SMALL)])
def test_num_envs_is_copies_times_uavs(n_envs, overrides):
    venv = make_uav_vec_env(n_envs=n_envs, seed=0, **overrides)
    num_uavs = UAVAoIConfig(**overrides).num_uavs
    assert venv.num_envs == n_envs * num_uavs
    assert (venv.num_copies, venv.slots_per_env) == (n_envs, num_uavs)
    env = uav_aoi_v0.parallel_env(**overrides)
    assert venv.observation_space == env.observation_space("uav_0")
    assert venv.action_space == env.action_space("uav_0")
    assert venv.reset().shape == (n_envs * num_uavs, *env.observation_space("uav_0").shape)


@pytest.mark.parametrize("n_envs", [1, 3])
def test_centralized_spaces_and_shapes_are_the_centralized_envs(n_envs):
    venv = make_centralized_vec_env(n_envs=n_envs, seed=0, num_uavs=3)
    gym_env = UAVAoICentralizedEnv(num_uavs=3)
    assert venv.observation_space == gym_env.observation_space
    assert venv.action_space == gym_env.action_space
    assert venv.observation_space.shape == (3, 16) and venv.action_space.shape == (3, 2)
    assert (venv.num_envs, venv.num_copies, venv.slots_per_env) == (n_envs, n_envs, 1)
    assert venv.reset().shape == (n_envs, 3, 16)
    assert maddpg_make_centralized_vec_env is make_centralized_vec_env


def test_centralized_view_replays_the_previous_dummy_vec_env():
    """Step for step over two episodes, the old DummyVecEnv of UAVAoICentralizedEnv (+
    VecMonitor) with seed 3 gives the same observations, rewards, dones, terminal
    observations and info arrays as the native centralized view with seed 3."""
    old = VecMonitor(DummyVecEnv([lambda: UAVAoICentralizedEnv(**SMALL)]))
    old.seed(3)
    new = make_centralized_vec_env(n_envs=1, seed=3, **SMALL)
    for (obs_a, rew_a, done_a, infos_a), (obs_b, rew_b, done_b, infos_b) in zip(
        rollout(old, 12), rollout(new, 12), strict=True
    ):
        np.testing.assert_array_equal(obs_a, obs_b)
        np.testing.assert_array_equal(rew_a, rew_b)
        np.testing.assert_array_equal(done_a, done_b)
        for info_a, info_b in zip(infos_a or [], infos_b or [], strict=True):
            # DummyVecEnv sets TimeLimit.truncated on every step, the native env at the end.
            if not info_a.get("TimeLimit.truncated", True):
                del info_a["TimeLimit.truncated"]
            assert_same_infos([info_a], [info_b])


def test_split_and_merge_slots_and_slot_agent():
    venv = small_vec_env(n_envs=3)
    flat = np.arange(6 * 4).reshape(6, 4)
    split = venv.split_slots(flat)
    assert split.shape == (3, N, 4)
    np.testing.assert_array_equal(split[1, 0], flat[2])
    np.testing.assert_array_equal(venv.merge_slots(split), flat)
    assert [venv.slot_agent(s) for s in (0, 3, 5)] == [(0, "uav_0"), (1, "uav_1"), (2, "uav_1")]
    with pytest.raises(ValueError, match="num_envs"):
        venv.split_slots(np.zeros((5, 4)))
    with pytest.raises(ValueError, match="n_envs, slots_per_env"):
        venv.merge_slots(np.zeros((3, 3, 4)))
    with pytest.raises(ValueError, match="slot"):
        venv.slot_agent(6)
    centralized = make_centralized_vec_env(n_envs=3, **SMALL)
    assert centralized.split_slots(np.arange(3)).shape == (3, 1)
    assert centralized.slot_agent(2) == (2, None)
    bridge = small_bridge(n_envs=3).unwrapped
    assert [bridge.slot_agent(s) for s in (0, 3, 5)] == [(0, "uav_0"), (1, "uav_1"), (2, "uav_1")]


def test_actions_are_checked_before_stepping_naming_slot_copy_and_agent():
    venv = small_vec_env(n_envs=2)
    venv.reset()
    before = venv.core.uav_positions_m.copy()
    with pytest.raises(ValueError, match=r"shape \(4, 2\)"):
        venv.step(np.zeros((2, N, 2), dtype=np.float32))
    actions = np.zeros((4, 2), dtype=np.float32)
    actions[3, 0] = np.inf  # slot 3 = copy 1, uav_1
    with pytest.raises(ValueError, match=r"slot 3 \(copy 1, uav_1\) is not finite"):
        venv.step(actions)
    centralized = make_centralized_vec_env(n_envs=2, **SMALL)
    centralized.reset()
    joint = np.zeros((2, N, 2), dtype=np.float32)
    joint[1, 0, 1] = np.nan
    with pytest.raises(ValueError, match=r"slot 1 \(copy 1, uav_0\) is not finite"):
        centralized.step(joint)
    np.testing.assert_array_equal(venv.core.uav_positions_m, before)  # nothing was stepped
    assert venv.core.time_step == 0


def core_state(core: UAVAoIBatch) -> dict:
    return {
        "uav_positions_m": core.uav_positions_m.copy(),
        "aoi_slots": core.aoi_slots.copy(),
        "remaining_bits": core.remaining_bits.copy(),
        "time_step": core.time_step,
        "rng": core.np_random.bit_generator.state,
    }


@pytest.mark.parametrize("view", sorted(FACTORIES))
def test_bad_actions_name_slot_and_expected_shape_and_change_nothing(view):
    venv = FACTORIES[view](n_envs=2, seed=0, **SMALL)
    venv.reset()
    shape, slot_shape = (venv.num_envs, *venv.action_space.shape), venv.action_space.shape
    venv.step(np.zeros(shape, dtype=np.float32))
    before = core_state(venv.core)
    last = venv.num_envs - 1
    owner = r"copy 1" if view == "centralized" else r"copy 1, uav_1"
    ragged = [np.zeros(slot_shape)] * last + [np.zeros(3)]
    nan = np.zeros(shape)
    nan[last, -1] = np.nan
    expected = rf"shape \({shape[0]}, {', '.join(map(str, slot_shape))}\) \(num_envs="
    cases = [
        # Before: bool and complex actions were accepted, strings raised numpy's isfinite error.
        (np.ones(shape, dtype=bool), TypeError, rf"real numbers .*{expected}.*got dtype bool"),
        (np.ones(shape, dtype=complex), TypeError, r"got dtype complex128"),
        (np.full(shape, "a"), TypeError, r"got dtype <U1"),
        (None, TypeError, r"got dtype object"),
        (ragged, ValueError, rf"action of slot {last} \({owner}\) must have shape .*got \(3,\)"),
        (np.zeros((3,)), ValueError, rf"actions must have {expected}.*got \(3,\)"),
        (nan, ValueError, rf"slot {last} \({'copy 1' if view == 'centralized' else owner}"),
    ]
    for actions, error, match in cases:
        with pytest.raises(error, match=match):
            venv.step(actions)
        after = core_state(venv.core)
        for key, value in before.items():
            np.testing.assert_equal(after[key], value, err_msg=f"{key} after {actions!r}")
    venv.step(np.ones(shape, dtype=np.int64))  # integers are fine, and the env still steps
    assert venv.core.time_step == before["time_step"] + 1


def test_set_options_rejects_what_is_not_dicts():
    venv = small_vec_env()
    with pytest.raises(TypeError, match=r"options must be None, a dict or a list of n_envs=2"):
        venv.set_options("x")
    with pytest.raises(TypeError, match=r"options must be dicts \(or None\), got 3 .* index 1"):
        venv.set_options([{}, 3])


def test_vec_check_nan_passes_clean_data_and_catches_nan_actions():
    venv = VecCheckNan(small_vec_env(), raise_exception=True)
    rollout(venv, steps=6)
    actions = np.zeros((venv.num_envs, 2), dtype=np.float32)
    actions[1, 0] = np.nan
    with pytest.raises(ValueError, match="nan"):
        venv.step(actions)


@pytest.mark.parametrize("bridge", [False, True])
def test_render_tiles_one_frame_per_copy(bridge):
    if bridge:
        parallel_env = uav_aoi_v0.parallel_env(**SMALL, render_mode="rgb_array")
        venv = pettingzoo_vec_env(parallel_env, n_envs=2, seed=0)
    else:
        venv = small_vec_env(n_envs=2, render_mode="rgb_array")
    venv.reset()
    venv.step(np.zeros((venv.num_envs, 2), dtype=np.float32))
    images = venv.unwrapped.get_images()
    assert len(images) == venv.num_envs
    frame = images[0]
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    np.testing.assert_array_equal(images[1], frame)  # slots 0 and 1 are copy 0
    assert not np.array_equal(images[2], frame)
    tiled = venv.render()
    assert (
        tiled.ndim == 3 and tiled.shape[0] * tiled.shape[1] == 2 * frame.shape[0] * frame.shape[1]
    )
    venv.close()


def test_copy_zero_renders_like_the_pettingzoo_env():
    venv = make_uav_vec_env(n_envs=1, seed=2, render_mode="rgb_array", **SMALL)
    env = uav_aoi_v0.parallel_env(**SMALL, render_mode="rgb_array")
    venv.reset()
    env.reset(seed=2)
    venv.step(np.full((N, 2), 0.5, dtype=np.float32))
    env.step({agent: np.full(2, 0.5, dtype=np.float32) for agent in env.agents})
    np.testing.assert_array_equal(venv.get_images()[0], env.render())


def test_images_need_the_rgb_array_mode():
    venv = small_vec_env()
    venv.reset()
    with pytest.warns(UserWarning, match="rgb_array"):
        assert venv.get_images() == [None] * 4


@pytest.mark.parametrize("n_envs", [0, -1, 1.5, True])
@pytest.mark.parametrize("factory", sorted(FACTORIES))
def test_bad_n_envs_raises(n_envs, factory):
    with pytest.raises(ValueError, match="n_envs"):
        FACTORIES[factory](n_envs=n_envs)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"num_uav": 3}, "num_uav"),
        ({"num_uavs": 0}, "num_uavs"),
        ({"seed": -1}, "seed"),
        ({"seed": 1.5}, "seed"),
        ({"render_mode": "ansi"}, "render_mode"),
        ({"pettingzoo_wrapper": lambda env: object()}, "ParallelEnv"),
    ],
)
def test_bad_arguments_raise_value_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        make_uav_vec_env(**kwargs)


def test_bad_view_raises():
    with pytest.raises(ValueError, match="view must be one of"):
        UAVVecEnv(UAVAoIConfig(**SMALL), view="global")
    with pytest.raises(ValueError, match="another scenario"):
        UAVVecEnv(UAVAoIConfig(**SMALL), view=LocalView(UAVAoIConfig()))


# -- the SuperSuit bridge: the same transitions as the native env ---------------------------


@pytest.mark.parametrize(
    ("view", "wrapper", "overrides"),
    [
        ("local", None, {}),
        ("local", None, {"reward_mode": "difference"}),
        ("joint", JointObservationWrapper, {}),
    ],
)
def test_bridge_gives_the_native_transitions(view, wrapper, overrides):
    """Over three episodes, step for step: observations, rewards, dones, terminal
    observations, TimeLimit.truncated, infos and episode statistics. With one copy the two
    are the same env; the bridge's copy i is the native env seeded with ``seed + i``."""
    bridge = small_bridge(n_envs=2, seed=6, wrapper=wrapper, **overrides)
    natives = [FACTORIES[view](n_envs=1, seed=6 + i, **SMALL, **overrides) for i in range(2)]
    assert bridge.observation_space == natives[0].observation_space
    rng = np.random.default_rng(1)
    obs = bridge.reset()
    native_obs = [native.reset() for native in natives]
    np.testing.assert_array_equal(obs, np.concatenate(native_obs))
    ended = 0
    for _ in range(3 * SMALL["episode_length"]):
        actions = random_actions(rng, bridge)
        obs, rewards, dones, infos = bridge.step(actions)
        steps = [native.step(actions[i * N : (i + 1) * N]) for i, native in enumerate(natives)]
        native_obs, native_rewards, native_dones, native_infos = zip(*steps, strict=True)
        np.testing.assert_array_equal(obs, np.concatenate(native_obs))
        np.testing.assert_array_equal(rewards, np.concatenate(native_rewards))
        np.testing.assert_array_equal(dones, np.concatenate(native_dones))
        assert_same_infos(infos, [info for copy_infos in native_infos for info in copy_infos])
        ended += int(dones.all())
    assert ended == 3
    single = small_bridge(n_envs=1, seed=6, wrapper=wrapper, **overrides)
    native = FACTORIES[view](n_envs=1, seed=6, **SMALL, **overrides)
    assert_same_rollouts(rollout(single, 12), rollout(native, 12))


class ReusedBufferWrapper(BaseParallelWrapper):
    """Returns observations as views of one buffer it overwrites on every step and reset."""

    def _into_buffer(self, observations):
        if not hasattr(self, "buffer"):
            self.buffer = stacked(observations, self.env).copy()
        self.buffer[:] = stacked(observations, self.env)
        return {agent: self.buffer[n] for n, agent in enumerate(self.env.possible_agents)}

    def reset(self, seed=None, options=None):
        observations, infos = self.env.reset(seed=seed, options=options)
        return self._into_buffer(observations), infos

    def step(self, actions):
        observations, *rest = self.env.step(actions)
        return self._into_buffer(observations), *rest


def test_bridge_terminal_observation_survives_a_wrapper_that_reuses_its_buffer():
    plain = small_bridge(n_envs=1, seed=2)
    reused = small_bridge(n_envs=1, seed=2, wrapper=ReusedBufferWrapper)
    plain_steps, reused_steps = rollout(plain, 5)[1:], rollout(reused, 5)[1:]
    for (obs_a, *_), (obs_b, *_) in zip(plain_steps, reused_steps, strict=True):
        np.testing.assert_array_equal(obs_a, obs_b)
    obs_b, infos_a, infos_b = reused_steps[-1][0], plain_steps[-1][3], reused_steps[-1][3]
    terminal = [info["terminal_observation"] for info in infos_b]
    np.testing.assert_array_equal(terminal, [info["terminal_observation"] for info in infos_a])
    assert not np.allclose(terminal, obs_b)


def test_bridge_seeds_copy_i_with_seed_plus_i_and_sb3_can_seed_it():
    venv = small_bridge(n_envs=2, seed=None)
    assert venv.seed(7) == [7, 7, 8, 8]
    model = TD3("MlpPolicy", small_bridge(seed=123), seed=5, learning_starts=10, buffer_size=100)
    model.learn(4 * 3)
    env = uav_aoi_v0.parallel_env(**SMALL)
    np.testing.assert_array_equal(
        model.replay_buffer.observations[0, N : 2 * N], stacked(env.reset(seed=6)[0], env)
    )


def test_bridge_is_the_top_level_function_and_its_slots_are_the_native_ones():
    assert sb3_uav.pettingzoo_vec_env is pettingzoo_vec_env
    # One piece of slot bookkeeping for both VecEnvs.
    assert AgentSlotVecEnv.split_slots is UAVVecEnv.split_slots
    assert AgentSlotVecEnv.merge_slots is UAVVecEnv.merge_slots
    with pytest.raises(ValueError, match="n_envs"):
        pettingzoo_vec_env(uav_aoi_v0.parallel_env(**SMALL), n_envs=0)


@pytest.mark.slow
def test_td3_parameter_sharing_on_mpe2_simple_spread():
    """The bridge on another PettingZoo env: MPE2's simple_spread (3 agents, continuous)."""
    simple_spread = pytest.importorskip("mpe2.simple_spread_v4")
    parallel_env = simple_spread.parallel_env(N=3, max_cycles=25, continuous_actions=True)
    venv = pettingzoo_vec_env(parallel_env, n_envs=2, seed=0)
    assert venv.num_envs == 6
    model = TD3("MlpPolicy", venv, seed=0, learning_starts=60, batch_size=32, buffer_size=1_000)
    model.learn(300)
    assert model.num_timesteps == 300
    assert model.replay_buffer.pos == 50
    # 50 steps per slot = 2 episodes of 25: every slot finished both, timeouts included.
    assert len(model.ep_info_buffer) == 2 * 6
    assert all(episode["l"] == 25 for episode in model.ep_info_buffer)
    assert model.replay_buffer.timeouts[:50].sum() == 2 * 6


# -- the benchmark runs ------------------------------------------------------------------------


def test_throughput_benchmark_smoke():
    path = Path(__file__).resolve().parents[1] / "perf" / "vec_env_throughput.py"
    spec = importlib.util.spec_from_file_location("perf_vec_env_throughput", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    report = module.main(["--n-envs", "1", "2", "--min-time", "0.01", "--repeats", "1"])
    impls = {(row["impl"], row["num_envs"]) for row in report["results"]}
    for impl in ("core", "native local", "native joint", "native centralized"):
        assert {(impl, 1), (impl, 2)} <= impls
    assert {("supersuit local", 2), ("supersuit joint", 2)} <= impls
    assert set(report["summary"]["n_envs=2"]) >= {
        "native local / supersuit local",
        "core / native local",
    }
