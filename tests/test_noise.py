"""ScheduledActionNoise and the regime keys of sb3_kwargs: hand-computed schedules."""

from __future__ import annotations

import numpy as np
import pytest
from stable_baselines3.common.noise import NormalActionNoise, VectorizedActionNoise

from sb3_uav.learners.factory import sb3_kwargs
from sb3_uav.learners.registry import default_hyperparams, merge_hyperparams
from sb3_uav.noise import NOISE_KEYS, ActionNoiseSpec, ScheduledActionNoise


class ConstantNoise(NormalActionNoise):
    """A 'noise' that always returns ones, so the scale is what a call returns."""

    def __call__(self) -> np.ndarray:
        return np.ones(2)


def test_scale_falls_linearly_then_stays():
    noise = ScheduledActionNoise(ConstantNoise(np.zeros(2), np.ones(2)), decay_steps=4)
    draws = [noise()[0] for _ in range(7)]
    np.testing.assert_allclose(draws, [1.0, 0.75, 0.5, 0.25, 0.0, 0.0, 0.0])
    noise.reset()  # an episode end does not restart the schedule
    assert noise() == pytest.approx(np.zeros(2))


def test_scale_between_custom_bounds():
    noise = ScheduledActionNoise(
        ConstantNoise(np.zeros(2), np.ones(2)), decay_steps=2, initial_scale=0.5, final_scale=0.1
    )
    np.testing.assert_allclose([noise()[0] for _ in range(4)], [0.5, 0.3, 0.1, 0.1])


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"decay_steps": 0}, "decay_steps"),
        ({"decay_steps": 2.5}, "decay_steps"),
        ({"decay_steps": 2, "final_scale": -1.0}, "final_scale"),
        ({"decay_steps": 2, "initial_scale": float("nan")}, "initial_scale"),
    ],
)
def test_bad_schedule_raises(kwargs, message):
    with pytest.raises(ValueError, match=message):
        ScheduledActionNoise(NormalActionNoise(np.zeros(2), np.ones(2)), **kwargs)


def test_decay_in_episodes_becomes_vector_steps():
    # 100 joint episodes of 25 slots with 10 copies stepped together: 250 vector steps.
    noise = {"type": "normal", "sigma": 0.3, "decay_episodes": 100}
    kwargs = sb3_kwargs({"action_noise": noise}, env_copies=10, episode_length=25)
    scheduled = kwargs["action_noise"]
    assert isinstance(scheduled, ScheduledActionNoise) and scheduled.decay_steps == 250
    # SB3 copies the noise per slot; every copy follows the schedule of the vector steps.
    vectorized = VectorizedActionNoise(scheduled, n_envs=3)
    for _ in range(125):
        vectorized()
    assert all(n.scale == pytest.approx(0.5) for n in vectorized.noises)


def test_noise_shape_follows_the_action_shape():
    kwargs = sb3_kwargs({"action_noise": {"type": "normal", "sigma": 0.2}}, action_shape=(5, 2))
    assert kwargs["action_noise"]().shape == (5, 2)


def test_updates_per_episode_sets_train_freq_and_gradient_steps():
    kwargs = sb3_kwargs({"updates_per_episode": 1}, env_copies=32, episode_length=25)
    assert kwargs["train_freq"] == (25, "step") and kwargs["gradient_steps"] == 32
    kwargs = sb3_kwargs({"updates_per_episode": 0.25}, env_copies=32, episode_length=25)
    assert kwargs["gradient_steps"] == 8
    with pytest.raises(ValueError, match="replaces"):
        sb3_kwargs({"updates_per_episode": 1, "gradient_steps": 2})
    with pytest.raises(ValueError, match="updates_per_episode must be"):
        sb3_kwargs({"updates_per_episode": 0})


def test_an_explicit_ratio_replaces_the_default_regime():
    authors = default_hyperparams("cadtc")
    assert authors["updates_per_episode"] == 1
    literal = merge_hyperparams(authors, {"train_freq": 1, "gradient_steps": -1})
    assert "updates_per_episode" not in literal
    assert sb3_kwargs(literal)["gradient_steps"] == -1
    back = merge_hyperparams(literal, {"updates_per_episode": 2})
    assert "train_freq" not in back and "gradient_steps" not in back


def test_the_spec_builds_its_schedule_with_every_field():
    """Each field reaches the noise: a non-default initial scale (not SB3's 1.0) included."""
    spec = ActionNoiseSpec(
        "normal", sigma=0.3, decay_episodes=4, initial_scale=0.5, final_scale=0.1
    )
    # 4 joint episodes of 5 slots over 2 copies stepped together: 10 vector steps.
    noise = spec.build((3, 2), env_copies=2, episode_length=5)
    assert isinstance(noise, ScheduledActionNoise) and noise.decay_steps == 10
    scales = []
    for _ in range(12):
        scales.append(noise.scale)
        assert noise().shape == (3, 2)
    # 0.5 at the start, halfway (5 calls) 0.3, after the 10 calls 0.1, and then it stays.
    np.testing.assert_allclose([scales[0], scales[5], scales[10]], [0.5, 0.3, 0.1])
    assert scales[-1] == pytest.approx(0.1)
    np.testing.assert_allclose(noise.base_noise._sigma, np.full((3, 2), 0.3))
    # Without a decay the noise is the plain SB3 one, at sigma.
    assert isinstance(ActionNoiseSpec("normal", sigma=0.3).build((2,)), NormalActionNoise)


@pytest.mark.parametrize(
    "spec",
    [
        ActionNoiseSpec("normal", sigma=0.2),
        ActionNoiseSpec("ornstein_uhlenbeck", sigma=0.05, decay_episodes=7.5),
        ActionNoiseSpec("normal", decay_episodes=3, initial_scale=0.8, final_scale=0.2),
        # No schedule, but a scale set: unused by the noise, still part of the spec.
        ActionNoiseSpec("normal", sigma=0.2, initial_scale=0.5),
    ],
)
def test_a_spec_reads_back_from_its_record(spec):
    """What a run records (to_dict) is the whole spec: a dropped key would resume another
    schedule (from_mapping fills the default in silently)."""
    record = spec.to_dict()
    assert ActionNoiseSpec.from_mapping(record) == spec
    assert set(record) <= NOISE_KEYS
