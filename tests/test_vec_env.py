"""The SB3 parameter-sharing VecEnv and its fixes of SuperSuit 3.11's defects."""

from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.utils.wrappers import BaseParallelWrapper
from stable_baselines3 import DDPG, TD3
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import VecCheckNan, VecMonitor

from envs import UAVAoIConfig, uav_aoi_v0
from envs.uav_aoi.joint_observation import JointObservationWrapper
from sb3_uav.vec_env import AgentSlotVecEnv, make_cadtc_vec_env, make_uav_vec_env

# Small and fast: 2 UAVs, 3 sensors, episodes of 5 steps.
SMALL = {"episode_length": 5, "num_uavs": 2, "num_sensors": 3}
N = SMALL["num_uavs"]


def small_vec_env(n_envs: int = 2, seed: int | None = 0, **kwargs):
    return make_uav_vec_env(n_envs=n_envs, seed=seed, **SMALL, **kwargs)


def stacked(observations: dict[str, np.ndarray], env) -> np.ndarray:
    return np.stack([observations[agent] for agent in env.possible_agents])


def random_actions(rng: np.random.Generator, num_envs: int) -> np.ndarray:
    return rng.uniform(-1.0, 1.0, (num_envs, 2)).astype(np.float32)


def rollout(venv, steps: int, action_seed: int = 0) -> list[tuple]:
    """``(obs, rewards, dones, infos)`` of ``steps`` steps after ``reset()``."""
    rng = np.random.default_rng(action_seed)
    transitions = [(venv.reset(), None, None, None)]
    for _ in range(steps):
        transitions.append(venv.step(random_actions(rng, venv.num_envs)))
    return transitions


def assert_same_rollouts(first: list[tuple], second: list[tuple]) -> None:
    for (obs_a, rew_a, done_a, infos_a), (obs_b, rew_b, done_b, infos_b) in zip(
        first, second, strict=True
    ):
        np.testing.assert_array_equal(obs_a, obs_b)
        np.testing.assert_array_equal(rew_a, rew_b)
        np.testing.assert_array_equal(done_a, done_b)
        for info_a, info_b in zip(infos_a or [], infos_b or [], strict=True):
            assert info_a.keys() == info_b.keys()
            if "terminal_observation" in info_a:
                np.testing.assert_array_equal(
                    info_a["terminal_observation"], info_b["terminal_observation"]
                )


# -- the algorithms run (fix a) --------------------------------------------------------------


@pytest.mark.parametrize("algo", [TD3, DDPG])
def test_off_policy_learns_with_seed_on_default_scenario(algo):
    venv = make_uav_vec_env(n_envs=2, seed=0)
    assert venv.num_envs == 2 * UAVAoIConfig().num_uavs
    model = algo("MlpPolicy", venv, seed=0, learning_starts=50, batch_size=32, buffer_size=1000)
    model.learn(100)
    assert model.num_timesteps == 100


@pytest.mark.parametrize("algo", [TD3, DDPG])
def test_replay_buffer_matches_independent_replay_with_timeouts_and_terminal_obs(algo):
    """Every stored transition equals a replay of its actions on a standalone ParallelEnv
    reset with seed ``0 + i`` (copy i); at the time limit ``timeouts == dones`` and next_obs is
    the terminal observation, not the next episode's first one; ``ep_info_buffer`` holds one
    episode per slot and episode with length T and return the sum of the team rewards."""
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

    for copy in range(n_envs):
        slots = slice(copy * N, (copy + 1) * N)
        env = uav_aoi_v0.parallel_env(**SMALL)
        obs, _ = env.reset(seed=copy)
        for t in range(steps_per_slot):
            np.testing.assert_array_equal(buffer.observations[t, slots], stacked(obs, env))
            sent = model.policy.unscale_action(buffer.actions[t, slots])
            obs, rewards, _, truncations, _ = env.step(dict(zip(env.agents, sent, strict=True)))
            np.testing.assert_array_equal(buffer.next_observations[t, slots], stacked(obs, env))
            np.testing.assert_array_equal(
                buffer.rewards[t, slots], np.float32(rewards[env.possible_agents[0]])
            )
            assert all(truncations.values()) == time_limit[t]
            if time_limit[t]:
                obs, _ = env.reset()
                if t + 1 < steps_per_slot:
                    # The next row starts the new episode: it must not be what was stored.
                    assert not np.allclose(
                        buffer.next_observations[t, slots], buffer.observations[t + 1, slots]
                    )

    episodes = list(model.ep_info_buffer)
    num_episodes = steps_per_slot // SMALL["episode_length"]
    assert len(episodes) == num_episodes * n_envs * N
    for k, episode in enumerate(episodes):
        e, slot = divmod(k, n_envs * N)
        length = SMALL["episode_length"]
        assert episode["l"] == length
        expected = buffer.rewards[e * length : (e + 1) * length, slot].sum()
        assert episode["r"] == pytest.approx(expected, rel=1e-5)


# -- seeding and distinct copies (fixes a, b) ----------------------------------------------------


def test_slots_are_copy_major_and_copy_i_is_seeded_with_seed_plus_i():
    venv = small_vec_env(n_envs=3, seed=10)
    per_copy = venv.split_slots(venv.reset())
    assert per_copy.shape == (3, N, venv.observation_space.shape[0])
    for copy in range(3):
        env = uav_aoi_v0.parallel_env(**SMALL)
        np.testing.assert_array_equal(per_copy[copy], stacked(env.reset(seed=10 + copy)[0], env))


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
    assert venv.seed(7) == [7, 7, 8, 8]
    first = rollout(venv, steps=7)
    venv.seed(7)
    assert_same_rollouts(first, rollout(venv, steps=7))
    # Without a new seed() the next reset continues the RNG instead of repeating the layout.
    assert not np.allclose(venv.reset(), first[0][0])
    assert_same_rollouts(first, rollout(small_vec_env(seed=7), steps=7))


def test_model_set_random_seed_reseeds_the_vec_env():
    model = TD3("MlpPolicy", small_vec_env(seed=123), seed=5, learning_starts=10, buffer_size=100)
    model.learn(4 * 3)  # reset happens after SB3 seeded the env with 5
    env = uav_aoi_v0.parallel_env(**SMALL)
    np.testing.assert_array_equal(
        model.replay_buffer.observations[0, N : 2 * N], stacked(env.reset(seed=6)[0], env)
    )


# -- truncation, terminal observation and infos (fix c) ---------------------------------------


def test_time_limit_sets_truncated_terminal_observation_and_keeps_step_infos():
    venv = small_vec_env(n_envs=2, seed=0, monitor=False)
    env = uav_aoi_v0.parallel_env(**SMALL)
    env_obs, _ = env.reset(seed=1)
    obs = venv.reset()
    assert [info["aoi_mean"] for info in venv.reset_infos] == [1.0] * 4
    rng = np.random.default_rng(0)
    for t in range(SMALL["episode_length"]):
        actions = random_actions(rng, venv.num_envs)
        obs, _, dones, infos = venv.step(actions)
        env_obs, _, _, _, env_infos = env.step(
            dict(zip(env.agents, venv.split_slots(actions)[1], strict=True))
        )
        last = t == SMALL["episode_length"] - 1
        assert dones.dtype == bool
        np.testing.assert_array_equal(dones, np.full(4, last))
        assert all(("TimeLimit.truncated" in info) == last for info in infos)
    assert all(info["TimeLimit.truncated"] is True for info in infos)
    terminal = np.stack([info["terminal_observation"] for info in infos[N:]])
    np.testing.assert_array_equal(terminal, stacked(env_obs, env))
    np.testing.assert_array_equal(venv.split_slots(obs)[1], stacked(env.reset()[0], env))
    # The last step's own aoi_mean, not the reset value SuperSuit would merge over it.
    final_aoi = env_infos["uav_0"]["aoi_mean"]
    assert final_aoi > 1.0
    assert [info["aoi_mean"] for info in infos[N:]] == [final_aoi] * N
    assert [info["aoi_mean"] for info in venv.reset_infos] == [1.0] * 4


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


def test_terminal_observation_survives_a_wrapper_that_reuses_its_buffer():
    plain = small_vec_env(n_envs=1, seed=2, monitor=False)
    reused = small_vec_env(n_envs=1, seed=2, monitor=False, pettingzoo_wrapper=ReusedBufferWrapper)
    plain_steps, reused_steps = rollout(plain, 5)[1:], rollout(reused, 5)[1:]
    for (obs_a, *_), (obs_b, *_) in zip(plain_steps, reused_steps, strict=True):
        np.testing.assert_array_equal(obs_a, obs_b)
    obs_b, infos_a, infos_b = reused_steps[-1][0], plain_steps[-1][3], reused_steps[-1][3]
    terminal = [info["terminal_observation"] for info in infos_b]
    np.testing.assert_array_equal(terminal, [info["terminal_observation"] for info in infos_a])
    assert not np.allclose(terminal, obs_b)


def test_reset_infos_reachable_through_vec_monitor():
    venv = small_vec_env()
    assert isinstance(venv, VecMonitor)
    assert isinstance(venv.unwrapped, AgentSlotVecEnv)
    venv.reset()
    assert [info["aoi_mean"] for info in venv.unwrapped.reset_infos] == [1.0] * 4


# -- attributes, methods, wrappers (fix d) ------------------------------------------------------


def test_get_set_attr_env_method_and_env_is_wrapped():
    config = UAVAoIConfig(**SMALL)
    venv = make_uav_vec_env(config, n_envs=2, seed=0)
    venv.reset()
    assert venv.get_attr("config") == [config] * 4
    assert venv.get_attr("render_mode") == [None] * 4
    assert venv.has_attr("config") and not venv.has_attr("no_such_attribute")
    with pytest.raises(AttributeError):
        venv.get_attr("no_such_attribute")
    positions = venv.get_attr("uav_positions", indices=[1, 2])
    np.testing.assert_array_equal(positions[0], venv.get_attr("uav_positions", 0)[0])
    assert not np.allclose(positions[0], positions[1])

    states = venv.env_method("state", indices=[0, 1, 2])
    env = uav_aoi_v0.parallel_env(config)
    env.reset(seed=0)
    np.testing.assert_array_equal(states[0], env.state())
    np.testing.assert_array_equal(states[1], env.state())
    assert not np.allclose(states[0], states[2])

    venv.set_attr("label", "copy one", indices=[3])
    assert venv.get_attr("label", indices=[2, 3]) == ["copy one"] * 2
    assert not venv.has_attr("label")  # copy 0 was not touched

    assert venv.env_is_wrapped(Monitor) == [False] * 4
    assert venv.env_is_wrapped(JointObservationWrapper) == [False] * 4
    joint = make_cadtc_vec_env(n_envs=2, seed=0, **SMALL)
    assert joint.env_is_wrapped(JointObservationWrapper) == [True] * 4
    assert joint.get_attr("config") == [config] * 4


def test_pettingzoo_wrapper_hook_gives_the_wrapped_observations():
    venv = make_cadtc_vec_env(n_envs=2, seed=4, **SMALL)
    env = JointObservationWrapper(uav_aoi_v0.parallel_env(**SMALL))
    assert venv.observation_space == env.observation_space("uav_0")
    per_copy = venv.split_slots(venv.reset())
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
    with pytest.raises(ValueError, match="options"):
        venv.set_options([{}, {}, {}])


# -- shapes, slot helpers, checks ----------------------------------------------------------------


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
    with pytest.raises(ValueError, match="slot"):
        venv.slot_agent(6)


def test_vec_check_nan_passes_clean_data_and_catches_nan_actions():
    venv = VecCheckNan(small_vec_env(), raise_exception=True)
    rollout(venv, steps=6)
    actions = np.zeros((venv.num_envs, 2), dtype=np.float32)
    actions[1, 0] = np.nan
    with pytest.raises(ValueError, match="nan"):
        venv.step(actions)


def test_render_tiles_one_frame_per_copy():
    venv = small_vec_env(n_envs=2, render_mode="rgb_array")
    venv.reset()
    frame = venv.unwrapped.get_images()[0]
    assert len(venv.unwrapped.get_images()) == venv.num_envs
    tiled = venv.render()
    assert (
        tiled.ndim == 3 and tiled.shape[0] * tiled.shape[1] == 2 * frame.shape[0] * frame.shape[1]
    )


@pytest.mark.parametrize("n_envs", [0, -1, 1.5, True])
def test_bad_n_envs_raises(n_envs):
    with pytest.raises(ValueError, match="n_envs"):
        make_uav_vec_env(n_envs=n_envs)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"num_uav": 3}, "num_uav"),
        ({"num_uavs": 0}, "num_uavs"),
        ({"seed": -1}, "seed"),
        ({"seed": 1.5}, "seed"),
        ({"pettingzoo_wrapper": lambda env: object()}, "ParallelEnv"),
    ],
)
def test_bad_arguments_raise_value_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        make_uav_vec_env(**kwargs)
