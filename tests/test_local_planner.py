"""The decentralized planner (``planner-local``): what each UAV knows, that its action depends
on nothing else, hand-built worlds, and the evaluate integration."""

from __future__ import annotations

import json

import numpy as np
import pytest
from sb3_uav.envs import UAVAoIBatch, UAVAoIConfig, physics

from sb3_uav.baselines.heuristics import make_heuristic
from sb3_uav.baselines.local_planner import LOCAL_NOTE, UNKNOWN_SENSOR_M, LocalPlannerPolicy
from sb3_uav.baselines.planner import PlannerPolicy
from sb3_uav.cli import commands as cli
from sb3_uav.evaluation import evaluate_on_heldout, sees_state

SMALL = UAVAoIConfig(num_uavs=3, num_sensors=6, area_size_m=120.0, episode_length=8)


def reset_core(config: UAVAoIConfig, num_envs: int = 4, seed: int = 0) -> UAVAoIBatch:
    core = UAVAoIBatch(config, num_envs=num_envs)
    core.reset(seed=seed)
    return core


def test_each_world_holds_the_uav_its_neighbours_and_the_sns_they_observe():
    config = UAVAoIConfig(num_uavs=5, num_sensors=10, observed_sensors=2, observed_uavs=1)
    core = reset_core(config, num_envs=3)
    planner = LocalPlannerPolicy(config)
    members, sensor_ids, known, radius_m = planner.local_worlds(core)
    separation = physics.uav_separation_m(core.uav_positions_m)
    distance = physics.pairwise_distance_m(core.uav_positions_m, core.sensor_positions_m)
    for copy in range(3):
        for uav in range(5):
            neighbour = int(np.argmin(separation[copy, uav]))
            assert sorted(members[copy, uav].tolist()) == sorted([uav, neighbour])
            seen = set()
            for member in (uav, neighbour):
                seen |= set(np.argsort(distance[copy, member], kind="stable")[:2].tolist())
            assert set(sensor_ids[copy, uav][known[copy, uav]].tolist()) == seen
            farthest = np.sort(distance[copy, uav])[1]
            assert radius_m[copy, uav] == pytest.approx(farthest)


def test_with_every_sn_and_uav_observed_every_world_is_the_whole_team():
    config = SMALL.replace(observed_sensors=6, observed_uavs=2)
    members, sensor_ids, known, _ = LocalPlannerPolicy(config).local_worlds(reset_core(config))
    np.testing.assert_array_equal(members, np.broadcast_to(np.arange(3), members.shape))
    np.testing.assert_array_equal(sensor_ids, np.broadcast_to(np.arange(6), sensor_ids.shape))
    assert known.all()


def test_a_uav_acts_on_nothing_its_joint_observation_leaves_out():
    """The AoI of an SN no member of UAV 0's world observes and every SN's remaining bits are
    not in its joint observation: changing them leaves its action as it is."""
    config = UAVAoIConfig(num_uavs=5, num_sensors=10, observed_sensors=2, observed_uavs=1)
    core = reset_core(config, num_envs=6, seed=3)
    planner = LocalPlannerPolicy(config)
    for _ in range(3):
        core.step(planner.act_on_state(core))
    _, sensor_ids, known, _ = planner.local_worlds(core)
    before = LocalPlannerPolicy(config)
    expected = before.act_on_state(core)[:, 0]
    changed = 0
    for copy in range(core.num_envs):
        unseen = np.setdiff1d(np.arange(10), sensor_ids[copy, 0][known[copy, 0]])
        core.aoi_slots[copy, unseen] += 7
        changed += unseen.size
    core.remaining_bits[:] = config.data_size_bits * 0.25
    assert changed > 0
    np.testing.assert_array_equal(LocalPlannerPolicy(config).act_on_state(core)[:, 0], expected)


def test_a_lone_uav_flies_straight_at_its_only_sn_then_stops_above_it():
    config = UAVAoIConfig(num_uavs=1, num_sensors=1, episode_length=5, observed_uavs=0)
    core = reset_core(config, num_envs=1)
    core.uav_positions_m[:] = [[20.0, 20.0]]
    core.sensor_positions_m[:] = [[20.0 + 3 * 40.0 * 0.6, 20.0 + 3 * 40.0 * 0.8]]
    velocities = LocalPlannerPolicy(config, unseen_sensors="absent").act_on_state(core)
    np.testing.assert_allclose(velocities, [[[0.6, 0.8]]])
    core.uav_positions_m[:] = core.sensor_positions_m - [[10.0, 0.0]]
    velocities = LocalPlannerPolicy(config, unseen_sensors="absent").act_on_state(core)
    np.testing.assert_allclose(velocities, [[[10.0 / 40.0, 0.0]]])


def test_the_spread_prior_puts_unseen_sns_outside_every_observed_disc():
    config = UAVAoIConfig(num_uavs=5, num_sensors=10)
    planner = LocalPlannerPolicy(config)
    core = reset_core(config, num_envs=5, seed=1)
    members, _, known, radius_m = planner.local_worlds(core)
    rows = np.arange(5)[:, None, None]
    uavs = core.uav_positions_m[rows, members]
    count = 10 - known.sum(axis=-1)
    placed = planner._unseen(core.uav_positions_m, uavs, radius_m[rows, members], count, 10)
    real = placed[..., 0] > UNKNOWN_SENSOR_M / 2
    np.testing.assert_array_equal(real.sum(axis=-1), count)
    to_members = np.linalg.norm(placed[..., None, :] - uavs[:, :, None, :, :], axis=-1)
    inside = to_members < radius_m[rows, members][:, :, None, :]
    assert not (inside & real[..., None]).any()


def test_padding_sns_are_never_targets_nor_counted():
    config = SMALL.replace(observed_sensors=1, observed_uavs=0)
    planner = LocalPlannerPolicy(config, unseen_sensors="absent")
    world = planner.planner
    uavs = np.array([[[30.0, 30.0]]])
    sensors = np.array([[[UNKNOWN_SENSOR_M, UNKNOWN_SENSOR_M]]])
    aoi, bits = np.array([[5]]), np.full((1, 1), config.data_size_bits)
    assert world.plan(uavs, sensors, aoi, bits, 3).tolist() == [[-2]]
    zero = world._team_reward(sensors, aoi, np.zeros((1, 1)), np.zeros((1, 1), dtype=bool))
    assert zero.tolist() == [0.0]


def test_the_world_reward_weighs_each_known_sn_as_the_team_reward_does():
    config = UAVAoIConfig(num_uavs=5, num_sensors=10, observed_uavs=1)
    world = LocalPlannerPolicy(config, unseen_sensors="absent").planner
    assert world.config.num_sensors == 4
    sensors = np.zeros((1, 4, 2))
    aoi = np.array([[2, 3, 4, 5]])
    energy = np.array([[0.5, 0.25]])
    reward = world._team_reward(sensors, aoi, energy, np.zeros((1, 2), dtype=bool))
    expected = -(config.aoi_weight * 14 / 10 + (1 - config.aoi_weight) * 0.75)
    assert reward[0] == pytest.approx(expected)


def test_local_planner_keeps_the_core_and_stays_in_the_unit_disc():
    core = reset_core(SMALL, num_envs=3, seed=2)
    state = [core.uav_positions_m.copy(), core.aoi_slots.copy(), core.remaining_bits.copy()]
    actions = LocalPlannerPolicy(SMALL).act_on_state(core)
    assert actions.shape == (3, 3, 2)
    assert (np.linalg.norm(actions, axis=-1) <= 1.0 + 1e-12).all()
    after = (core.uav_positions_m, core.aoi_slots, core.remaining_bits)
    for old, new in zip(state, after, strict=True):
        np.testing.assert_array_equal(old, new)


def test_local_planner_is_deterministic_and_its_memory_does_not_leak():
    planner = LocalPlannerPolicy(SMALL)
    first = evaluate_on_heldout(planner, SMALL, n_episodes=3, seed=4)
    again = evaluate_on_heldout(planner, SMALL, n_episodes=3, seed=4)
    fresh = evaluate_on_heldout(LocalPlannerPolicy(SMALL), SMALL, n_episodes=3, seed=4)
    for result in (again, fresh):
        np.testing.assert_array_equal(result.episode_return, first.episode_return)


def test_with_the_whole_team_in_view_it_comes_close_to_the_full_planner():
    """Everything observed but the remaining bits: within a few return points of the oracle
    on a small scenario, and far above hovering."""
    config = SMALL.replace(observed_sensors=6, observed_uavs=2)
    local = evaluate_on_heldout(LocalPlannerPolicy(config), config, n_episodes=4, seed=0)
    full = evaluate_on_heldout(PlannerPolicy(config), config, n_episodes=4, seed=0)
    assert local.episode_return.mean() > full.episode_return.mean() - 5.0


def test_unknown_unseen_prior_is_refused_with_the_choices():
    with pytest.raises(ValueError, match=r"unseen_sensors must be one of \['spread', 'absent'\]"):
        LocalPlannerPolicy(SMALL, unseen_sensors="guess")


def test_planner_local_is_registered_and_labelled_in_evaluate(capsys):
    policy = make_heuristic("planner-local", SMALL)
    assert isinstance(policy, LocalPlannerPolicy) and sees_state(policy)
    estimate = policy.estimated_seconds(10, 5)
    assert 0 < estimate < 60
    argv = ["evaluate", "--policy", "planner-local", "--episodes", "2", "--no-progress"]
    argv += ["--json", "--no-bound", "--set", "num_sensors=6", "--set", "num_uavs=3"]
    assert cli.main(argv) == 0
    captured = capsys.readouterr()
    output = json.loads(captured.out)
    assert output["policy"] == "planner-local" and output["planner"] == LOCAL_NOTE
    assert "oracle" not in output
    assert "note: planner-local needs about" in captured.err


def test_the_bits_diagnostic_differs_only_by_the_remaining_bits():
    config = UAVAoIConfig(num_uavs=5, num_sensors=10, observed_sensors=3)
    core = reset_core(config, num_envs=4, seed=5)
    # At a reset every packet is full, which is what planner-local assumes.
    np.testing.assert_array_equal(
        LocalPlannerPolicy(config, observes_bits=True).act_on_state(core),
        LocalPlannerPolicy(config).act_on_state(core),
    )
    core.remaining_bits[:] = 1.0
    # Almost-delivered packets everywhere: one who knows it plans otherwise.
    assert not np.array_equal(
        LocalPlannerPolicy(config, observes_bits=True).act_on_state(core),
        LocalPlannerPolicy(config).act_on_state(core),
    )
    assert make_heuristic("planner-local-bits", config).note.endswith("remaining bits")
