"""Learning levers of the critic (issue 29.4): a LayerNorm critic (``policy_kwargs:
{critic_layer_norm: true}``) and periodic resets of the networks (``reset_every_episodes``,
Nikishin et al. 2022), each off by default and then exactly today's training."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest
import torch as th
from conftest import usage_error
from sb3_uav.envs import UAVAoIConfig
from stable_baselines3 import DDPG
from stable_baselines3.common.policies import ContinuousCritic
from torch import nn

from sb3_uav.cadtc import CADTCPolicy
from sb3_uav.cadtc.critics import LayerNormCritic
from sb3_uav.learners.factory import make_model
from sb3_uav.learners.fast_updates import FastDDPG, FastTD3
from sb3_uav.learners.hyperparam_checks import validate_hyperparams
from sb3_uav.learners.model_files import load_model, zip_data
from sb3_uav.training.run import TrainingRun
from sb3_uav.training.trainer import train

SMALL = UAVAoIConfig(num_uavs=3, num_sensors=4, episode_length=5)
TIMESTEPS_PER_EPISODE = SMALL.episode_length * SMALL.num_uavs
ARCH = {
    "net_arch": {"pi": [16], "qf": [16, 8]},
    "features_extractor_kwargs": {"encoder_arch": [8], "gru_hidden_size": 4},
}
# One gradient step per joint episode from the first one on (one env copy).
SETTINGS = {"learning_starts": 0, "batch_size": 16, "buffer_size": 1_000}


def cadtc(layer_norm: bool | None = None, policy_kwargs: dict | None = None, **overrides):
    """A small CADTC model from seed 0 on one env copy, ``critic_layer_norm`` given when not
    None."""
    policy_kwargs = {**ARCH, **(policy_kwargs or {})}
    if layer_norm is not None:
        policy_kwargs["critic_layer_norm"] = layer_norm
    settings = {**SETTINGS, **overrides}
    return make_model(
        "cadtc", config=SMALL, n_envs=1, seed=0, policy_kwargs=policy_kwargs, **settings
    )


def module_types(network: nn.Module) -> list[type]:
    return [type(module) for module in network.modules() if not list(module.children())]


# LayerNorm critic ---------------------------------------------------------------------------


@pytest.mark.parametrize("critic_observation", ["local", "joint", "state"])
def test_the_layer_norm_critic_normalises_each_hidden_layer_and_not_the_actor(critic_observation):
    model = cadtc(True, policy_kwargs={"critic_observation": critic_observation})
    assert model.policy.critic_observation == critic_observation
    assert model.policy.critic_layer_norm is True
    for critic in (model.critic, model.critic_target):
        assert isinstance(critic, LayerNormCritic)
        (q_net,) = critic.q_networks
        assert [type(m) for m in q_net] == [
            nn.Linear, nn.LayerNorm, nn.ReLU, nn.Linear, nn.LayerNorm, nn.ReLU, nn.Linear
        ]  # fmt: skip
        assert [m.normalized_shape for m in q_net if isinstance(m, nn.LayerNorm)] == [(16,), (8,)]
    for actor in (model.actor, model.actor_target):
        assert nn.LayerNorm not in module_types(actor)


@pytest.mark.parametrize("layer_norm", [None, False])
def test_without_the_layer_norm_the_critic_is_todays(layer_norm):
    model = cadtc(layer_norm)
    assert type(model.critic) is ContinuousCritic and type(model.critic_target) is ContinuousCritic
    assert nn.LayerNorm not in module_types(model.policy)
    assert model.policy.critic_layer_norm is False


def test_the_layer_norm_off_builds_todays_network_and_on_draws_the_same_linear_layers():
    # Today's network: no critic_layer_norm key. Off: the same parameters in the same order,
    # and the generator left where it was. On: the same Linear weights (LayerNorm draws
    # nothing), plus the LayerNorms' ones and zeros.
    built = {}
    for layer_norm in (None, False, True):
        model = cadtc(layer_norm)
        built[layer_norm] = (model.policy, th.get_rng_state())
    (today, today_rng), (off, off_rng), (on, on_rng) = built[None], built[False], built[True]
    assert th.equal(off_rng, today_rng) and th.equal(on_rng, today_rng)
    named_today, named_off = list(today.named_parameters()), list(off.named_parameters())
    assert [name for name, _ in named_off] == [name for name, _ in named_today]
    assert all(th.equal(a, b) for (_, a), (_, b) in zip(named_off, named_today, strict=True))

    def of_type(policy: nn.Module, kind: type) -> list[th.Tensor]:
        return [p for m in policy.modules() if type(m) is kind for p in m.parameters()]

    assert not of_type(today, nn.LayerNorm)
    assert all(
        th.equal(a, b)
        for a, b in zip(of_type(on, nn.Linear), of_type(today, nn.Linear), strict=True)
    )
    norms = [m for m in on.modules() if isinstance(m, nn.LayerNorm)]
    assert len(norms) == 4  # 2 hidden layers of the critic and of its target
    assert all(th.equal(m.weight, th.ones_like(m.weight)) and not m.bias.any() for m in norms)


def test_the_layer_norm_critic_round_trips(tmp_path):
    model = cadtc(True)
    model.learn(3 * TIMESTEPS_PER_EPISODE)
    model.save(tmp_path / "ln.zip")
    observations = th.as_tensor(
        np.random.default_rng(0).uniform(0, 1, (6, *model.observation_space.shape)),
        dtype=th.float32,
    )
    actions = th.as_tensor(np.random.default_rng(1).uniform(-1, 1, (6, 2)), dtype=th.float32)
    with th.no_grad():
        expected = model.critic(observations, actions)[0]
    for loaded in (DDPG.load(tmp_path / "ln.zip"), load_model(tmp_path / "ln.zip")[0]):
        assert isinstance(loaded.policy, CADTCPolicy) and loaded.policy.critic_layer_norm
        assert isinstance(loaded.critic, LayerNormCritic)
        state, loaded_state = model.policy.state_dict(), loaded.policy.state_dict()
        assert list(state) == list(loaded_state)
        assert all(th.equal(state[key], loaded_state[key]) for key in state)
        with th.no_grad():
            assert th.equal(loaded.critic(observations, actions)[0], expected)
    constructor = model.policy._get_constructor_parameters()
    assert constructor["critic_layer_norm"] is True


# Periodic resets ----------------------------------------------------------------------------


def watched(model) -> list[dict]:
    """Record, for each ``train`` call of ``model``: its timesteps, the critic's first-layer
    weights on entry and exit, Adam's step count on exit, and each reset's torch generator
    state and the parameters it drew."""
    calls: list[dict] = []
    train, reset = model.train, model.reset_networks

    def first_layer() -> th.Tensor:
        return model.critic.q_networks[0][0].weight.detach().clone()

    def watching_train(*args, **kwargs):
        call = {"timesteps": model.num_timesteps, "entry": first_layer(), "resets": []}
        calls.append(call)
        train(*args, **kwargs)
        call["exit"] = first_layer()
        state = model.critic.optimizer.state
        call["adam_steps"] = {int(s["step"]) for s in state.values()}
        call["actor_adam_steps"] = {int(s["step"]) for s in model.actor.optimizer.state.values()}

    def watching_reset():
        rng = th.get_rng_state()
        reset()
        policy = {key: value.clone() for key, value in model.policy.state_dict().items()}
        calls[-1]["resets"].append((rng, policy, first_layer()))

    model.train, model.reset_networks = watching_train, watching_reset
    return calls


def fresh_policy(model, rng: th.Tensor) -> dict[str, th.Tensor]:
    """The state of a policy built as ``model``'s from the generator state ``rng``."""
    th.set_rng_state(rng)
    policy = model.policy_class(
        model.observation_space, model.action_space, model.lr_schedule, **model.policy_kwargs
    )
    return policy.state_dict()


@pytest.mark.parametrize("layer_norm", [False, True])
def test_resets_draw_fresh_networks_every_e_episodes_and_restart_adam(layer_norm):
    model = cadtc(layer_norm, reset_every_episodes=2)
    assert isinstance(model, FastDDPG)
    assert model.reset_every_timesteps == 2 * TIMESTEPS_PER_EPISODE
    calls = watched(model)
    buffer = model.replay_buffer
    model.learn(6 * TIMESTEPS_PER_EPISODE)
    # One train call per joint episode, one gradient step each: resets at episodes 2 and 4,
    # none at 6, the budget's last call (the model would end untrained).
    assert [call["timesteps"] // TIMESTEPS_PER_EPISODE for call in calls] == [1, 2, 3, 4, 5, 6]
    assert [len(call["resets"]) for call in calls] == [0, 1, 0, 1, 0, 0]
    assert model.n_resets == 2 and model._n_updates == 6
    # Adam starts again at each reset: its step counts are the steps since the last reset.
    assert [call["adam_steps"] for call in calls] == [{1}, {1}, {2}, {1}, {2}, {3}]
    assert [call["actor_adam_steps"] for call in calls] == [{1}, {1}, {2}, {1}, {2}, {3}]
    for before, call in itertools.pairwise(calls):
        # Nothing changes the weights between train calls; a reset changes them on entry.
        assert th.equal(call["entry"], before["exit"])
        for rng, policy, first_layer in call["resets"]:
            assert not th.equal(first_layer, before["exit"])
            expected = fresh_policy(model, rng)
            assert list(policy) == list(expected)
            assert all(th.equal(policy[key], expected[key]) for key in expected)
            # The targets start as copies of the fresh networks.
            for name in ("actor", "critic"):
                for key in expected:
                    if key.startswith(f"{name}."):
                        assert th.equal(policy[key], policy[key.replace(name, f"{name}_target", 1)])
    assert model.replay_buffer is buffer and buffer.pos == 6 * SMALL.episode_length
    assert model.num_timesteps == 6 * TIMESTEPS_PER_EPISODE


def test_resets_follow_the_seed():
    runs = []
    for _ in range(2):
        model = cadtc(True, reset_every_episodes=2)
        model.learn(5 * TIMESTEPS_PER_EPISODE)
        runs.append([p.detach().clone() for p in model.policy.parameters()])
    assert all(th.equal(a, b) for a, b in zip(*runs, strict=True))


def test_without_resets_nothing_resets():
    model = cadtc()
    assert model.reset_every_timesteps is None and "reset_every_timesteps" not in vars(model)
    calls = watched(model)
    model.learn(6 * TIMESTEPS_PER_EPISODE)
    assert [len(call["resets"]) for call in calls] == [0] * 6
    assert [call["adam_steps"] for call in calls] == [{n} for n in range(1, 7)]
    assert model.n_resets == 0 and not {"_reset_interval", "n_resets"} & set(vars(model))


def test_a_boundary_before_the_first_update_resets_nothing():
    # Learning starts after episode 3: the boundary at episode 2 passed with nothing learnt.
    model = cadtc(reset_every_episodes=2, learning_starts=3 * TIMESTEPS_PER_EPISODE)
    calls = watched(model)
    model.learn(6 * TIMESTEPS_PER_EPISODE)
    assert [call["timesteps"] // TIMESTEPS_PER_EPISODE for call in calls] == [4, 5, 6]
    assert [len(call["resets"]) for call in calls] == [0, 0, 0]


def test_resets_count_joint_episodes_over_env_copies_and_for_td3():
    # 2 copies: each train call is 2 joint episodes; a reset every 4 episodes is every
    # other call, counted in timesteps that do not depend on the copies.
    model = make_model(
        "td3", config=SMALL, n_envs=2, seed=0, reset_every_episodes=4,
        policy_kwargs={"net_arch": [8]}, **SETTINGS,
    )  # fmt: skip
    assert isinstance(model, FastTD3)
    assert model.reset_every_timesteps == 4 * TIMESTEPS_PER_EPISODE
    calls = watched(model)
    model.learn(10 * TIMESTEPS_PER_EPISODE)
    assert [call["timesteps"] // TIMESTEPS_PER_EPISODE for call in calls] == [2, 4, 6, 8, 10]
    assert [len(call["resets"]) for call in calls] == [0, 1, 0, 1, 0]


def test_a_saved_model_keeps_resetting_after_it_loads(tmp_path):
    model = cadtc(reset_every_episodes=2)
    model.learn(3 * TIMESTEPS_PER_EPISODE)
    assert model.n_resets == 1
    model.save(tmp_path / "resets.zip")
    model.save_replay_buffer(tmp_path / "buffer.pkl")
    env = model.get_env()
    loaded = FastDDPG.load(tmp_path / "resets.zip", env=env)
    loaded.load_replay_buffer(tmp_path / "buffer.pkl")
    assert loaded.reset_every_timesteps == 2 * TIMESTEPS_PER_EPISODE
    assert (loaded.n_resets, loaded._reset_interval, loaded.num_timesteps) == (1, 1, 45)
    calls = watched(loaded)
    loaded.learn(3 * TIMESTEPS_PER_EPISODE, reset_num_timesteps=False)
    # Episodes 4, 5, 6: a reset at 4, none at 6 (the last call).
    assert [len(call["resets"]) for call in calls] == [1, 0, 0]
    assert loaded.n_resets == 2
    # Learning again from a count of 0 resets again from the start of the count.
    calls.clear()
    loaded.learn(3 * TIMESTEPS_PER_EPISODE)
    assert [len(call["resets"]) for call in calls] == [0, 1, 0]


# Checks -------------------------------------------------------------------------------------


@pytest.mark.parametrize("algo", ["ippo", "mappo", "cadtc-ppo-targets", "maddpg", "matd3", "tqc"])
def test_resets_are_refused_for_learners_that_do_not_reset(algo):
    with pytest.raises(ValueError, match=f"reset_every_episodes.*not {algo}: remove it") as error:
        validate_hyperparams(algo, {"reset_every_episodes": 10})
    assert "cadtc, cadtc-nosc, ddpg, td3" in str(error.value)
    assert "\n" not in str(error.value) and "unknown" not in str(error.value)


@pytest.mark.parametrize("value", [0, -3, 2.5, True, "10"])
def test_a_reset_interval_must_be_a_positive_integer(value):
    with pytest.raises(ValueError, match="'reset_every_episodes' must be an integer >= 1"):
        validate_hyperparams("cadtc", {"reset_every_episodes": value})


def test_resets_and_a_warm_start_are_refused_together():
    with pytest.raises(ValueError, match="discards the imitation warm start"):
        validate_hyperparams(
            "cadtc", {"reset_every_episodes": 10, "imitation": {"teacher": "auction-joint"}}
        )


def test_the_layer_norm_flag_must_be_a_bool_and_is_cadtcs():
    with pytest.raises(ValueError, match=r"'policy_kwargs\.critic_layer_norm' must be true or"):
        validate_hyperparams("cadtc", {"policy_kwargs": {"critic_layer_norm": "yes"}})
    model = cadtc()
    with pytest.raises(ValueError, match="critic_layer_norm must be true or false, got 1"):
        CADTCPolicy(
            model.observation_space, model.action_space, model.lr_schedule, critic_layer_norm=1
        )
    with pytest.raises(ValueError, match=r"unknown hyperparameter 'policy_kwargs\.critic_layer"):
        validate_hyperparams("ddpg", {"policy_kwargs": {"critic_layer_norm": True}})


def test_train_refuses_resets_for_a_ppo_learner_in_one_line(capsys, tmp_path):
    hyperparams = tmp_path / "resets.yaml"
    hyperparams.write_text("reset_every_episodes: 500\n")
    argv = ["train", "--algo", "ippo", "--hyperparams", str(hyperparams), "--env-steps", "100"]
    line = usage_error(capsys, [*argv, "--out", str(tmp_path / "m"), "--no-progress"])
    assert "'reset_every_episodes' (periodic network resets) is for the DDPG/TD3" in line
    assert not (tmp_path / "m.zip").exists()


def test_a_resumed_run_keeps_resetting(tmp_path):
    # The checkpoint at episode 2, written before that episode's train call, holds the
    # setting and no reset yet; the resumed run's train calls are at episodes 3 to 8: it
    # resets at 3 (the first call of the interval that began at 2), 4 and 6, not at 8, its
    # last call.
    hyperparams = {**SETTINGS, "reset_every_episodes": 2, "policy_kwargs": ARCH}
    episode_steps = SMALL.episode_length
    run = TrainingRun(
        algo="cadtc", config=SMALL, env_steps=3 * episode_steps, n_envs=1,
        hyperparams=hyperparams, out=tmp_path / "run", tensorboard_log=None,
        checkpoint_freq=2 * episode_steps, eval_freq=0,
    )  # fmt: skip
    train(run, progress_bar=False)
    (checkpoint,) = (tmp_path / "run_checkpoints").glob("run_10_env_steps.zip")
    saved = zip_data(checkpoint)
    assert saved["reset_every_timesteps"] == 2 * TIMESTEPS_PER_EPISODE
    resumed = dataclasses.replace(run, env_steps=8 * episode_steps)
    model = train(resumed, resume=True, progress_bar=False)
    assert isinstance(model, FastDDPG) and model.num_timesteps == 8 * TIMESTEPS_PER_EPISODE
    assert saved.get("n_resets", 0) == 0 and model.n_resets == 3
