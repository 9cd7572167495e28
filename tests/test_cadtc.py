"""CADTC extractor and policy: structure, masking, gradients, SB3 integration."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from sb3_uav.envs import UAVAoIConfig, uav_aoi_v0
from sb3_uav.envs.uav_aoi.joint_observation import JointObservationLayout, JointObservationWrapper
from stable_baselines3 import DDPG, TD3
from torch import nn

from sb3_uav.cadtc import CADTCExtractor, CADTCnoSCPolicy, CADTCPolicy, MaskedBiGRU
from sb3_uav.vec_env import make_cadtc_vec_env

SMALL = UAVAoIConfig(num_uavs=3, num_sensors=4, episode_length=5)


def joint_space_and_batch(config: UAVAoIConfig = SMALL, seed: int = 0):
    env = JointObservationWrapper(uav_aoi_v0.parallel_env(config))
    observations, _ = env.reset(seed=seed)
    space = env.observation_space(env.possible_agents[0])
    batch = th.as_tensor(np.stack([observations[a] for a in env.possible_agents]))
    return space, batch, env.layout


def test_extractor_shapes_and_dtype():
    space, batch, _ = joint_space_and_batch()
    extractor = CADTCExtractor(space)
    features = extractor(batch)
    assert features.shape == (3, 2 * 64 + 128)
    assert features.dtype == th.float32
    assert extractor.features_dim == 256
    nosc = CADTCExtractor(space, skip_connection=False)
    assert nosc(batch).shape == (3, 128)


def test_masked_bigru_matches_torch_gru():
    th.manual_seed(0)
    gru = nn.GRU(16, 8, batch_first=True, bidirectional=True)
    masked = MaskedBiGRU(16, 8)
    masked.load_from_gru(gru)
    inputs = th.randn(5, 3, 16)
    _, final = gru(inputs)
    expected = th.cat((final[0], final[1]), dim=-1)
    th.testing.assert_close(masked(inputs, th.ones(5, 3)), expected)
    # Masking the tail equals running the GRU on the shorter sequence.
    _, short_final = gru(inputs[:, :2])
    mask = th.tensor([[1.0, 1.0, 0.0]]).expand(5, 3)
    th.testing.assert_close(masked(inputs, mask), th.cat((short_final[0], short_final[1]), -1))


def test_gradient_reaches_encoder_through_neighbours():
    space, batch, layout = joint_space_and_batch()
    extractor = CADTCExtractor(space)
    observations = batch.clone().requires_grad_(True)
    extractor(observations).sum().backward()
    neighbour_grad = observations.grad[:, layout.neighbours_slice]
    assert neighbour_grad.abs().sum() > 0
    assert all(
        p.grad is not None and p.grad.abs().sum() > 0 for p in extractor.encoder.parameters()
    )


def test_masked_neighbours_do_not_change_output():
    # N = 2 UAVs with M = 2 neighbour slots: the second slot is always padding.
    config = UAVAoIConfig(num_uavs=2, num_sensors=3)
    space, batch, layout = joint_space_and_batch(config)
    assert th.all(batch[:, layout.mask_slice] == th.tensor([1.0, 0.0]))
    extractor = CADTCExtractor(space)
    corrupted = batch.clone()
    second = slice(layout.local_size * 2, layout.local_size * 3)
    corrupted[:, second] = th.randn(2, layout.local_size) * 10
    th.testing.assert_close(extractor(batch), extractor(corrupted))
    # A valid neighbour, by contrast, does change it.
    first = slice(layout.local_size, layout.local_size * 2)
    moved = batch.clone()
    moved[:, first] += 0.5
    assert not th.allclose(extractor(batch), extractor(moved))


def test_nosc_differs_from_sc():
    space, batch, _ = joint_space_and_batch()
    th.manual_seed(0)
    with_skip = CADTCExtractor(space, skip_connection=True)
    th.manual_seed(0)
    without = CADTCExtractor(space, skip_connection=False)
    assert with_skip(batch).shape[1] != without(batch).shape[1]
    # Same weights: the integrated part agrees and the skip part is the own message.
    th.testing.assert_close(with_skip(batch)[:, :128], without(batch))
    messages, _ = with_skip.messages(batch)
    th.testing.assert_close(with_skip(batch)[:, 128:], messages[:, 0])


def test_layout_from_size_rejects_a_local_observation():
    local_size = JointObservationLayout.from_observation_size(50, 2).local_size
    assert local_size == 16
    with pytest.raises(ValueError, match="not a joint observation"):
        JointObservationLayout.from_observation_size(16, 2)


@pytest.mark.parametrize(
    ("timesteps", "learning_starts"),
    [pytest.param(256, 64, marks=pytest.mark.slow, id="full"), pytest.param(64, 32, id="smoke")],
)
@pytest.mark.parametrize("algorithm", [TD3, DDPG])
@pytest.mark.parametrize("policy", [CADTCPolicy, CADTCnoSCPolicy])
def test_learn_short(algorithm, policy, timesteps, learning_starts):
    env = make_cadtc_vec_env(SMALL, n_envs=2, seed=0)
    model = algorithm(
        policy,
        env,
        seed=0,
        learning_starts=learning_starts,
        batch_size=32,
        buffer_size=2_000,
        device="cpu",
    )
    model.learn(timesteps)
    assert model.num_timesteps >= timesteps
    extractor = model.actor.features_extractor
    assert isinstance(extractor, CADTCExtractor)
    assert extractor.skip_connection is (policy is CADTCPolicy)
    # The critic sees only the local observation.
    assert model.critic.features_extractor.features_dim == extractor.layout.local_size


def test_save_load_equal_predictions(tmp_path):
    env = make_cadtc_vec_env(SMALL, n_envs=1, seed=0)
    model = TD3(CADTCnoSCPolicy, env, seed=0, learning_starts=32, batch_size=32, device="cpu")
    model.learn(64)
    model.save(tmp_path / "model.zip")
    loaded = TD3.load(tmp_path / "model.zip", device="cpu")
    assert type(loaded.policy) is CADTCnoSCPolicy
    assert loaded.actor.features_extractor.skip_connection is False
    observations = env.reset()
    np.testing.assert_array_equal(
        model.predict(observations, deterministic=True)[0],
        loaded.predict(observations, deterministic=True)[0],
    )


def test_joint_critic_reads_the_whole_joint_observation_and_round_trips(tmp_path):
    env = make_cadtc_vec_env(SMALL, n_envs=1, seed=0)
    model = DDPG(
        CADTCPolicy,
        env,
        seed=0,
        learning_starts=32,
        batch_size=32,
        device="cpu",
        policy_kwargs={"critic_observation": "joint"},
    )
    model.learn(64)
    joint_size = env.observation_space.shape[0]
    assert model.critic.features_extractor.features_dim == joint_size
    # The actor is unchanged: still the decentralized CADTC extractor.
    assert isinstance(model.actor.features_extractor, CADTCExtractor)
    model.save(tmp_path / "joint.zip")
    loaded = DDPG.load(tmp_path / "joint.zip", device="cpu")
    assert loaded.policy.critic_observation == "joint"
    assert loaded.critic.features_extractor.features_dim == joint_size
    with pytest.raises(ValueError, match="critic_observation must be one of"):
        DDPG(CADTCPolicy, env, policy_kwargs={"critic_observation": "global"})


def test_same_seed_identical_parameters():
    def train() -> list[th.Tensor]:
        env = make_cadtc_vec_env(SMALL, n_envs=1, seed=3)
        model = TD3(CADTCPolicy, env, seed=3, learning_starts=32, batch_size=32, device="cpu")
        model.learn(96)
        return [p.detach().clone() for p in model.policy.parameters()]

    for first, second in zip(train(), train(), strict=True):
        th.testing.assert_close(first, second, rtol=0, atol=0)


def test_the_extractor_takes_numpy_integers_and_refuses_other_numbers():
    """The one integer check of envs.validation: a numpy integer is a count like an int (as
    a YAML or an Optuna trial may give it), a bool or a float is not."""
    space, batch, _ = joint_space_and_batch()
    extractor = CADTCExtractor(
        space, num_neighbours=np.int64(2), encoder_arch=(np.int32(16),), gru_hidden_size=np.int64(8)
    )
    assert extractor(batch).shape == (3, 2 * 8 + 16)
    assert type(extractor.features_dim) is int
    for bad in ({"gru_hidden_size": True}, {"gru_hidden_size": 8.0}, {"encoder_arch": (16.0,)}):
        with pytest.raises(ValueError, match=r"CADTC .* must be an integer"):
            CADTCExtractor(space, **bad)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"features_extractor_kwargs": {"gru_hidden_size": 0}}, "gru_hidden_size"),
        ({"features_extractor_kwargs": {"encoder_arch": []}}, "encoder_arch"),
        ({"features_extractor_kwargs": {"num_neighbours": 5}}, "not a joint observation"),
        ({"share_features_extractor": True}, "share_features_extractor"),
    ],
)
def test_bad_policy_kwargs_raise_clear_error(kwargs, message):
    env = make_cadtc_vec_env(SMALL, n_envs=1, seed=0)
    with pytest.raises(ValueError, match=message):
        TD3(CADTCPolicy, env, policy_kwargs=kwargs, device="cpu")


def test_local_observation_env_is_rejected():
    from sb3_uav.vec_env import make_uav_vec_env

    with pytest.raises(ValueError, match="not a joint observation"):
        TD3(CADTCPolicy, make_uav_vec_env(SMALL, n_envs=1, seed=0), device="cpu")


def learned_and_random_aoi(
    timesteps: int, learning_starts: int, batch_size: int, n_episodes: int, seeds: tuple[int, ...]
) -> tuple[np.ndarray, np.ndarray]:
    """Per-layout mean AoI of DDPG + CADTC trained for ``timesteps`` (averaged over the
    training ``seeds``) and of random, on the same ``n_episodes`` held-out layouts of a small
    scenario."""
    from sb3_uav.envs.uav_aoi.joint_observation import core_joint_observations
    from stable_baselines3.common.noise import NormalActionNoise

    from sb3_uav.baselines.heuristics import RandomPolicy
    from sb3_uav.evaluation import evaluate_on_heldout

    config = UAVAoIConfig(num_uavs=2, num_sensors=3, area_size_m=100.0)
    learned = []
    for seed in seeds:
        model = DDPG(
            CADTCPolicy,
            make_cadtc_vec_env(config, n_envs=4, seed=seed),
            seed=seed,
            learning_rate=3e-4,
            learning_starts=learning_starts,
            batch_size=batch_size,
            gradient_steps=2,
            gamma=0.95,
            tau=0.01,
            action_noise=NormalActionNoise(np.zeros(2), 0.2 * np.ones(2)),
            device="cpu",
        )
        model.learn(timesteps)
        assert model.num_timesteps == timesteps
        result = evaluate_on_heldout(
            model, config, n_episodes=n_episodes, seed=0, observation_fn=core_joint_observations
        )
        learned.append(result.mean_aoi)
    random = evaluate_on_heldout(
        RandomPolicy(config, seed=0), config, n_episodes=n_episodes, seed=0
    )
    assert all(len(aoi) == len(random.mean_aoi) == n_episodes for aoi in learned)
    return np.mean(learned, axis=0), random.mean_aoi


@pytest.mark.slow
def test_cadtc_learns_to_beat_random_on_a_small_scenario():
    """8,000 steps bring CADTC's AoI clearly below random's, over 3 training seeds.

    One seed is not enough: at this budget an occasional seed does not learn (1 of 8 tried
    here) or collapses into a corner (seed 0 at 4,000 steps and learning rate 1e-3), and
    which seed does so changes with the CPU's floating-point paths. The seeds' mean AoI per
    layout tolerates one such seed.
    """
    from sb3_uav.evaluation import confidence_half_width

    learned, random_aoi = learned_and_random_aoi(8_000, 400, 128, n_episodes=50, seeds=(0, 1, 2))
    # Paired on the same layouts: the gap is not evaluation noise.
    change = learned - random_aoi
    assert change.mean() + confidence_half_width(change) < 0.0


def test_the_learning_check_runs_on_a_tiny_budget():
    """The smoke version of the test above: the same training and evaluation, 64 steps."""
    learned, random_aoi = learned_and_random_aoi(64, 32, 32, n_episodes=2, seeds=(0, 1))
    for aoi in (learned, random_aoi):
        # An AoI is at least one slot.
        assert aoi.shape == (2,) and np.all(aoi >= 1.0) and np.all(np.isfinite(aoi))


@pytest.mark.slow
def test_load_in_a_fresh_process_without_custom_objects(tmp_path):
    import subprocess
    import sys

    env = make_cadtc_vec_env(SMALL, n_envs=1, seed=0)
    model = TD3(CADTCPolicy, env, seed=0, learning_starts=32, batch_size=32, device="cpu")
    model.learn(64)
    model.save(tmp_path / "model.zip")
    observations = env.reset()
    np.save(tmp_path / "obs.npy", observations)
    script = (
        "import numpy as np; from stable_baselines3 import TD3; "
        f"model = TD3.load({str(tmp_path / 'model.zip')!r}, device='cpu'); "
        f"obs = np.load({str(tmp_path / 'obs.npy')!r}); "
        f"np.save({str(tmp_path / 'actions.npy')!r}, model.predict(obs, deterministic=True)[0])"
    )
    subprocess.run([sys.executable, "-c", script], check=True)
    np.testing.assert_array_equal(
        np.load(tmp_path / "actions.npy"), model.predict(observations, deterministic=True)[0]
    )


@pytest.mark.parametrize("algo", ["cadtc", "cadtc-nosc"])
@pytest.mark.parametrize(
    ("num_uavs", "observed_uavs", "observed_sensors"),
    [(1, 0, 2), (2, 1, 1), (4, 3, 2), (6, 3, 2), (6, 2, 4)],
)
def test_the_scenarios_counts_reach_the_features_extractor(
    tmp_path, algo, num_uavs, observed_uavs, observed_sensors
):
    from sb3_uav.learners.factory import make_model

    config = UAVAoIConfig(
        num_uavs=num_uavs,
        num_sensors=5,
        observed_uavs=observed_uavs,
        observed_sensors=observed_sensors,
        episode_length=5,
    )
    model = make_model(algo, config=config, seed=0, learning_starts=10, batch_size=8)
    extractor = model.actor.features_extractor
    assert extractor.layout.num_neighbours == observed_uavs
    model.learn(2 * 5 * num_uavs)
    model.save(tmp_path / "m.zip")
    loaded = type(model).load(tmp_path / "m.zip")
    observations = model.env.reset()
    np.testing.assert_array_equal(
        loaded.predict(observations, deterministic=True)[0],
        model.predict(observations, deterministic=True)[0],
    )


def test_a_neighbour_count_other_than_the_scenarios_is_refused():
    from sb3_uav.learners.factory import make_model

    with pytest.raises(ValueError, match="observes 3 neighbours"):
        make_model(
            "cadtc",
            config=UAVAoIConfig(num_uavs=6, observed_uavs=3),
            policy_kwargs={"features_extractor_kwargs": {"num_neighbours": 2}},
        )


def test_train_builds_cadtc_for_another_neighbour_count(tmp_path):
    from sb3_uav.cli import commands as cli

    argv = [
        "train", "--algo", "cadtc", "--set", "observed_uavs=3", "--set", "num_uavs=6",
        "--set", "episode_length=5", "--env-steps", "10", "--eval-freq", "0", "--no-progress",
        "--out", str(tmp_path / "m"),
    ]  # fmt: skip
    assert cli.main(argv) == 0


def test_the_skip_connection_passes_the_own_messages_gradient_to_the_encoder():
    """The skip part of the features is the own message with its gradient: the encoder
    learns through it as through the GRU (values alone cannot show a detach)."""
    space, batch, layout = joint_space_and_batch()
    extractor = CADTCExtractor(space)
    extractor(batch)[:, 128:].sum().backward()
    through_skip = [p.grad.clone() for p in extractor.encoder.parameters()]
    extractor.zero_grad()
    own = batch[:, layout.own_slice]
    extractor.encoder(own).sum().backward()
    for skip, direct in zip(through_skip, extractor.encoder.parameters(), strict=True):
        th.testing.assert_close(skip, direct.grad)
    assert any(grad.abs().sum() > 0 for grad in through_skip)
