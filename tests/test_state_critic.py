"""A critic that sees the global state (``critic_observation="state"``): the state itself, the
views that append it, the policy that hides it from the actor, and the paths that build,
train, save, load and evaluate such a model."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from sb3_uav.envs import UAVAoIBatch, UAVAoIConfig, uav_aoi_v0
from sb3_uav.envs.observation import global_state_size, global_states

from sb3_uav.cadtc import CADTCExtractor
from sb3_uav.evaluation import check_model, evaluate_on_heldout
from sb3_uav.global_state import LocalAndStateExtractor, ObservationPrefixExtractor
from sb3_uav.learners.factory import make_model
from sb3_uav.learners.model_files import load_model
from sb3_uav.learners.registry import get_learner, reads_state
from sb3_uav.vec_env import JointView, LocalView, make_view

SMALL = UAVAoIConfig(num_uavs=3, num_sensors=4, episode_length=6)
STATE = {"policy_kwargs": {"critic_observation": "state"}}


def test_the_global_state_by_hand():
    config = UAVAoIConfig(num_uavs=2, num_sensors=2, area_size_m=100.0, episode_length=9)
    state = global_states(
        uav_positions_m=np.array([[[10.0, 20.0], [30.0, 40.0]]]),
        sensor_positions_m=np.array([[[50.0, 60.0], [70.0, 100.0]]]),
        aoi_slots=np.array([[1, 10]]),
        remaining_bits=np.array([[0.0, config.data_size_bits / 4]]),
        config=config,
    )
    expected = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 1.0, 0.1, 1.0, 0.0, 0.25]
    np.testing.assert_allclose(state, [expected], rtol=1e-6)
    assert state.dtype == np.float32 and state.shape == (1, global_state_size(config))


def test_the_pettingzoo_state_is_the_batch_state_and_changes_with_the_buffers():
    env = uav_aoi_v0.parallel_env(SMALL)
    env.reset(seed=3)
    core = env.unwrapped._core
    np.testing.assert_array_equal(env.state(), core.states()[0])
    before = env.state()
    env.step({agent: np.zeros(2, dtype=np.float32) for agent in env.agents})
    moved = core.remaining_bits[0] != SMALL.data_size_bits
    k = SMALL.num_sensors
    buffers = slice(2 * SMALL.num_uavs + 3 * k, None)
    np.testing.assert_allclose(env.state()[buffers], core.remaining_bits[0] / SMALL.data_size_bits)
    assert moved.any() == (not np.array_equal(before[buffers], env.state()[buffers]))


@pytest.mark.parametrize("view_class", [LocalView, JointView])
def test_a_view_with_state_appends_each_copys_state_to_its_slots(view_class):
    plain, with_state = view_class(SMALL), view_class(SMALL, with_state=True)
    size = global_state_size(SMALL)
    assert with_state.observation_space.shape[0] == plain.observation_space.shape[0] + size
    np.testing.assert_array_equal(with_state.observation_space.high[-size:], 1.0)
    core = UAVAoIBatch(SMALL, num_envs=2)
    local = core.reset(seed=1)
    observations = with_state.observations(core, local)
    np.testing.assert_array_equal(observations[:, :-size], plain.observations(core, local))
    n = SMALL.num_uavs
    for slot in range(2 * n):
        np.testing.assert_array_equal(observations[slot, -size:], core.states()[slot // n])
    assert with_state.observation_space.contains(observations[0])


def test_make_view_refuses_the_state_for_the_centralized_learner():
    with pytest.raises(ValueError, match="per-agent learner; maddpg"):
        make_view(get_learner("maddpg"), SMALL, with_state=True)


def state_model(algo: str = "cadtc", **overrides):
    return make_model(
        algo, config=SMALL, n_envs=2, seed=0, hyperparams=STATE, learning_starts=12,
        batch_size=16, **overrides,
    )  # fmt: skip


def test_the_actor_never_reads_the_state_and_the_critic_does():
    model = state_model()
    policy = model.policy
    size = global_state_size(SMALL)
    assert policy.state_size == size and reads_state(STATE)
    assert isinstance(policy.actor.features_extractor, ObservationPrefixExtractor)
    assert isinstance(policy.actor.features_extractor.inner, CADTCExtractor)
    assert isinstance(policy.critic.features_extractor, LocalAndStateExtractor)
    observations = th.tensor(model.env.reset(), requires_grad=True)
    actions = policy.actor(observations)
    (gradient,) = th.autograd.grad(actions.sum(), observations)
    assert gradient[:, -size:].abs().max() == 0
    assert gradient[:, :-size].abs().max() > 0
    q_value = policy.critic(observations, actions.detach())[0]
    (critic_gradient,) = th.autograd.grad(q_value.sum(), observations)
    assert critic_gradient[:, -size:].abs().max() > 0
    joint_size = observations.shape[1] - size
    local_size = policy.actor.features_extractor.inner.layout.local_size
    # The neighbours' blocks and the mask are not the critic's.
    assert critic_gradient[:, local_size:joint_size].abs().max() == 0


def test_a_state_model_trains_saves_loads_and_evaluates_the_same(tmp_path):
    model = state_model()
    model.learn(60)
    check = check_model(model, SMALL)
    assert check.view == "joint"
    core = UAVAoIBatch(SMALL, num_envs=2)
    core.reset(seed=0)
    padded = check.observation_fn(core)
    assert padded.shape[-1] == model.observation_space.shape[0]
    # Zeros stand in for the state at execution.
    np.testing.assert_array_equal(padded[..., -global_state_size(SMALL) :], 0.0)
    before = evaluate_on_heldout(model, SMALL, n_episodes=3, seed=0)
    model.save(tmp_path / "m.zip")
    record = {"algo": "cadtc", "scenario": SMALL.to_dict(), "hyperparams": STATE, "n_envs": 2}
    from sb3_uav.learners.model_files import load_sb3_model

    loaded = load_sb3_model(tmp_path / "m.zip", get_learner("cadtc"), record, device="cpu")
    assert loaded.policy.state_size == model.policy.state_size
    after = evaluate_on_heldout(loaded, SMALL, n_episodes=3, seed=0)
    np.testing.assert_array_equal(before.episode_return, after.episode_return)


def test_the_actions_do_not_depend_on_the_state_given():
    model = state_model()
    size = global_state_size(SMALL)
    observations = model.env.reset()
    noisy = observations.copy()
    noisy[:, -size:] = np.random.default_rng(0).random((len(noisy), size))
    np.testing.assert_array_equal(
        model.predict(observations, deterministic=True)[0],
        model.predict(noisy, deterministic=True)[0],
    )


def test_an_env_without_the_state_is_refused_for_a_state_critic():
    from sb3_uav.vec_env import make_cadtc_vec_env

    with pytest.raises(ValueError, match="do not end with the global state"):
        make_model("cadtc", make_cadtc_vec_env(SMALL, n_envs=1), hyperparams=STATE)


@pytest.mark.parametrize(
    ("policy_kwargs", "message"),
    [
        ({"critic_observation": "state", "state_size": 0}, "state_size must be >= 1"),
        ({"critic_observation": "local", "state_size": 5}, "state_size must be >= 1"),
    ],
)
def test_an_inconsistent_state_size_is_refused(policy_kwargs, message):
    from stable_baselines3 import DDPG

    from sb3_uav.cadtc import CADTCPolicy
    from sb3_uav.vec_env import make_cadtc_vec_env

    with pytest.raises(ValueError, match=message):
        DDPG(CADTCPolicy, make_cadtc_vec_env(SMALL, n_envs=1), policy_kwargs=policy_kwargs)


def test_train_and_load_a_state_critic_from_its_record(tmp_path):
    from sb3_uav.cli import commands as cli

    hyperparams = tmp_path / "state.yaml"
    hyperparams.write_text("policy_kwargs:\n  critic_observation: state\n")
    out = tmp_path / "m"
    argv = [
        "train", "--algo", "cadtc", "--set", "num_uavs=3", "--set", "num_sensors=4",
        "--set", "episode_length=6", "--env-steps", "24", "--n-envs", "2", "--eval-freq", "12",
        "--eval-episodes", "2", "--hyperparams", str(hyperparams), "--no-progress", "--quiet",
        "--out", str(out),
    ]  # fmt: skip
    assert cli.main(argv) == 0
    loaded, learner, config = load_model(out.with_suffix(".zip"), device="cpu")
    assert learner.name == "cadtc" and config == SMALL
    assert loaded.policy.state_size == global_state_size(SMALL)
    result = evaluate_on_heldout(loaded, SMALL, n_episodes=2, seed=0)
    assert np.isfinite(result.episode_return).all()


def test_mappos_actor_never_reads_the_state_and_its_value_function_does(tmp_path):
    from sb3_uav.mappo import MAPPOPolicy, WithoutStateExtractor

    model = make_model("mappo", config=SMALL, n_envs=2, seed=0, n_steps=6)
    policy = model.policy
    size = global_state_size(SMALL)
    assert isinstance(policy, MAPPOPolicy) and policy.state_size == size
    assert isinstance(policy.pi_features_extractor, WithoutStateExtractor)
    observations = th.tensor(model.env.reset(), requires_grad=True)
    actions = policy.get_distribution(observations).distribution.mean
    (gradient,) = th.autograd.grad(actions.sum(), observations)
    assert gradient[:, -size:].abs().max() == 0 and gradient[:, :-size].abs().max() > 0
    (value_gradient,) = th.autograd.grad(policy.predict_values(observations).sum(), observations)
    assert value_gradient[:, -size:].abs().max() > 0
    model.learn(60)
    before = evaluate_on_heldout(model, SMALL, n_episodes=3, seed=0)
    model.save(tmp_path / "m.zip")
    from sb3_uav.learners.model_files import load_sb3_model
    from sb3_uav.learners.registry import default_hyperparams, merge_hyperparams

    hyperparams = merge_hyperparams(default_hyperparams("mappo"), {"n_steps": 6})
    record = {"algo": "mappo", "scenario": SMALL.to_dict(), "n_envs": 2, "hyperparams": hyperparams}

    loaded = load_sb3_model(tmp_path / "m.zip", get_learner("mappo"), record, device="cpu")
    after = evaluate_on_heldout(loaded, SMALL, n_episodes=3, seed=0)
    np.testing.assert_array_equal(before.episode_return, after.episode_return)
    with pytest.raises(ValueError, match="state_size must be >= 1"):
        MAPPOPolicy(model.observation_space, model.action_space, lambda _: 1e-3)


@pytest.mark.parametrize("reference", ["teacher", "clone"])
@pytest.mark.parametrize("algo", ["cadtc", "cadtc-nosc"])
def test_the_cloning_term_reads_the_students_part_of_a_state_critics_input(
    tmp_path, algo, reference
):
    """A state critic with the TD3+BC term (issue 30.17): the critic's input is the joint
    observation followed by the global state, and the term compares the actor's action with
    the teacher's on the joint observation alone (or with the clone, which drops the state
    as the actor does). Before: a shape ValueError at the first update, then a refusal."""
    from sb3_uav.baselines.heuristics import JointAuctionPolicy
    from sb3_uav.imitation import bc_reference_of
    from sb3_uav.training.run import TrainingRun
    from sb3_uav.training.trainer import train

    alpha = 2.5
    imitation = {
        "teacher": "auction-joint", "episodes": 2, "gradient_steps": 5, "batch_size": 16,
        "bc_alpha": alpha, "bc_reference": reference,
    }  # fmt: skip
    hyperparams = {**STATE, "learning_starts": 12, "batch_size": 16, "imitation": imitation}
    run = TrainingRun(
        algo=algo, config=SMALL, env_steps=200, n_envs=2, hyperparams=hyperparams,
        out=tmp_path / "m", checkpoint_freq=None, eval_freq=0, tensorboard_log=None,
    )  # fmt: skip
    model = train(run, progress_bar=False)
    # 200 env steps (rounded up to whole rollouts) of 3 UAVs, past learning_starts' 12 slots.
    assert model.num_timesteps >= 200 * SMALL.num_uavs and model._n_updates > 0
    assert (tmp_path / "m_clone.pth").exists() == (reference == "clone")
    size = global_state_size(SMALL)
    obs = model.replay_buffer.sample(32).observations
    assert obs.shape[1] == model.observation_space.shape[0] and obs[:, -size:].abs().max() > 0
    other = th.zeros((len(obs), 2))
    with th.no_grad():
        if reference == "teacher":
            teacher = JointAuctionPolicy(SMALL)
            wanted = th.as_tensor(teacher.predict(obs[:, :-size].numpy())[0])
        else:
            clone = bc_reference_of(model)
            assert clone is not None
            wanted = clone(obs)
            # The clone drops the state as the actor does.
            noisy = obs.clone()
            noisy[:, -size:] = th.rand((len(obs), size), generator=th.Generator().manual_seed(0))
            np.testing.assert_array_equal(clone(noisy), wanted)
        plain = model.critic.td_q1_forward(obs, other)
        penalty = ((other - wanted) ** 2).sum(-1, keepdim=True)
        expected = plain - plain.abs().mean() / alpha * penalty
        np.testing.assert_allclose(model.critic.q1_forward(obs, other), expected, rtol=1e-5)
        # The wanted action costs nothing.
        np.testing.assert_allclose(
            model.critic.q1_forward(obs, wanted), model.critic.td_q1_forward(obs, wanted), atol=1e-6
        )
