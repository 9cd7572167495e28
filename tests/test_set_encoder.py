"""The Deep Sets observation encoder: permutation invariance, masking, the counts it fits,
and its two ways in (SB3 extractor, CADTC's message encoder)."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from sb3_uav.envs import UAVAoIBatch, UAVAoIConfig

from sb3_uav.cadtc import ObservationSetEncoder, SetFeaturesExtractor
from sb3_uav.cadtc.policies import CADTCExtractor
from sb3_uav.learners.factory import make_model, sb3_kwargs

CONFIG = UAVAoIConfig(observed_sensors=4, observed_uavs=3)


def observations(config: UAVAoIConfig = CONFIG, num_envs: int = 3) -> th.Tensor:
    core = UAVAoIBatch(config, num_envs=num_envs)
    return th.as_tensor(core.reset(seed=0)).reshape(num_envs * config.num_uavs, -1)


def permuted(obs: th.Tensor, sensors: list[int], uavs: list[int], config=CONFIG) -> th.Tensor:
    """``obs`` with its SN blocks and its UAV blocks reordered."""
    own = obs[:, :2]
    stop = 2 + 4 * config.observed_sensors
    sensor_blocks = obs[:, 2:stop].reshape(len(obs), -1, 4)[:, sensors]
    uav_blocks = obs[:, stop:].reshape(len(obs), -1, 3)[:, uavs]
    return th.cat((own, sensor_blocks.flatten(1), uav_blocks.flatten(1)), dim=1)


def test_the_encoding_ignores_the_order_of_the_blocks():
    th.manual_seed(0)
    encoder = ObservationSetEncoder(4, 3)
    obs = observations()
    expected = encoder(obs)
    again = encoder(permuted(obs, [2, 0, 3, 1], [1, 2, 0]))
    th.testing.assert_close(again, expected)
    # It is not blind to them: another observation encodes differently.
    assert not th.allclose(encoder(obs.flip(0)), expected)


def test_an_empty_slot_counts_for_nothing():
    """More observed slots than SNs and UAVs: the zero blocks (valid = 0) change nothing, so
    the same scene encodes the same with 6 or 9 SN slots once the weights are shared."""
    small = UAVAoIConfig(num_uavs=2, num_sensors=3, observed_sensors=3, observed_uavs=1)
    padded = small.replace(observed_sensors=6, observed_uavs=3)
    th.manual_seed(0)
    encoder = ObservationSetEncoder(3, 1)
    wide = ObservationSetEncoder(6, 3)
    wide.load_state_dict(encoder.state_dict())
    th.testing.assert_close(wide(observations(padded)), encoder(observations(small)))


def test_a_wrong_observation_size_is_refused():
    encoder = ObservationSetEncoder(4, 3)
    with pytest.raises(ValueError, match="this encoder reads 4 SN and 3 UAV blocks"):
        encoder(th.zeros(2, 10))
    with pytest.raises(ValueError, match="does not hold 5 SN blocks"):
        SetFeaturesExtractor(spaces.Box(0, 1, (2 + 4 * 4 + 3 * 3,)), observed_sensors=5)


def test_a_hyperparameter_file_names_the_extractor_and_the_scenario_sets_its_counts():
    kwargs = sb3_kwargs({"policy_kwargs": {"features_extractor_class": "sets"}})
    assert kwargs["policy_kwargs"]["features_extractor_class"] is SetFeaturesExtractor
    with pytest.raises(ValueError, match=r"must be a class or one of \['sets'\]"):
        sb3_kwargs({"policy_kwargs": {"features_extractor_class": "deep"}})
    model = make_model(
        "ippo",
        config=CONFIG,
        n_envs=1,
        n_steps=5,
        policy_kwargs={"features_extractor_class": "sets"},
    )
    extractor = model.policy.features_extractor
    assert isinstance(extractor, SetFeaturesExtractor)
    assert (extractor.encoder.observed_sensors, extractor.encoder.observed_uavs) == (4, 3)


def test_cadtc_messages_through_the_set_encoder_ignore_the_block_order():
    config = CONFIG
    model = make_model(
        "cadtc",
        config=config,
        n_envs=1,
        policy_kwargs={"features_extractor_kwargs": {"observation_encoder": "sets"}},
    )
    extractor = model.actor.features_extractor
    assert isinstance(extractor, CADTCExtractor)
    assert isinstance(extractor.encoder, ObservationSetEncoder)
    local = observations(config)
    th.testing.assert_close(
        extractor.encoder(permuted(local, [3, 2, 1, 0], [2, 1, 0])), extractor.encoder(local)
    )
    with pytest.raises(ValueError, match=r"observation_encoder' must be one of \['mlp', 'sets'\]"):
        make_model(
            "cadtc",
            config=config,
            n_envs=1,
            policy_kwargs={"features_extractor_kwargs": {"observation_encoder": "gnn"}},
        )
    assert np.isfinite(model.predict(np.zeros(model.observation_space.shape))[0]).all()
