"""The public API: ``import sb3_uav`` (light, lazy), ``make_model`` (one learner per name, the
CLI's), the Gymnasium registration of the centralized env."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest
import torch
from sb3_uav.envs import UAVAoIConfig
from stable_baselines3 import PPO

import sb3_uav
from sb3_uav.learners.factory import make_model
from sb3_uav.learners.fast_updates import fast_algorithm
from sb3_uav.learners.registry import LEARNERS
from sb3_uav.noise import ScheduledActionNoise
from sb3_uav.training.run import TrainingRun
from sb3_uav.training.trainer import build_model
from sb3_uav.vec_env import TargetActions, make_cadtc_vec_env, make_uav_vec_env, make_vec_env

SMALL = UAVAoIConfig(num_uavs=2, num_sensors=3, episode_length=5)
TINY = {"buffer_size": 1_000}


def run_python(code: str, *flags: str) -> subprocess.CompletedProcess:
    """``code`` in a fresh interpreter (nothing imported before it), from the repository."""
    return subprocess.run(
        [sys.executable, *flags, "-c", textwrap.dedent(code)],
        capture_output=True,
        text=True,
        timeout=240,
    )


def test_import_sb3_uav_loads_neither_torch_nor_sb3():
    done = run_python(
        """
        import sys
        import sb3_uav
        heavy = [m for m in ("torch", "stable_baselines3", "supersuit") if m in sys.modules]
        assert not heavy, heavy
        print(len(sb3_uav.__all__))
        """
    )
    assert done.returncode == 0, done.stderr
    assert int(done.stdout) == len(sb3_uav.__all__)


def test_every_public_name_resolves_and_is_listed():
    expected = {
        "make_model", "evaluate_on_heldout", "make_uav_vec_env", "make_cadtc_vec_env",
        "make_centralized_vec_env", "pettingzoo_vec_env", "UAVVecEnv", "CADTCPolicy",
        "CADTCnoSCPolicy", "MADDPG", "MATD3", "make_heuristic", "HEURISTICS", "TrainingRun",
        "train", "load_model",
    }  # fmt: skip
    assert expected <= set(sb3_uav.__all__)
    for name in sb3_uav.__all__:
        value = getattr(sb3_uav, name)
        assert value is not None
        assert name in dir(sb3_uav)
    from sb3_uav.cadtc import CADTCPolicy
    from sb3_uav.evaluation import evaluate_on_heldout

    assert sb3_uav.CADTCPolicy is CADTCPolicy
    assert sb3_uav.evaluate_on_heldout is evaluate_on_heldout
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        sb3_uav.nope  # noqa: B018


ON_POLICY = sorted(name for name, learner in LEARNERS.items() if learner.algorithm is PPO)
OFF_POLICY = sorted(name for name in LEARNERS if name not in ON_POLICY)


@pytest.mark.parametrize("name", OFF_POLICY)
def test_make_model_builds_each_learner_with_the_project_defaults(name):
    learner = LEARNERS[name]
    model = make_model(name, config=SMALL, n_envs=3, seed=0, **TINY)
    # SB3's DDPG and TD3 with the leaner train() of sb3_uav.learners.fast_updates: the same run.
    assert type(model) is fast_algorithm(learner.algorithm)
    assert isinstance(model, learner.algorithm)
    policy_class = (
        learner.algorithm.policy_aliases[learner.policy]
        if isinstance(learner.policy, str)
        else learner.policy
    )
    assert type(model.policy) is policy_class
    assert type(model.env.view) is learner.view and model.env.num_copies == 3
    # The authors' regime of defaults.yaml: one batch-1024 update per joint episode.
    assert model.batch_size == 1024 and model.learning_starts == 2500
    assert (model.train_freq.frequency, model.gradient_steps) == (SMALL.episode_length, 3)
    assert isinstance(model.action_noise, ScheduledActionNoise)


@pytest.mark.parametrize("name", ON_POLICY)
def test_make_model_builds_each_ppo_learner_with_the_mappo_papers_defaults(name):
    model = make_model(name, config=SMALL, n_envs=3, seed=0)
    learner = LEARNERS[name]
    assert type(model) is learner.algorithm and type(model.env.view) is learner.view
    assert isinstance(model.env, TargetActions) is (learner.actions == "targets")
    assert (model.n_steps, model.n_epochs, model.learning_rate) == (50, 10, 7e-4)
    assert (model.gamma, model.gae_lambda, model.ent_coef, model.vf_coef) == (0.99, 0.95, 0.01, 1.0)
    # One mini-batch: the whole rollout of 50 steps of every slot (3 copies x N UAVs).
    assert model.batch_size == 50 * 3 * SMALL.num_uavs
    assert model.env.view.with_state is name.startswith("mappo")


def test_make_model_is_what_sb3_uav_train_builds():
    # --algo cadtc and make_model("cadtc") are one learner: same class, settings and weights.
    run = TrainingRun(algo="cadtc", config=SMALL, n_envs=2, seed=3, hyperparams=TINY)
    trained = build_model(run, make_vec_env(run.learner, SMALL, n_envs=2, seed=3))
    made = make_model("cadtc", config=SMALL, n_envs=2, seed=3, **TINY)
    assert type(made) is type(trained) and type(made.policy) is type(trained.policy)
    for key in ("batch_size", "gamma", "tau", "learning_rate", "gradient_steps", "buffer_size"):
        assert getattr(made, key) == getattr(trained, key), key
    assert made.train_freq == trained.train_freq
    for (name, a), (_, b) in zip(
        made.policy.state_dict().items(), trained.policy.state_dict().items(), strict=True
    ):
        assert torch.equal(a, b), name


def test_make_model_overrides_and_given_envs():
    model = make_model(
        "ddpg",
        config=SMALL,
        batch_size=32,
        policy_kwargs={"net_arch": {"pi": [8], "qf": [8]}},
        updates_per_episode=2,
        **TINY,
    )
    assert model.batch_size == 32 and model.gradient_steps == 2
    assert model.policy.net_arch == {"pi": [8], "qf": [8]}
    env = make_cadtc_vec_env(SMALL, n_envs=4, seed=0)
    model = make_model("cadtc", env, **TINY)
    assert model.env.num_copies == 4 and model.gradient_steps == 4
    with pytest.raises(ValueError, match="'joint' observation view but env gives 'local'"):
        make_model("cadtc", make_uav_vec_env(SMALL, n_envs=1, seed=0), **TINY)
    with pytest.raises(ValueError, match="n_envs=2 but env has 4 env copies"):
        make_model("cadtc", env, n_envs=2, **TINY)
    with pytest.raises(ValueError, match=r"config differs from env\.config"):
        make_model("cadtc", env, config=UAVAoIConfig(), **TINY)
    with pytest.raises(ValueError, match="unknown learner 'ppo'"):
        make_model("ppo")
    with pytest.raises(ValueError, match="did you mean 'batch_size'"):
        make_model("ddpg", config=SMALL, batch_sise=32)


def test_gym_make_works_in_a_fresh_process_and_registers_once():
    done = run_python(
        """
        import gymnasium as gym
        env = gym.make("sb3_uav.envs:UAVAoICentralized-v0", num_uavs=3)
        assert env.spec.max_episode_steps == 25, env.spec
        obs, _ = env.reset(seed=0)
        assert obs.shape[0] == 3
        steps = 0
        while True:
            steps += 1
            obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
            if terminated or truncated:
                break
        assert steps == 25
        from sb3_uav import envs
        envs.register_envs()  # explicit registration: no second registration, no warning
        env = gym.make("UAVAoICentralized-v0", episode_length=7, max_episode_steps=7)
        assert env.spec.max_episode_steps == 7
        """,
        "-W",
        "error",
    )
    assert done.returncode == 0, done.stderr


def test_evaluate_on_heldout_from_the_package_runs_a_made_model():
    model = make_model("cadtc", config=SMALL, n_envs=1, **TINY)
    result = sb3_uav.evaluate_on_heldout(model, SMALL, n_episodes=2, seed=0)
    assert result.n_episodes == 2 and np.all(np.isfinite(result.mean_aoi))
