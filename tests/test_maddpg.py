"""MADDPG / MATD3: decentralized actor, centralized critic, training, save/load, evaluation."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import torch as th
import yaml
from sb3_uav.envs import UAVAoIBatch, UAVAoIConfig
from stable_baselines3.common.noise import NormalActionNoise

from sb3_uav.cli import commands as cli
from sb3_uav.evaluation import check_model, evaluate_on_heldout
from sb3_uav.learners.factory import sb3_kwargs
from sb3_uav.learners.model_files import load_model
from sb3_uav.maddpg import (
    MADDPG,
    MATD3,
    CentralizedCritic,
    MADDPGPolicy,
    make_centralized_vec_env,
)
from sb3_uav.training.run import TrainingRun
from sb3_uav.training.trainer import train
from sb3_uav.vec_env import make_uav_vec_env

SMALL = UAVAoIConfig(num_uavs=3, num_sensors=4, episode_length=5)
FAST = {"learning_starts": 32, "batch_size": 16, "buffer_size": 2_000}


def small_model(algorithm=MADDPG, config=SMALL, n_envs=1, seed=0, **kwargs):
    env = make_centralized_vec_env(config, n_envs=n_envs, seed=seed)
    return algorithm("MlpPolicy", env, seed=seed, device="cpu", **{**FAST, **kwargs})


def sample_joint(model, batch_size: int, seed: int = 0) -> tuple[th.Tensor, th.Tensor]:
    """Observations (B, N, d) and actions (B, N, 2) drawn from the model's spaces."""
    model.observation_space.seed(seed)
    model.action_space.seed(seed)
    obs = np.stack([model.observation_space.sample() for _ in range(batch_size)])
    actions = np.stack([model.action_space.sample() for _ in range(batch_size)])
    return th.as_tensor(obs), th.as_tensor(actions)


def test_changing_another_agents_observation_never_changes_an_agents_action():
    model = small_model()
    obs, _ = sample_joint(model, 8)
    base = model.predict(obs.numpy())[0]
    for other in range(SMALL.num_uavs):
        changed = obs.clone()
        changed[:, other] = th.as_tensor(model.policy.actor.observation_space.sample())
        actions = model.predict(changed.numpy())[0]
        keep = [n for n in range(SMALL.num_uavs) if n != other]
        np.testing.assert_array_equal(actions[:, keep], base[:, keep])
        assert not np.array_equal(actions[:, other], base[:, other])


def test_critic_value_depends_on_other_agents_actions():
    model = small_model()
    critic = model.critic
    assert isinstance(critic, CentralizedCritic)
    obs, actions = sample_joint(model, 4)
    actions.requires_grad_(True)
    (q_values,) = critic.agent_q_values(obs, actions)
    q_values[:, 0].sum().backward()
    # Agent 0's value reacts to agents 1 and 2's actions (and observations are in too).
    for other in (1, 2):
        assert actions.grad[:, other].abs().sum() > 0
    assert critic.features_extractor.features_dim == SMALL.num_uavs * obs.shape[-1]


def test_agent_values_are_the_critic_on_own_first_rolled_inputs():
    model = small_model()
    critic = model.critic
    obs, actions = sample_joint(model, 4)
    own = th.as_tensor(np.stack([model.action_space.sample() for _ in range(4)]))
    (q_values,) = critic.agent_q_values(obs, actions)
    (q_own,) = critic.agent_q_values(obs, actions, own_actions=own)
    for n in range(SMALL.num_uavs):
        rolled_obs = th.roll(obs, -n, dims=1)
        (expected,) = critic(rolled_obs, th.roll(actions, -n, dims=1).reshape(4, -1))
        th.testing.assert_close(q_values[:, n], expected[:, 0])
        # Own action replaced by the policy's, the others' kept from the buffer.
        mixed = actions.clone()
        mixed[:, n] = own[:, n]
        (expected,) = critic(rolled_obs, th.roll(mixed, -n, dims=1).reshape(4, -1))
        th.testing.assert_close(q_own[:, n], expected[:, 0])


@pytest.mark.parametrize(
    "timesteps",
    [pytest.param(256, marks=pytest.mark.slow, id="full"), pytest.param(64, id="smoke")],
)
@pytest.mark.parametrize("algorithm", [MADDPG, MATD3])
def test_learn_short(algorithm, timesteps):
    shape = (SMALL.num_uavs, 2)
    noise = NormalActionNoise(np.zeros(shape), 0.1 * np.ones(shape))
    model = small_model(algorithm, n_envs=2, action_noise=noise)
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(timesteps)
    assert model.num_timesteps == timesteps
    assert model.replay_buffer.observations.shape[1:] == (2, SMALL.num_uavs, 16)
    changed = [not th.equal(a, b) for a, b in zip(before, model.policy.parameters(), strict=True)]
    assert all(changed)
    # Two env copies: SB3 vectorises the per-agent noise, one (N, 2) draw per copy.
    assert model.action_noise().shape == (2, SMALL.num_uavs, 2)


def test_plain_maddpg_has_one_critic_no_delay_no_smoothing_and_matd3_has_them():
    maddpg, matd3 = small_model(MADDPG), small_model(MATD3)
    assert len(maddpg.critic.q_networks) == 1
    assert (maddpg.policy_delay, maddpg.target_policy_noise) == (1, 0.0)
    assert len(matd3.critic.q_networks) == 2
    assert (matd3.policy_delay, matd3.target_policy_noise, matd3.target_noise_clip) == (2, 0.2, 0.5)
    flagged = small_model(
        MADDPG, policy_delay=2, target_policy_noise=0.2, policy_kwargs={"n_critics": 2}
    )
    for a, b in zip(flagged.policy.parameters(), matd3.policy.parameters(), strict=True):
        th.testing.assert_close(a, b, rtol=0, atol=0)


def test_delayed_policy_update_leaves_actor_between_updates():
    model = small_model(MATD3)
    model.learn(FAST["learning_starts"] + 1)
    actor = [p.detach().clone() for p in model.actor.parameters()]
    critic = [p.detach().clone() for p in model.critic.parameters()]
    updates = model._n_updates
    # The next step is a policy step iff (updates + 1) is a multiple of policy_delay = 2.
    model.train(gradient_steps=1, batch_size=16)
    actor_moved = not all(
        th.equal(a, b) for a, b in zip(actor, model.actor.parameters(), strict=True)
    )
    assert actor_moved is ((updates + 1) % 2 == 0)
    assert not all(th.equal(a, b) for a, b in zip(critic, model.critic.parameters(), strict=True))


def test_first_updates_on_the_team_reward_leave_the_actor_unsaturated():
    """The collapse of docs/results.md in miniature: the authors' regime (32 env copies,
    batch 1024, 32 gradient steps per train call) on the paper's scenario and team reward,
    two train calls. Without reward normalisation and the pre-tanh penalty
    (``normalize_reward=False, pre_tanh_penalty=0``) they drive the actor's mean |pre-tanh|
    to 7.9 with every action component saturated (|tanh| > 0.99, where the tanh passes under
    2% of the gradient and the actor never comes back); with them, 1.07 and none."""
    config = UAVAoIConfig(reward_mode="difference", aoi_weight=0.5)
    env = make_centralized_vec_env(config, n_envs=32, seed=0)
    shape = (config.num_uavs, 2)
    model = MADDPG(
        "MlpPolicy",
        env,
        batch_size=1024,
        learning_starts=1000,
        gamma=0.96,
        tau=0.01,
        train_freq=(25, "step"),
        gradient_steps=32,
        action_noise=NormalActionNoise(np.zeros(shape), 0.3 * np.ones(shape)),
        seed=0,
        device="cpu",
    )
    model.learn(1700)
    assert model._n_updates == 64
    rows = th.as_tensor(
        model.replay_buffer.observations[:50].reshape(-1, env.observation_space.shape[1])
    )
    with th.no_grad():
        pre_tanh = model.actor.pre_activation(rows)
    assert pre_tanh.abs().mean() < 2.5
    assert (pre_tanh.abs() > 2.647).float().mean() < 0.1
    th.testing.assert_close(th.tanh(pre_tanh), model.actor(rows))


def test_reward_statistics_come_from_the_warmup_data_and_are_saved(tmp_path):
    model = small_model(MADDPG)
    assert model.normalize_reward and model.reward_mean is None
    model.learn(FAST["learning_starts"] + 1)
    warmup = model.replay_buffer.rewards[: FAST["learning_starts"] + 1]
    assert model.reward_mean == pytest.approx(float(warmup.mean()))
    assert model.reward_std == pytest.approx(float(warmup.std()))
    frozen = (model.reward_mean, model.reward_std)
    model.learn(20, reset_num_timesteps=False)
    assert (model.reward_mean, model.reward_std) == frozen
    model.save(tmp_path / "model.zip")
    loaded = MADDPG.load(tmp_path / "model.zip", device="cpu")
    assert (loaded.reward_mean, loaded.reward_std) == frozen
    assert (loaded.normalize_reward, loaded.pre_tanh_penalty, loaded.max_grad_norm) == (
        True,
        1e-3,
        None,
    )


def test_stabilisers_can_be_turned_off_and_bad_values_are_rejected():
    model = small_model(MADDPG, normalize_reward=False, pre_tanh_penalty=0.0, max_grad_norm=0.5)
    model.learn(FAST["learning_starts"] + 4)
    assert model.reward_mean is None
    assert model.logger.name_to_value["train/actor_saturated_fraction"] >= 0
    for kwargs in ({"pre_tanh_penalty": -1.0}, {"max_grad_norm": 0.0}):
        with pytest.raises(ValueError):
            small_model(MADDPG, **kwargs)
    with pytest.raises(ValueError, match="gamma < 1"):
        small_model(MADDPG, n_steps=3, gamma=1.0)


@pytest.mark.parametrize("num_uavs", [1, 2, 5])
def test_joint_shapes(num_uavs):
    config = UAVAoIConfig(num_uavs=num_uavs, num_sensors=3, episode_length=5)
    model = small_model(config=config, n_envs=2, learning_starts=16)
    model.learn(40)
    obs = model.env.reset()
    d = obs.shape[-1]
    assert obs.shape == (2, num_uavs, d)
    assert model.predict(obs)[0].shape == (2, num_uavs, 2)
    assert model.predict(obs[0])[0].shape == (num_uavs, 2)
    flat = model.predict(obs.reshape(2 * num_uavs, d))[0]
    np.testing.assert_array_equal(flat.reshape(2, num_uavs, 2), model.predict(obs)[0])
    tensors = sample_joint(model, 3)
    assert all(q.shape == (3, num_uavs) for q in model.critic.agent_q_values(*tensors))
    assert model.critic.features_extractor.features_dim == num_uavs * d


def test_predict_rejects_a_wrong_row_size():
    model = small_model()
    with pytest.raises(ValueError, match="rows of size"):
        model.predict(np.zeros((SMALL.num_uavs, 5), dtype=np.float32))


@pytest.mark.parametrize(
    "timesteps", [pytest.param(96, marks=pytest.mark.slow, id="full"), pytest.param(48, id="smoke")]
)
def test_same_seed_identical_parameters(timesteps):
    def trained() -> list[th.Tensor]:
        model = small_model(MATD3, n_envs=2, seed=3)
        model.learn(timesteps)
        return [p.detach().clone() for p in model.policy.parameters()]

    for first, second in zip(trained(), trained(), strict=True):
        th.testing.assert_close(first, second, rtol=0, atol=0)


LOAD_AND_PREDICT = """
import sys
import numpy as np
from sb3_uav.maddpg import MATD3
model = MATD3.load(sys.argv[1], device="cpu")
np.save(sys.argv[3], model.predict(np.load(sys.argv[2]))[0])
print(type(model.policy).__name__, len(model.critic.q_networks), model.policy_delay)
"""


def test_save_load_equal_predictions(tmp_path):
    """The in-process (smoke) version of the fresh-process test below."""
    model = small_model(MATD3)
    model.learn(40)
    model.save(tmp_path / "model.zip")
    loaded = MATD3.load(tmp_path / "model.zip", device="cpu")
    assert type(loaded.policy) is MADDPGPolicy
    assert (len(loaded.critic.q_networks), loaded.policy_delay) == (2, 2)
    obs, _ = sample_joint(model, 6)
    np.testing.assert_array_equal(loaded.predict(obs.numpy())[0], model.predict(obs.numpy())[0])


@pytest.mark.slow
def test_save_load_in_a_fresh_process_equal_predictions(tmp_path):
    model = small_model(MATD3)
    model.learn(64)
    model.save(tmp_path / "model.zip")
    obs, _ = sample_joint(model, 6)
    np.save(tmp_path / "obs.npy", obs.numpy())
    done = subprocess.run(
        [sys.executable, "-c", LOAD_AND_PREDICT, str(tmp_path / "model.zip"),
         str(tmp_path / "obs.npy"), str(tmp_path / "actions.npy")],
        capture_output=True, text=True, check=False, timeout=60,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["MADDPGPolicy", "2", "2"]
    np.testing.assert_array_equal(np.load(tmp_path / "actions.npy"), model.predict(obs.numpy())[0])


def test_centralized_rows_are_the_cores_local_observations():
    env = make_centralized_vec_env(SMALL, n_envs=1, seed=5)
    core = UAVAoIBatch(SMALL, num_envs=1)
    np.testing.assert_array_equal(env.reset()[0], core.reset(seed=5)[0])
    rng = np.random.default_rng(0)
    for _ in range(3):
        actions = rng.uniform(-1, 1, (1, SMALL.num_uavs, 2)).astype(np.float32)
        np.testing.assert_array_equal(env.step(actions)[0][0], core.step(actions)[0][0])


def test_evaluate_on_heldout_runs_a_maddpg_model_through_the_common_path():
    model = small_model()
    result = evaluate_on_heldout(model, SMALL, n_episodes=3, seed=0)
    assert result.n_episodes == 3
    again = evaluate_on_heldout(model, SMALL, n_episodes=3, seed=0)
    np.testing.assert_array_equal(result.mean_aoi, again.mean_aoi)


def test_noise_from_the_spec_draws_per_agent_and_one_agents_noise_is_rejected():
    shape = (SMALL.num_uavs, 2)
    spec = {"action_noise": {"type": "ornstein_uhlenbeck", "sigma": 0.3, "decay_episodes": 10}}
    model = small_model(n_envs=2, **sb3_kwargs(spec, action_shape=shape))
    model.learn(FAST["learning_starts"] + 2)
    draw = model.action_noise()
    assert draw.shape == (2, *shape) and not np.allclose(draw, draw[:, :1])
    one_agents = small_model(action_noise=NormalActionNoise(np.zeros(2), np.ones(2)))
    # SB3's noises draw from the global RNG: probing the noise's shape leaves it as it was.
    _, keys, position, *_ = np.random.get_state()  # noqa: NPY002
    with pytest.raises(ValueError, match=r"draws shape \(2,\); MADDPG needs the joint"):
        one_agents.learn(1)
    _, keys_after, position_after, *_ = np.random.get_state()  # noqa: NPY002
    assert position_after == position and np.array_equal(keys_after, keys)


def test_per_agent_env_is_rejected_with_a_clear_error():
    with pytest.raises(ValueError, match="centralized env"):
        MADDPG("MlpPolicy", make_uav_vec_env(SMALL, n_envs=1, seed=0), device="cpu")
    with pytest.raises(ValueError, match="share_features_extractor"):
        small_model(policy_kwargs={"share_features_extractor": True})


def test_training_run_writes_uav_and_eval_tensorboard_tags(tmp_path, scalar_tags):
    run = TrainingRun(
        algo="maddpg",
        config=SMALL,
        env_steps=80,
        n_envs=2,
        hyperparams=FAST,
        out=tmp_path / "models" / "maddpg",
        tensorboard_log=str(tmp_path / "runs"),
        checkpoint_freq=40,
        eval_freq=40,
        eval_episodes=2,
    )
    model = train(run, progress_bar=False)
    assert isinstance(model, MADDPG) and isinstance(model.policy, MADDPGPolicy)
    assert model.num_timesteps == 80
    # The centralized view is evaluated on the core's local observations (N, d) per copy.
    assert check_model(model, SMALL).observation_fn is None
    tags = scalar_tags(tmp_path / "runs")
    for key in ("mean_aoi", "mean_energy", "collisions", "served"):
        assert f"uav/{key}" in tags
        assert f"eval/{key}" in tags
    loaded, learner, config = load_model(run.model_path)
    assert learner.name == "maddpg" and config == SMALL
    obs = make_centralized_vec_env(SMALL, seed=1).reset()
    np.testing.assert_array_equal(loaded.predict(obs)[0], model.predict(obs)[0])


def test_cli_trains_and_evaluates_matd3(tmp_path, capsys):
    hyperparams = tmp_path / "fast.yaml"
    hyperparams.write_text(yaml.safe_dump(FAST))
    out = tmp_path / "models" / "matd3"
    args = [
        "train", "--algo", "matd3", "--env-steps", "60", "--hyperparams", str(hyperparams),
        "--out", str(out), "--eval-freq", "0", "--set", "num_uavs=3", "--set", "num_sensors=4",
        "--set", "episode_length=5", "--no-progress",
    ]  # fmt: skip
    assert cli.main(args) == 0
    # One SB3 timestep per env step for the centralized learner.
    assert "for 60 env steps (60 SB3 timesteps)" in capsys.readouterr().out
    evaluate = ["evaluate", "--model", str(out.with_suffix(".zip")), "--episodes", "3", "--json",
                "--no-progress"]  # fmt: skip
    assert cli.main(evaluate) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["algo"] == "matd3" and result["n_episodes"] == 3


def test_the_actor_update_is_the_gradient_of_its_own_q_value():
    """MADDPG's actor loss -mean Q_n(x, a_1..mu_n(o_n)..a_N) reaches the actor through its own
    action in the critic: the gradient train() applies is the one of that loss taken by
    hand on the same batch, before the update (a detached action would leave it none)."""
    import copy

    model = small_model(MADDPG, pre_tanh_penalty=0.0)
    model.learn(FAST["learning_starts"] + 1)
    batch = model.replay_buffer.sample(16)
    model.replay_buffer.sample = lambda *args, **kwargs: batch
    actor = copy.deepcopy(model.actor)
    model.train(gradient_steps=1, batch_size=16)
    # The critic's step came first: the actor loss used the critic as it is now.
    (own_q_values,) = model.critic.agent_q_values(
        batch.observations,
        batch.actions,
        own_actions=th.tanh(actor.pre_activation(batch.observations)),
        first_only=True,
    )
    expected = th.autograd.grad(-own_q_values.mean(), list(actor.parameters()))
    for parameter, gradient in zip(model.actor.parameters(), expected, strict=True):
        assert parameter.grad is not None
        th.testing.assert_close(parameter.grad, gradient)
    assert any(gradient.abs().sum() > 0 for gradient in expected)
