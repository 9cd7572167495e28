"""The target action space: the controller's hand-computed velocities, the VecEnv wrapper,
the learners that act in it, and their evaluation."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium import spaces
from sb3_uav.envs import UAVAoIBatch, UAVAoIConfig
from sb3_uav.envs.observation import ObservationLayout
from sb3_uav.envs.target_actions import (
    is_target_action_space,
    speed_levels,
    target_action_space,
    target_velocities,
)

from sb3_uav.evaluation import evaluate_on_heldout
from sb3_uav.learners.factory import make_model
from sb3_uav.learners.registry import get_learner
from sb3_uav.vec_env import TargetActions, UAVVecEnv, learner_action_space, make_view

CONFIG = UAVAoIConfig(wind_std_mps=0.0)


def observation(*sensors: tuple[float, float, float, float]) -> np.ndarray:
    """A local observation of CONFIG with the given ``(dx_m, dy_m, aoi, valid)`` SN slots."""
    layout = ObservationLayout.from_config(CONFIG)
    obs = np.zeros(layout.size, dtype=np.float32)
    obs[layout.own_slice] = 0.5
    area = CONFIG.area_size_m
    for slot, (dx, dy, aoi, valid) in enumerate(sensors):
        start = layout.sensors_slice.start + 4 * slot
        obs[start : start + 4] = [dx / area, dy / area, aoi, valid]
    return obs


def test_the_space_is_an_observed_sn_or_hover_and_a_speed():
    space = target_action_space(CONFIG, num_speeds=3)
    assert space == spaces.MultiDiscrete([CONFIG.observed_sensors + 1, 3])
    assert is_target_action_space(space, CONFIG)
    assert not is_target_action_space(spaces.Box(-1, 1, (2,)), CONFIG)
    np.testing.assert_allclose(speed_levels(3), [1 / 3, 2 / 3, 1.0])
    with pytest.raises(ValueError, match="num_speeds must be an integer >= 1"):
        target_action_space(CONFIG, num_speeds=0)


def test_a_far_sn_is_flown_at_the_chosen_speed_straight_at_it():
    obs = observation((90.0, 120.0, 0.5, 1.0), (-10.0, 0.0, 0.2, 1.0))
    # 150 m away: full speed is 40 m per slot, the half speed 20.
    full = target_velocities(obs[None], np.array([[0, 1]]), CONFIG)
    half = target_velocities(obs[None], np.array([[0, 0]]), CONFIG)
    np.testing.assert_allclose(full, [[0.6, 0.8]], rtol=1e-6)
    np.testing.assert_allclose(half, [[0.3, 0.4]], rtol=1e-6)


def test_a_near_sn_is_reached_in_one_slot_and_the_uav_stops_above_it():
    obs = observation((90.0, 120.0, 0.5, 1.0), (-10.0, 0.0, 0.2, 1.0))
    velocity = target_velocities(obs[None], np.array([[1, 1]]), CONFIG)
    np.testing.assert_allclose(velocity, [[-10.0 / 40.0, 0.0]], rtol=1e-6)
    core = UAVAoIBatch(CONFIG, num_envs=1)
    core.reset(seed=0)
    core.uav_positions_m[0, 0] = core.sensor_positions_m[0, 0] + [10.0, 0.0]
    actions = np.zeros((1, CONFIG.num_uavs, 2))
    actions[0, 0] = velocity[0]
    core.step(actions)
    np.testing.assert_allclose(core.uav_positions_m[0, 0], core.sensor_positions_m[0, 0])


def test_hover_and_an_empty_slot_stand_still():
    obs = observation((90.0, 120.0, 0.5, 1.0), (0.0, 0.0, 0.0, 0.0))
    hover = CONFIG.observed_sensors
    velocities = target_velocities(np.stack([obs, obs]), np.array([[hover, 1], [1, 1]]), CONFIG)
    np.testing.assert_array_equal(velocities, np.zeros((2, 2)))


def test_actions_out_of_range_are_refused():
    obs = observation((90.0, 120.0, 0.5, 1.0))[None]
    with pytest.raises(ValueError, match=r"a target must be in \[0, 2\]"):
        target_velocities(obs, np.array([[3, 0]]), CONFIG)
    with pytest.raises(ValueError, match=r"a speed must be in \[0, 2\)"):
        target_velocities(obs, np.array([[0, 2]]), CONFIG)
    with pytest.raises(ValueError, match="target actions must have shape"):
        target_velocities(obs, np.array([0, 0]), CONFIG)


def test_the_wrapper_steps_the_velocities_the_controller_gives():
    env = UAVVecEnv(CONFIG, 2, "joint", seed=0)
    wrapped = TargetActions(env)
    assert wrapped.action_space == target_action_space(CONFIG)
    observations = wrapped.reset()
    before = env.core.uav_positions_m.copy()
    actions = np.tile([0, 1], (wrapped.num_envs, 1))
    wrapped.step(actions)
    local = observations[:, : ObservationLayout.from_config(CONFIG).size]
    expected = target_velocities(local, actions, CONFIG).reshape(2, CONFIG.num_uavs, 2)
    moved = (env.core.uav_positions_m - before) / (CONFIG.max_speed_mps * CONFIG.slot_s)
    np.testing.assert_allclose(moved, expected, atol=1e-5)


def test_the_wrapper_refuses_the_centralized_view():
    with pytest.raises(ValueError, match="one slot per UAV"):
        TargetActions(UAVVecEnv(CONFIG, 1, "centralized", seed=0))


class _NearestAtFullSpeed:
    """A stub policy of target actions: every UAV takes its nearest SN at full speed."""

    def __init__(self, config: UAVAoIConfig) -> None:
        self.action_space = target_action_space(config)

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.tile([0, 1], (len(obs), 1)), state


class _SameInVelocities:
    """The same policy written in velocities with the controller."""

    def __init__(self, config: UAVAoIConfig) -> None:
        self.config = config

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        actions = np.tile([0, 1], (len(obs), 1))
        return target_velocities(obs, actions, self.config), state


def test_evaluation_flies_a_target_policy_with_the_controller():
    targets = evaluate_on_heldout(_NearestAtFullSpeed(CONFIG), CONFIG, n_episodes=3, seed=1)
    velocities = evaluate_on_heldout(_SameInVelocities(CONFIG), CONFIG, n_episodes=3, seed=1)
    np.testing.assert_array_equal(targets.episode_return, velocities.episode_return)


@pytest.mark.parametrize("algo", ["ippo-targets", "mappo-targets", "cadtc-ppo-targets"])
def test_target_learners_train_and_evaluate_in_the_target_space(algo):
    config = UAVAoIConfig(num_uavs=3, num_sensors=4, episode_length=5)
    model = make_model(algo, config=config, n_envs=2, seed=0, n_steps=5, n_epochs=1)
    assert is_target_action_space(model.action_space, config)
    learner = get_learner(algo)
    view = make_view(learner, config, with_state=algo == "mappo-targets")
    assert learner_action_space(learner, view) == model.action_space
    model.learn(2 * 3 * 5 * 2)
    result = evaluate_on_heldout(model, config, n_episodes=2, seed=1)
    assert np.isfinite(result.episode_return).all()
