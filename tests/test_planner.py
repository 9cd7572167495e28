"""The full-information planner (an oracle) and the AoI lower bound: hand-computed values,
agreement with the core, invariants against each other, and the evaluate integration."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
from sb3_uav.envs import UAVAoIBatch, UAVAoIConfig, physics

from sb3_uav.baselines.heuristics import AuctionPolicy, make_heuristic
from sb3_uav.baselines.planner import (
    HOVER,
    ORACLE_NOTE,
    PlannerPolicy,
    aoi_lower_bound,
    completion_capacity,
    max_uplink_rate_bps,
)
from sb3_uav.cli import commands as cli
from sb3_uav.evaluation import evaluate_on_heldout, sees_state

# A small scenario that plans in well under a second per episode.
SMALL = UAVAoIConfig(num_uavs=2, num_sensors=4, area_size_m=120.0, episode_length=10)


def rate_config(uploads_per_slot: float, **changes) -> UAVAoIConfig:
    """A config whose uplink carries ``uploads_per_slot`` uploads' worth of bits per slot."""
    rate = max_uplink_rate_bps(UAVAoIConfig())
    return UAVAoIConfig(data_size_bits=rate / uploads_per_slot, **changes)


def brute_force_mean_aoi(config: UAVAoIConfig) -> float:
    """The least mean AoI over every completion schedule that respects the capacity c(t),
    the per-SN minimum gap, and the core's AoI update (start at 1; 1 on completion, else +1)."""
    horizon, num_sensors = config.episode_length, config.num_sensors
    capacity = completion_capacity(config)
    per_slot = max_uplink_rate_bps(config) * config.slot_s / config.data_size_bits
    min_gap = int(np.ceil(1.0 / per_slot - 1e-9))
    best = np.inf
    for bits in itertools.product((0, 1), repeat=num_sensors * horizon):
        schedule = np.array(bits).reshape(num_sensors, horizon)
        if (np.cumsum(schedule.sum(axis=0)) > capacity).any():
            continue
        total, feasible = 0, True
        for row in schedule:
            times = [0, *(np.flatnonzero(row) + 1).tolist()]
            feasible &= all(b - a >= min_gap for a, b in itertools.pairwise(times))
            aoi = 1
            for completed in row:
                aoi = 1 if completed else aoi + 1
                total += aoi
        if feasible:
            best = min(best, total)
    return best / (num_sensors * horizon)


def test_max_uplink_rate_is_the_lone_rate_below_a_uav():
    # docs/environment.md: 27.901 Mbit/s for a lone SN right below a UAV at the defaults.
    assert max_uplink_rate_bps(UAVAoIConfig()) == pytest.approx(27.901e6, rel=1e-4)
    # S = 20 Mbit: 1.395 uploads' worth per slot, so c(t) = floor(1.395 t).
    np.testing.assert_array_equal(completion_capacity(UAVAoIConfig())[:6], [1, 2, 4, 5, 6, 8])


def test_bound_of_one_sensor_with_an_upload_per_slot_is_one():
    # One SN, and the uplink carries more than one upload per slot: it can complete in every
    # slot, so its AoI is 1 throughout.
    config = rate_config(1.25, num_sensors=1, num_uavs=2, episode_length=7)
    bound = aoi_lower_bound(config)
    assert bound.mean_aoi == 1.0
    lam = config.aoi_weight
    expected = -(lam * 7 * 1.0 + (1 - lam) * 7 * 2 * config.min_energy_fraction)
    assert bound.episode_return == pytest.approx(expected)


def test_bound_of_one_sensor_with_two_slot_uploads():
    # 0.7 uploads per slot: an upload needs 2 slots of the uplink (g = ceil(1 / 0.7) = 2).
    # T = 5: completions at slots 2 and 4 give AoI 2, 1, 2, 1, 2 -> 8 / 5. Slots 3 and 5 give
    # 2, 3, 1, 2, 1 = 9; a single completion at 2 gives 2, 1, 2, 3, 4 = 12.
    assert aoi_lower_bound(rate_config(0.7, num_sensors=1, episode_length=5)).mean_aoi == 1.6


def test_bound_of_two_sensors_by_hand():
    # 1.395 uploads per slot (the default S): c = 1, 2, 4 for T = 3. Best: SN a completes in
    # slot 1 (AoI 1, 2), SN b in slot 2 (2, 1), both in slot 3 (1, 1): 8 over 6 SN-slots.
    config = UAVAoIConfig(num_sensors=2, episode_length=3)
    assert aoi_lower_bound(config).mean_aoi == pytest.approx(8 / 6)


@pytest.mark.parametrize(
    ("uploads_per_slot", "num_sensors", "episode_length"),
    [(1.395, 2, 5), (0.7, 2, 6), (1.1, 3, 4), (0.45, 2, 6), (2.5, 3, 4)],
)
def test_bound_equals_brute_force_over_all_schedules(uploads_per_slot, num_sensors, episode_length):
    config = rate_config(uploads_per_slot, num_sensors=num_sensors, episode_length=episode_length)
    assert aoi_lower_bound(config).mean_aoi == pytest.approx(brute_force_mean_aoi(config))


def test_bound_is_attained_by_a_hovering_uav_over_a_lone_sensor():
    # tests/test_evaluation.py: in a 1 m area with S = 40 Mbit a hovering UAV completes every
    # second slot, mean AoI 38 / 25. The capacity allows no better: the bound is tight.
    config = UAVAoIConfig(
        area_size_m=1.0, num_uavs=1, num_sensors=1, wind_std_mps=0.0, data_size_bits=4.0e7
    )
    bound = aoi_lower_bound(config)
    assert bound.mean_aoi == pytest.approx(38 / 25)
    # Stopping at the radius (20 m), the UAV never moves in the 1 m area: hovering energy.
    planner = PlannerPolicy(config, approach_m=config.comm_radius_m)
    result = evaluate_on_heldout(planner, config, n_episodes=2)
    np.testing.assert_allclose(result.mean_aoi, 38 / 25)
    np.testing.assert_allclose(result.episode_return, bound.episode_return)


def test_default_bound():
    # The default scenario: 3.724 slots, and -(0.5 * 25 * 3.724 + 0.5 * 25 * 5 / 1.12).
    bound = aoi_lower_bound()
    assert bound.mean_aoi == pytest.approx(3.724)
    assert bound.episode_return == pytest.approx(-(12.5 * 3.724 + 12.5 * 5 / 1.12))


def test_bound_with_a_stronger_nlos_than_los_gain_still_bounds_the_rate():
    # Low and wide: the elevation angle, so the LoS probability, falls over the radius.
    config = UAVAoIConfig(los_loss_db=-20.0, nlos_loss_db=-3.0, altitude_m=5.0, comm_radius_m=40.0)
    distances = np.linspace(0.0, config.comm_radius_m, 101)
    # The rate of a lone SN at each distance within the radius.
    gain = physics.channel_gain(
        distances,
        config.altitude_m,
        config.path_loss_exponent,
        config.los_loss_db,
        config.nlos_loss_db,
        config.los_a,
        config.los_b,
    )
    snr = config.tx_power_mw / 1000 * gain / physics.dbm_to_w(config.noise_power_dbm)
    rate = config.bandwidth_hz * np.log2(1 + snr)
    # Here the rate first grows with the distance (NLoS is the better channel): not h(0).
    assert rate.max() > rate[0]
    assert rate.max() <= max_uplink_rate_bps(config)


def test_velocities_by_hand():
    config = UAVAoIConfig(num_uavs=3, num_sensors=1)
    sensors = np.array([[[100.0, 100.0]]])
    uavs = np.array([[[0.0, 100.0], [100.0, 80.0], [100.0, 99.0]]])
    # 100 m away: full speed (40 m/s); 20 m away: half speed; HOVER: still.
    planner = PlannerPolicy(config)
    velocities = planner.velocities(uavs, sensors, np.array([[0, 0, HOVER]]))
    np.testing.assert_allclose(velocities, [[[1.0, 0.0], [0.0, 0.5], [0.0, 0.0]]])
    # Stopping 10 m from the SN: 20 m away flies 10 m (speed 0.25), 1 m away hovers.
    planner = PlannerPolicy(config, approach_m=10.0)
    velocities = planner.velocities(uavs, sensors, np.array([[0, 0, 0]]))
    np.testing.assert_allclose(velocities, [[[1.0, 0.0], [0.0, 0.25], [0.0, 0.0]]])


def test_auction_by_hand():
    # UAV 0 is 10 m from SN 0, UAV 1 50 m from both; SN 1 is the staler. Bids (w = 0.1,
    # A = 200, T = 25): u(0, 0) = 2/26 - 0.005, u(0, 1) = 5/26 - 0.1 * 60.8/200,
    # u(1, 0) = 2/26 - 0.025, u(1, 1) = 5/26 - 0.025 (highest: UAV 1 wins SN 1), then UAV 0
    # wins SN 0. UAV 2 has SN 1 as its target already, so SN 1 leaves the auction first.
    config = UAVAoIConfig(num_uavs=3, num_sensors=2)
    planner = PlannerPolicy(config)
    sensors = np.array([[[100.0, 100.0], [150.0, 150.0]]])
    uavs = np.array([[[90.0, 100.0], [150.0, 100.0], [0.0, 0.0]]])
    aoi = np.array([[2, 5]])
    free = np.full((1, 3), -1)
    np.testing.assert_array_equal(planner._auction(uavs, sensors, aoi, free), [[0, 1, HOVER]])
    taken = np.array([[-1, -1, 1]])
    np.testing.assert_array_equal(planner._auction(uavs, sensors, aoi, taken), [[0, HOVER, 1]])


def test_step_state_matches_the_core_without_wind():
    config = UAVAoIConfig(wind_std_mps=0.0, area_size_m=60.0)
    core = UAVAoIBatch(config, num_envs=16)
    planner = PlannerPolicy(config)
    rng = np.random.default_rng(3)
    core.reset(seed=3)
    for _ in range(config.episode_length):
        velocities = planner.velocities(
            core.uav_positions_m,
            core.sensor_positions_m,
            rng.integers(-2, config.num_sensors, (16, config.num_uavs)),
        )
        expected = planner.step_state(
            core.uav_positions_m,
            core.sensor_positions_m,
            core.aoi_slots,
            core.remaining_bits,
            velocities,
        )
        _, rewards, _, info = core.step(velocities)
        positions, _, aoi, bits, completed, step_rewards = expected
        np.testing.assert_array_equal(positions, core.uav_positions_m)
        np.testing.assert_array_equal(aoi, core.aoi_slots)
        np.testing.assert_array_equal(bits, core.remaining_bits)
        np.testing.assert_array_equal(completed, info["completed"])
        np.testing.assert_array_equal(step_rewards, rewards)


def test_rollout_of_hovering_uavs_by_hand():
    # One UAV, one SN 283 m away. The UAV hovers in slot 1 (AoI 2), then the auction sends
    # it to the SN at full speed, too far to reach in slots 2 and 3 (AoI 3, 4).
    config = UAVAoIConfig(num_uavs=1, num_sensors=1, collision_penalty=0.0)
    planner = PlannerPolicy(config)
    uavs = np.array([[[0.0, 0.0]]])
    sensors = np.array([[[200.0, 200.0]]])
    aoi, bits = np.ones((1, 1), dtype=np.int64), np.full((1, 1), config.data_size_bits)
    lam, hover = config.aoi_weight, config.min_energy_fraction
    returns = planner.rollout(uavs, sensors, aoi, bits, np.array([[HOVER]]), 3)
    np.testing.assert_allclose(returns, -(lam * (2 + 3 + 4) + (1 - lam) * (hover + 1 + 1)))
    # The arrays given are not changed.
    np.testing.assert_array_equal(uavs, [[[0.0, 0.0]]])
    np.testing.assert_array_equal(aoi, [[1]])


def test_planner_within_bounds_and_never_changes_the_core():
    bound = aoi_lower_bound(SMALL)
    result = evaluate_on_heldout(PlannerPolicy(SMALL), SMALL, n_episodes=6, seed=1)
    assert (result.mean_aoi >= bound.mean_aoi).all()
    assert (result.episode_return <= bound.episode_return).all()

    core = UAVAoIBatch(SMALL, num_envs=3)
    core.reset(seed=2)
    before = [
        array.copy()
        for array in (
            core.uav_positions_m,
            core.sensor_positions_m,
            core.aoi_slots,
            core.remaining_bits,
        )
    ]
    actions = PlannerPolicy(SMALL).act_on_state(core)
    assert actions.shape == (3, SMALL.num_uavs, 2)
    assert (np.linalg.norm(actions, axis=-1) <= 1.0 + 1e-12).all()
    after = (core.uav_positions_m, core.sensor_positions_m, core.aoi_slots, core.remaining_bits)
    for old, new in zip(before, after, strict=True):
        np.testing.assert_array_equal(old, new)


def test_planner_is_deterministic_for_a_seed():
    planner = PlannerPolicy(SMALL)
    first = evaluate_on_heldout(planner, SMALL, n_episodes=4, seed=3)
    # The same planner again (its memory of the last slot must not leak) and a fresh one.
    again = evaluate_on_heldout(planner, SMALL, n_episodes=4, seed=3)
    fresh = evaluate_on_heldout(PlannerPolicy(SMALL), SMALL, n_episodes=4, seed=3)
    for result in (again, fresh):
        np.testing.assert_array_equal(result.episode_return, first.episode_return)
        np.testing.assert_array_equal(result.mean_aoi, first.mean_aoi)


def test_planner_beats_the_auction():
    config = UAVAoIConfig(episode_length=15)
    planner = evaluate_on_heldout(PlannerPolicy(config), config, n_episodes=8, seed=0)
    auction = evaluate_on_heldout(AuctionPolicy(config), config, n_episodes=8, seed=0)
    assert planner.episode_return.mean() > auction.episode_return.mean() + 5.0
    assert planner.mean_aoi.mean() < auction.mean_aoi.mean()


def test_registered_as_an_oracle_heuristic():
    policy = make_heuristic("planner", SMALL)
    assert isinstance(policy, PlannerPolicy) and sees_state(policy)
    assert not sees_state(AuctionPolicy(SMALL))


def test_bad_arguments_raise():
    with pytest.raises(ValueError, match="distance_weight"):
        PlannerPolicy(SMALL, distance_weight=-1.0)
    with pytest.raises(ValueError, match="approach_m"):
        PlannerPolicy(SMALL, approach_m=SMALL.comm_radius_m + 1.0)
    with pytest.raises(ValueError, match="sweeps"):
        PlannerPolicy(SMALL, sweeps=0)
    core = UAVAoIBatch(UAVAoIConfig(), num_envs=1)
    core.reset(seed=0)
    with pytest.raises(ValueError, match="config differs"):
        PlannerPolicy(SMALL).act_on_state(core)


class WrongShapeOracle:
    sees_state = True

    def act_on_state(self, core):
        return np.zeros((core.num_envs * core.config.num_uavs, 2))


def test_evaluate_checks_the_oracle_actions():
    with pytest.raises(ValueError, match="act_on_state returned actions of shape"):
        evaluate_on_heldout(WrongShapeOracle(), SMALL, n_episodes=2)


SMALL_ARGS = ["--set", "num_uavs=2", "--set", "num_sensors=4", "--set", "episode_length=10"]


def test_cli_labels_the_oracle_and_shows_the_bound(capsys):
    argv = ["evaluate", "--policy", "planner", "--episodes", "2", "--no-progress", *SMALL_ARGS]
    assert cli.main(argv) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "oracle: sees the whole state" in out and "not a deployable policy" in out
    bound = aoi_lower_bound(UAVAoIConfig(num_uavs=2, num_sensors=4, episode_length=10))
    assert bound.describe() in out

    assert cli.main([*argv, "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["policy"] == "planner" and data["oracle"] == ORACLE_NOTE
    assert data["lower_bound"]["mean_aoi"] == bound.mean_aoi
    assert data["lower_bound"]["episode_return"] == bound.episode_return
    assert data["summary"]["mean_aoi"]["mean"] >= bound.mean_aoi


def test_the_last_slots_targets_start_the_next_plan():
    """The warm start is used, not only harmless: the plan of slot t + 1 starts from slot t's
    targets (a UAV whose SN just completed, or that hovered, starts free), and the first slot
    after a reset starts from the auction again."""
    planner = PlannerPolicy(SMALL)
    starts = []
    plan = planner.plan

    def spy(*args):
        starts.append(None if args[5] is None else args[5].copy())
        return plan(*args)

    planner.plan = spy
    core = UAVAoIBatch(SMALL, num_envs=3)
    core.reset(seed=0)
    chosen, aoi = [], []
    for _ in range(4):
        actions = planner.act_on_state(core)
        chosen.append(planner._last[1].copy())
        core.step(actions)
        aoi.append(core.aoi_slots.copy())
    assert starts[0] is None
    rows = np.arange(3)[:, None]
    for targets, after, start in zip(chosen[:-1], aoi[:-1], starts[1:], strict=True):
        assert start is not None
        # An SN target is kept unless its upload completed (AoI 1); hovering starts free.
        completed = (targets >= 0) & (after[rows, np.maximum(targets, 0)] == 1)
        expected = np.where(completed | (targets == HOVER), -1, targets)
        np.testing.assert_array_equal(start, expected)
    assert any((start >= 0).any() for start in starts[1:])
    core.reset(seed=1)
    planner.act_on_state(core)
    assert starts[-1] is None


@pytest.mark.parametrize("sweeps", [1, 3])
def test_each_sweep_tries_every_uavs_candidates_once(sweeps):
    """``sweeps`` rounds of one batched rollout per UAV: N * sweeps rollouts a slot."""
    planner = PlannerPolicy(SMALL, sweeps=sweeps)
    rollout = planner.rollout
    calls = []

    def spy(*args):
        calls.append(args[4].shape)
        return rollout(*args)

    planner.rollout = spy
    core = UAVAoIBatch(SMALL, num_envs=2)
    core.reset(seed=0)
    planner.act_on_state(core)
    # Each rollout holds every candidate (K SNs and hover) of both layouts.
    assert calls == [(2 * (SMALL.num_sensors + 1), SMALL.num_uavs)] * (SMALL.num_uavs * sweeps)
