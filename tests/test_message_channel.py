"""Lost, stale and noisy messages: the MessageChannel, its link, the views and the CLI flags."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from sb3_uav.envs import ObservationLayout, UAVAoIBatch, UAVAoIConfig
from sb3_uav.envs.uav_aoi.joint_observation import (
    JointObservationLayout,
    core_joint_observations,
    joint_observations,
)
from sb3_uav.envs.uav_aoi.message_channel import MessageChannel, MessageLink

from sb3_uav.baselines.heuristics import make_heuristic
from sb3_uav.cli import commands as cli
from sb3_uav.evaluation import evaluate_on_heldout
from sb3_uav.vec_env import make_cadtc_vec_env

CONFIG = UAVAoIConfig()


def link(channel: MessageChannel, config: UAVAoIConfig = CONFIG, seed: int = 0) -> MessageLink:
    low, high = ObservationLayout.from_config(config).bounds()
    layout = JointObservationLayout(low.size, config.observed_uavs)
    return MessageLink(channel, layout, low, high, seed=seed)


def random_batch(batch_size: int, config: UAVAoIConfig = CONFIG, seed: int = 0):
    """Local observations inside their bounds and UAV positions of ``batch_size`` copies."""
    rng = np.random.default_rng(seed)
    low, high = ObservationLayout.from_config(config).bounds()
    local = rng.uniform(low, high, (batch_size, config.num_uavs, low.size)).astype(np.float32)
    positions = rng.uniform(0, config.area_size_m, (batch_size, config.num_uavs, 2))
    return local, positions


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"loss": -0.1}, "loss must be a probability in [0, 1]"),
        ({"loss": 1.5}, "loss must be a probability in [0, 1]"),
        ({"loss": math.nan}, "loss must be a real number"),
        ({"loss": True}, "loss must be a real number"),
        ({"delay_slots": -1}, "delay_slots must be an integer >= 0"),
        ({"delay_slots": 1.5}, "delay_slots must be an integer >= 0"),
        ({"delay_slots": True}, "delay_slots must be an integer >= 0"),
        ({"noise_std": -0.5}, "noise_std must be a finite number >= 0"),
        ({"noise_std": math.inf}, "noise_std must be a finite number >= 0"),
        ({"noise_std": "0.1"}, "noise_std must be a real number"),
    ],
)
def test_channel_validation(fields, message):
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
        MessageChannel(**fields)


def test_channel_round_trip_and_unknown_field():
    channel = MessageChannel(loss=0.3, delay_slots=2, noise_std=0.05)
    assert MessageChannel.from_dict(channel.to_dict()) == channel
    assert not channel.is_perfect and MessageChannel().is_perfect
    with pytest.raises(ValueError, match="unknown MessageChannel fields"):
        MessageChannel.from_dict({"drop": 0.3})


def test_perfect_channel_is_the_identity():
    local, positions = random_batch(64)
    expected = joint_observations(local, positions, CONFIG.observed_uavs)
    received = link(MessageChannel()).observe(local, positions, time_step=0)
    np.testing.assert_array_equal(received, expected)
    policy = make_heuristic("auction-joint", CONFIG)
    plain = evaluate_on_heldout(policy, CONFIG, n_episodes=2, seed=1)
    perfect = evaluate_on_heldout(
        policy, CONFIG, n_episodes=2, seed=1, message_channel=MessageChannel()
    )
    np.testing.assert_array_equal(plain.mean_aoi, perfect.mean_aoi)


def test_total_loss_zeroes_every_neighbour_and_mask():
    local, positions = random_batch(16)
    received = link(MessageChannel(loss=1.0)).observe(local, positions, time_step=0)
    layout = link(MessageChannel()).layout
    assert not received[..., layout.neighbours_slice].any()
    assert not received[..., layout.mask_slice].any()
    np.testing.assert_array_equal(received[..., layout.own_slice], local)


def test_drop_rate_is_close_to_p():
    local, positions = random_batch(4000)
    layout = link(MessageChannel()).layout
    sent = joint_observations(local, positions, CONFIG.observed_uavs)[..., layout.mask_slice]
    received = link(MessageChannel(loss=0.3), seed=7).observe(local, positions, 0)
    kept = received[..., layout.mask_slice]
    assert not (kept > sent).any()  # a missing neighbour never appears
    rate = 1.0 - kept.sum() / sent.sum()
    # 40,000 valid messages: the binomial standard error is 0.0023.
    assert abs(rate - 0.3) < 0.01
    # A dropped block is zeroed with its mask, a kept one is the neighbour's observation.
    blocks = received[..., layout.neighbours_slice].reshape(*kept.shape, -1)
    assert not blocks[kept == 0].any()
    full = joint_observations(local, positions, CONFIG.observed_uavs)
    full_blocks = full[..., layout.neighbours_slice].reshape(*kept.shape, -1)
    np.testing.assert_array_equal(blocks[kept == 1], full_blocks[kept == 1])


def test_same_seed_same_drops():
    local, positions = random_batch(32)
    channel = MessageChannel(loss=0.5, noise_std=0.1)
    first = link(channel, seed=11).observe(local, positions, 0)
    np.testing.assert_array_equal(link(channel, seed=11).observe(local, positions, 0), first)
    assert not np.array_equal(link(channel, seed=12).observe(local, positions, 0), first)


@pytest.mark.parametrize("delay", [1, 2])
def test_delay_sends_the_neighbours_earlier_observation(delay):
    channel_link = link(MessageChannel(delay_slots=delay))
    layout = channel_link.layout
    core = UAVAoIBatch(CONFIG, num_envs=4)
    history = [core.reset(seed=3)]
    actions = np.random.default_rng(3).uniform(-1, 1, (4, 4, CONFIG.num_uavs, 2))
    for step in range(len(actions) + 1):
        received = channel_link.core_observations(core)
        # The reset's observation while fewer than `delay` slots have passed.
        sent = history[max(0, step - delay)]
        expected = joint_observations(
            history[step], core.uav_positions_m, CONFIG.observed_uavs, sent=sent
        )
        np.testing.assert_array_equal(received, expected)
        np.testing.assert_array_equal(received[..., layout.own_slice], history[step])
        if step >= delay:
            # Really another slot's observation, not the current one.
            assert not np.array_equal(received, core_joint_observations(core))
        if step < len(actions):
            history.append(core.step(actions[step])[0])
    # A reset starts the history afresh: the new episode's first observation is sent.
    core.reset(seed=4)
    np.testing.assert_array_equal(
        channel_link.core_observations(core), core_joint_observations(core)
    )


def test_a_skipped_slot_is_refused():
    channel_link = link(MessageChannel(delay_slots=1))
    local, positions = random_batch(2)
    channel_link.observe(local, positions, 0)
    with pytest.raises(ValueError, match="observe every slot"):
        channel_link.observe(local, positions, 2)


def test_noise_keeps_observations_inside_the_space():
    local, positions = random_batch(256)
    channel_link = link(MessageChannel(noise_std=5.0))
    low, high = channel_link.layout.bounds(channel_link.local_low, channel_link.local_high)
    received = channel_link.observe(local, positions, 0)
    assert (received >= low).all() and (received <= high).all()
    layout = channel_link.layout
    np.testing.assert_array_equal(received[..., layout.own_slice], local)
    plain = joint_observations(local, positions, CONFIG.observed_uavs)
    np.testing.assert_array_equal(received[..., layout.mask_slice], plain[..., layout.mask_slice])
    assert not np.array_equal(received, plain)


def test_vec_env_channel_is_seeded_from_the_env_seed():
    def first_observations(seed: int, loss: float) -> np.ndarray:
        env = make_cadtc_vec_env(CONFIG, n_envs=8, seed=seed, message_channel=MessageChannel(loss))
        return env.reset()

    layout = JointObservationLayout(ObservationLayout.from_config(CONFIG).size, 2)
    dropped = first_observations(5, 1.0)
    assert not dropped[:, layout.mask_slice].any()
    assert dropped.shape[1:] == make_cadtc_vec_env(CONFIG).observation_space.shape
    np.testing.assert_array_equal(first_observations(5, 0.5), first_observations(5, 0.5))
    assert not np.array_equal(first_observations(5, 0.5), first_observations(6, 0.5))


def test_evaluation_refuses_a_channel_without_messages():
    channel = MessageChannel(loss=0.5)
    with pytest.raises(ValueError, match="reads the local view and receives no messages"):
        evaluate_on_heldout(make_heuristic("auction", CONFIG), CONFIG, 1, message_channel=channel)
    with pytest.raises(ValueError, match="message_channel or observation_fn, not both"):
        evaluate_on_heldout(
            make_heuristic("auction-joint", CONFIG),
            CONFIG,
            1,
            observation_fn=core_joint_observations,
            message_channel=channel,
        )


def run_json(capsys, *argv: str) -> dict:
    assert cli.main(["evaluate", "--episodes", "3", "--no-progress", "--json", *argv]) == 0
    return json.loads(capsys.readouterr().out)


def test_cli_flags_reach_evaluation(capsys):
    data = run_json(capsys, "--policy", "auction-joint", "--message-loss", "1", "--seed", "2")
    assert data["message_channel"] == {"loss": 1.0, "delay_slots": 0, "noise_std": 0.0}
    expected = evaluate_on_heldout(
        make_heuristic("auction-joint", CONFIG),
        CONFIG,
        n_episodes=3,
        seed=2,
        message_channel=MessageChannel(loss=1.0),
    )
    assert data["summary"]["mean_aoi"]["mean"] == pytest.approx(expected.mean_aoi.mean())
    perfect = run_json(capsys, "--policy", "auction-joint", "--seed", "2")
    assert "message_channel" not in perfect
    assert perfect["summary"] != data["summary"]
    delayed = run_json(
        capsys, "--policy", "auction-joint", "--message-delay", "2", "--message-noise", "0.1"
    )
    assert delayed["message_channel"] == {"loss": 0.0, "delay_slots": 2, "noise_std": 0.1}


def test_cli_local_view_is_evaluated_as_it_is(capsys):
    data = run_json(capsys, "--policy", "auction", "--message-loss", "0.5")
    assert data["message_channel"] is None
    assert any(note.startswith("no messages") for note in data["notes"])
    assert data["summary"] == run_json(capsys, "--policy", "auction")["summary"]


@pytest.mark.parametrize(
    ("flag", "value", "message"),
    [
        ("--message-loss", "1.5", "must be a probability in [0, 1]"),
        ("--message-loss", "x", "must be a number"),
        ("--message-delay", "-1", "must be an integer >= 0"),
        ("--message-noise", "-0.1", "must be a finite number >= 0"),
        ("--message-noise", "inf", "must be a finite number >= 0"),
    ],
)
def test_cli_flag_ranges(capsys, flag, value, message):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["evaluate", "--policy", "auction-joint", flag, value])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert flag in err and message in err


def test_training_run_records_the_channel_and_refuses_it_without_messages(tmp_path):
    from sb3_uav.training.run import TrainingRun

    channel = MessageChannel(loss=0.3)
    run = TrainingRun("cadtc", out=tmp_path / "m", message_channel=channel)
    assert run.to_dict()["message_channel"] == channel.to_dict()
    assert "message_channel" not in TrainingRun("cadtc", out=tmp_path / "m").to_dict()
    perfect = TrainingRun("cadtc", out=tmp_path / "m", message_channel=MessageChannel())
    assert "message_channel" not in perfect.to_dict()
    with pytest.raises(ValueError, match="ddpg reads the local view and exchanges no messages"):
        TrainingRun("ddpg", out=tmp_path / "m", message_channel=channel)


def test_cli_train_refuses_a_channel_without_messages(capsys, tmp_path):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["train", "--algo", "ddpg", "--out", str(tmp_path / "m"), "--message-loss", "0.3"])
    assert exit_info.value.code == 2
    assert "exchanges no messages" in capsys.readouterr().err


@pytest.mark.slow
def test_cli_train_with_loss_then_evaluate(capsys, tmp_path):
    out = tmp_path / "cadtc_loss"
    argv = ["train", "--algo", "cadtc", "--env-steps", "50", "--out", str(out), "--no-progress"]
    argv += ["--eval-freq", "0", "--message-loss", "0.3", "--set", "episode_length=5"]
    assert cli.main(argv) == 0
    capsys.readouterr()
    data = run_json(capsys, "--model", f"{out}.zip", "--message-delay", "1")
    assert "trained with message loss 0.3, delay 0 slots, noise std 0" in data["notes"]
    assert data["message_channel"]["delay_slots"] == 1


def test_the_channels_stream_is_not_the_layouts_stream():
    """The link and the env's layouts both start from the env's seed; the link's spawn key
    keeps its drops and noise independent of the layouts (the same stream would make a
    layout's draws decide which messages are lost)."""
    from gymnasium.utils import seeding

    for seed in (0, 7):
        drops = link(MessageChannel(loss=0.5), seed=seed).np_random.random(8)
        layouts, _ = seeding.np_random(seed)
        assert not np.allclose(drops, layouts.random(8))
        # The same seed still gives the same stream.
        np.testing.assert_array_equal(
            link(MessageChannel(loss=0.5), seed=seed).np_random.random(8), drops
        )
