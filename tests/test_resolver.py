"""What gets evaluated, resolved once (``sb3_uav.analysis.methods``): a model path or a heuristic
name -> its policy, training scenario, message channel and label; ``NAME.yaml`` read once and
the model checked once per ``sb3-uav evaluate`` and per compare entry; and the evaluation
input built from the learner's own view (``sb3_uav.vec_env.views``), the observation its
training VecEnv gives."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from sb3_uav.envs import UAVAoIConfig
from sb3_uav.envs.observation import global_state_size
from sb3_uav.envs.uav_aoi.message_channel import MessageChannel

from sb3_uav.analysis.methods import Method, resolve, resolve_heuristic, resolve_model
from sb3_uav.cli import commands as cli
from sb3_uav.evaluation import check_model, evaluate_on_heldout, evaluation_seed
from sb3_uav.files import read_yaml_mapping
from sb3_uav.learners.factory import make_model
from sb3_uav.training.run import TrainingRun
from sb3_uav.vec_env import CentralizedView, JointView, LocalView, make_cadtc_vec_env

SMALL = UAVAoIConfig(num_uavs=2, num_sensors=3, episode_length=5)
TINY = {"buffer_size": 500}
STATE = {"policy_kwargs": {"critic_observation": "state"}}
CHANNEL = MessageChannel(loss=0.25, noise_std=0.05)
SCENARIO = ["--set", "num_uavs=2", "--set", "num_sensors=3", "--set", "episode_length=5"]


def saved(tmp_path: Path, algo: str, record: dict | None = None, name: str = "m") -> Path:
    """An untrained ``algo`` model of SMALL; with ``record``, a run record beside it (the
    TrainingRun's, changed by ``record``)."""
    path = tmp_path / f"{name}.zip"
    make_model(algo, config=SMALL, **TINY).save(path)
    if record is not None:
        run = TrainingRun(algo=algo, config=SMALL, out=path.with_suffix(""))
        values = {**run.to_dict(), **record}
        run.config_path.write_text(yaml.safe_dump(values, sort_keys=False))
    return path


def calls_of(monkeypatch: pytest.MonkeyPatch, function) -> list[tuple]:
    """The arguments of every call of ``function`` through any sb3_uav module that holds it."""
    calls: list[tuple] = []

    def counted(*args, **kwargs):
        calls.append(args)
        return function(*args, **kwargs)

    for module in list(sys.modules.values()):
        name = getattr(module, "__name__", None) or ""
        if name.startswith("sb3_uav") and getattr(module, function.__name__, None) is function:
            monkeypatch.setattr(module, function.__name__, counted)
    return calls


# The resolver --------------------------------------------------------------------------------


def test_a_heuristic_name_resolves_to_its_policy_for_the_scenario():
    method = resolve("auction-joint", SMALL)
    assert isinstance(method, Method)
    assert (method.label, method.algo, method.kind) == ("auction-joint",) * 2 + ("heuristic",)
    assert method.config == SMALL and method.scenario == SMALL
    assert method.trained_config is None and method.message_channel is None
    assert method.path is None and method.model is None and not method.is_model
    assert method.check(SMALL).view == "joint"
    # Built again for another scenario, and for a seed.
    other = SMALL.replace(num_uavs=3)
    assert method.policy_for(other).config == other
    assert method.policy_for(SMALL) is method.policy
    planner = resolve_heuristic("planner", SMALL, label="oracle")
    assert (planner.kind, planner.label) == ("oracle", "oracle")
    assert planner.check(SMALL).view == "state"
    with pytest.raises(ValueError, match="unknown heuristic policy"):
        resolve_heuristic("auctoin", SMALL)


def test_a_model_resolves_with_its_scenario_channel_and_label(tmp_path):
    path = saved(tmp_path, "cadtc", {"message_channel": CHANNEL.to_dict()}, name="cadtc_seed0")
    method = resolve(path)
    assert (method.label, method.kind, method.algo) == ("cadtc_seed0", "model", "cadtc")
    assert method.trained_config == SMALL and method.scenario == SMALL
    assert method.message_channel == CHANNEL and method.path == path
    assert method.model is method.policy
    assert method.policy_for(SMALL.replace(num_uavs=3), seed=4) is method.policy
    check = method.check(SMALL)
    assert check.view == "joint" and check.notes == ()
    assert resolve_model(str(path)[: -len(".zip")], label="x").label == "x"
    # Saved from Python: the learner from the zip, nothing recorded.
    bare = resolve(saved(tmp_path, "maddpg", name="bare"))
    assert (bare.algo, bare.trained_config, bare.message_channel) == ("maddpg", None, None)
    assert bare.scenario is None


def test_a_record_that_does_not_fit_the_zip_is_refused(tmp_path):
    path = saved(tmp_path, "ddpg", {"algo": "maddpg"})
    with pytest.raises(ValueError, match=r"labels the model maddpg .* do not belong together"):
        resolve_model(path)
    path = saved(tmp_path, "cadtc", {"message_channel": {"loss": 2.0}}, name="lossy")
    with pytest.raises(ValueError, match="the message_channel of its run record: "):
        resolve_model(path)
    with pytest.raises(FileNotFoundError, match="there is no model file there"):
        resolve_model(tmp_path / "nothing.zip")
    # A recorded scenario the zip does not read: the check says the zip is not its record's.
    path = saved(tmp_path, "ddpg", {"scenario": SMALL.replace(observed_sensors=3).to_dict()})
    with pytest.raises(ValueError, match="record"):
        resolve_model(path, trust_model=True).check(SMALL)


# Read once, checked once -----------------------------------------------------------------------


def test_evaluate_reads_the_record_once_and_checks_the_model_once(tmp_path, monkeypatch, capsys):
    path = saved(tmp_path, "cadtc", {"message_channel": CHANNEL.to_dict()})
    argv = ["evaluate", "--model", str(path), "--episodes", "2", "--no-progress"]
    assert reads_and_checks(monkeypatch, tmp_path, [*argv, "--message-loss", "0.5"]) == 1
    assert "trained with message loss 0.25" in capsys.readouterr().out


def test_a_compare_entry_reads_its_record_once_and_is_checked_once(tmp_path, monkeypatch, capsys):
    path = saved(tmp_path, "ddpg", {})
    argv = ["compare", "--episodes", "2", "--entry", f"m={path}", "--entry", "greedy", *SCENARIO]
    layouts = ["--layouts", "test", "--layouts", "fresh"]
    # One check per entry (the model's and greedy's), not one per layout set as well.
    assert reads_and_checks(monkeypatch, tmp_path, [*argv, *layouts]) == 2


def test_a_transfer_checks_a_model_once_per_point(tmp_path, monkeypatch, capsys):
    path = saved(tmp_path, "ddpg", {})
    argv = ["transfer", "--model", str(path), "--heuristics", "none", "--num-uavs", "2,3"]
    grid = ["--num-sensors", "3,6", "--sensors-per-uav", "1.5", "--episodes", "2"]
    out = ["--no-progress", "--out", str(tmp_path / "out")]
    # The grid {2, 3} x {3, 6} and (3, 4) on the density line: five points, one check each.
    assert reads_and_checks(monkeypatch, tmp_path, [*argv, *grid, *out]) == 5


def test_the_resolver_and_load_model_share_one_reader_of_the_record(tmp_path, monkeypatch):
    from sb3_uav.learners.model_files import load_model, load_recorded_model, load_run_config

    path = saved(tmp_path, "cadtc", {"message_channel": CHANNEL.to_dict()})
    reads = calls_of(monkeypatch, read_yaml_mapping)
    # Before: no loader handed back the record it read, so the resolver read and checked it
    # against the zip itself, a copy of load_model's check.
    model, learner, record = load_recorded_model(path)
    assert model.observation_space.shape is not None
    assert [Path(args[0]).name for args in reads] == ["m.yaml"]
    assert record == load_run_config(path) and learner.name == "cadtc"
    assert (
        load_model(path)[2] == SMALL
        and load_recorded_model(saved(tmp_path, "td3", name="bare"))[2] is None
    )


def reads_and_checks(monkeypatch: pytest.MonkeyPatch, folder: Path, argv: list[str]) -> int:
    """Run the command ``argv``: check that it read the model's record in ``folder`` once
    (``m.yaml``, not a scenario preset), and return how many model checks it made."""
    reads = calls_of(monkeypatch, read_yaml_mapping)
    checks = calls_of(monkeypatch, check_model)
    assert cli.main(argv) == 0
    assert [Path(args[0]).name for args in reads if Path(args[0]).parent == folder] == ["m.yaml"]
    return len(checks)


# The evaluation input is the training VecEnv's observation ------------------------------------


@pytest.mark.parametrize(
    ("algo", "hyperparams", "view", "state"),
    [
        ("ddpg", TINY, LocalView, False),
        ("mappo", {"n_steps": 10}, LocalView, True),  # its value function reads the state
        ("cadtc", TINY, JointView, False),
        ("cadtc", {**TINY, **STATE}, JointView, True),
        ("maddpg", TINY, CentralizedView, False),
    ],
    ids=["local", "local+state", "joint", "joint+state", "centralized"],
)
def test_the_evaluation_input_is_the_training_vec_envs_observation(algo, hyperparams, view, state):
    model = make_model(algo, config=SMALL, n_envs=2, seed=0, hyperparams=hyperparams)
    env = model.get_env().unwrapped
    check = check_model(model, SMALL)
    slot_view = check.slot_view()
    assert type(slot_view) is view is type(env.view)
    assert slot_view.observation_space == env.observation_space == model.observation_space
    state = global_state_size(SMALL) if state else 0
    observations = env.reset()
    for _ in range(3):
        inputs = slot_view.core_observations(env.core).reshape(*observations.shape)
        seen = observations.shape[-1] - state
        np.testing.assert_array_equal(inputs[..., :seen], observations[..., :seen])
        # No UAV observes the global state at execution: zeros stand in for it.
        np.testing.assert_array_equal(inputs[..., seen:], 0.0)
        actions = np.random.default_rng(0).uniform(-1, 1, (env.num_envs, *env.action_space.shape))
        observations, *_ = env.step(actions.astype(np.float32))


def test_evaluation_through_a_channel_gets_the_training_envs_messages():
    model = make_model("cadtc", config=SMALL, **TINY)
    check = check_model(model, SMALL)
    slot_view = check.slot_view(CHANNEL, evaluation_seed(0))
    assert isinstance(slot_view, JointView) and slot_view.message_channel == CHANNEL
    received = []

    class Recorder:
        observation_space = model.observation_space
        policy = model.policy

        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            received.append(observation.copy())
            return model.predict(observation, deterministic=True)

    evaluate_on_heldout(Recorder(), SMALL, n_episodes=2, seed=0, message_channel=CHANNEL)
    # The training VecEnv seeded as the evaluation: the same layouts, drops and noise.
    env = make_cadtc_vec_env(SMALL, n_envs=2, seed=evaluation_seed(0), message_channel=CHANNEL)
    observations = env.reset()
    assert len(received) == SMALL.episode_length
    for inputs in received:
        np.testing.assert_array_equal(inputs, observations)
        observations, *_ = env.step(model.predict(observations, deterministic=True)[0])
