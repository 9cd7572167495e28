"""Issue 30, model files and state critics: a tampered warm-start clone on resume, a run record
(``NAME.yaml``) that names another learner than its zip holds, a scenario too big for memory,
and fuzzed record fields and state-critic settings; each bad input one line
(``sb3-uav CMD: error: ...``), exit 2 for usage and 1 at run time, never a traceback."""

from __future__ import annotations

import io
import shutil
from pathlib import Path

import pytest
from conftest import usage_error
from sb3_uav.envs import UAVAoIConfig

from sb3_uav.cli import commands as cli
from sb3_uav.training.run import TrainingRun

CADTC_SMALL = UAVAoIConfig(num_uavs=3, num_sensors=4, episode_length=6)
QUIET = ["--no-progress", "--quiet"]


def runtime_error(capsys, argv: list[str]) -> str:
    """Run ``sb3-uav argv``, expecting a run-time error (exit 1) of one line and no traceback;
    return that line."""
    assert cli.main(argv) == 1
    error = capsys.readouterr().err
    assert "Traceback" not in error
    (line,) = [line for line in error.splitlines() if "error:" in line]
    return line


class _Pickled:
    """Unpickling it prints: what a pickle in a downloaded file could do."""

    def __reduce__(self):
        return (print, ("code ran from the model file",))


def _saved(value) -> bytes:
    import torch as th

    buffer = io.BytesIO()
    th.save(value, buffer)
    return buffer.getvalue()


# A tampered NAME_clone.pth on resume ----------------------------------------------------------


@pytest.fixture(scope="module")
def clone_run(tmp_path_factory) -> Path:
    """A tiny CADTC run keeping its warm start's clone in the objective (``bc_reference:
    clone``), with a checkpoint to resume from and its ``m_clone.pth``."""
    from sb3_uav.training.trainer import train

    folder = tmp_path_factory.mktemp("clone")
    imitation = {
        "episodes": 2, "gradient_steps": 5, "batch_size": 16, "bc_alpha": 2.5,
        "bc_reference": "clone",
    }  # fmt: skip
    run = TrainingRun(
        algo="cadtc", config=CADTC_SMALL, env_steps=24, n_envs=1,
        hyperparams={"learning_starts": 12, "batch_size": 8, "imitation": imitation},
        out=folder / "m", checkpoint_freq=12, eval_freq=0, tensorboard_log=None,
    )  # fmt: skip
    train(run, progress_bar=False)
    assert run.clone_path.exists() and any(run.checkpoint_dir.iterdir())
    return folder


def _clone_tampers(clone: Path) -> dict[str, bytes]:
    import torch as th

    state = th.load(clone, weights_only=True)
    first = next(iter(state))
    return {
        "pickled": _saved({"x": _Pickled()}),
        "corrupt": b"not a torch file",
        "truncated": clone.read_bytes()[:100],
        "other shape": _saved({**state, first: th.zeros(3)}),
        "missing weights": _saved({key: state[key] for key in list(state)[1:]}),
        "a tensor": _saved(th.zeros(3)),
    }


@pytest.mark.parametrize(
    ("tamper", "message"),
    [
        # Before: UnpicklingError (pickled, corrupt, truncated), a torch size mismatch or
        # missing keys (RuntimeError), an AttributeError (a tensor): each a traceback.
        ("pickled", "m_clone.pth does not read as weights: torch.load(weights_only=True)"),
        ("corrupt", "m_clone.pth does not read as weights"),
        ("truncated", "m_clone.pth does not read as weights"),
        ("other shape", "m_clone.pth: its weights do not fit the run's actor"),
        ("missing weights", "m_clone.pth: its weights do not fit the run's actor"),
        ("a tensor", "m_clone.pth: its weights do not fit the run's actor"),
    ],
)
def test_a_tampered_clone_on_resume_is_one_line(tmp_path, capsys, clone_run, tamper, message):
    folder = tmp_path / "run"
    shutil.copytree(clone_run, folder)
    clone = folder / "m_clone.pth"
    clone.write_bytes(_clone_tampers(clone)[tamper])
    argv = ["train", "--out", str(folder / "m"), "--resume", "--env-steps", "36", *QUIET]
    line = runtime_error(capsys, argv)
    assert line.startswith(f"sb3-uav train: error: {clone}") and message in line
    assert "train again with --overwrite" in line
    assert "code ran" not in capsys.readouterr().out


def test_an_untampered_clone_resumes(tmp_path, capsys, clone_run):
    folder = tmp_path / "run"
    shutil.copytree(clone_run, folder)
    argv = ["train", "--out", str(folder / "m"), "--resume", "--env-steps", "36", *QUIET]
    assert cli.main(argv) == 0


# A run record of another learner than its zip's ------------------------------------------------

SMALL = UAVAoIConfig(num_uavs=2, num_sensors=3, episode_length=5)


@pytest.fixture(scope="module")
def untrained(tmp_path_factory) -> dict[str, Path]:
    """Untrained models of ddpg, td3, maddpg and matd3 on a tiny scenario, each saved with the
    record ``sb3-uav train`` writes (``NAME.yaml``); and a TD3 without TD3's tricks."""
    import yaml

    from sb3_uav.learners.factory import make_model

    folder = tmp_path_factory.mktemp("learners")
    variants = {name: (name, {}) for name in ("ddpg", "td3", "maddpg", "matd3")}
    # TD3 with DDPG's updates: the record and the zip agree that nothing is delayed.
    variants["td3-plain"] = ("td3", {"policy_delay": 1, "target_policy_noise": 0.0})
    paths = {}
    for name, (algo, extra) in variants.items():
        hyperparams = {"learning_starts": 5, "batch_size": 4, "buffer_size": 100, **extra}
        run = TrainingRun(algo=algo, config=SMALL, env_steps=10, hyperparams=hyperparams)
        model = make_model(
            algo, config=SMALL, n_envs=1, seed=0, hyperparams=run.resolved_hyperparams
        )
        model.save(folder / f"{name}.zip")
        (folder / f"{name}.yaml").write_text(yaml.safe_dump(run.to_dict(), sort_keys=False))
        paths[name] = folder / f"{name}.zip"
    return paths


def _paired(tmp_path: Path, model: Path, record: Path) -> Path:
    """``model``'s zip beside ``record`` as its NAME.yaml."""
    path = tmp_path / "m.zip"
    shutil.copy(model, path)
    shutil.copy(record, path.with_suffix(".yaml"))
    return path


@pytest.mark.parametrize(
    ("zip_of", "record_of", "message"),
    [
        # Before: evaluated as the record's learner, in silence.
        ("ddpg", "td3", "holds a ddpg model (policy_delay 1, no target smoothing) but its run "
         "record labels it td3 (policy_delay 2, target smoothing 0.2 clipped at 0.5)"),
        ("td3", "ddpg", "holds a td3 model (policy_delay 2, target smoothing 0.2 clipped at 0.5) "
         "but its run record labels it ddpg (policy_delay 1, no target smoothing)"),
        ("maddpg", "matd3", "holds a maddpg model (policy_delay 1, no target smoothing) but its "
         "run record labels it matd3"),
        ("matd3", "maddpg", "holds a matd3 model (policy_delay 2, target smoothing 0.2 clipped "
         "at 0.5) but its run record labels it maddpg"),
    ],
)  # fmt: skip
def test_a_record_of_the_other_learner_of_a_policy_class_is_refused(
    tmp_path, capsys, untrained, zip_of, record_of, message
):
    path = _paired(tmp_path, untrained[zip_of], untrained[record_of].with_suffix(".yaml"))
    line = usage_error(capsys, ["evaluate", "--model", str(path), "--episodes", "1"])
    assert line.startswith(f"sb3-uav evaluate: error: --model: {path} ") and message in line
    assert "the two files do not belong together" in line


@pytest.mark.parametrize("name", ["ddpg", "td3", "maddpg", "matd3", "td3-plain"])
def test_a_record_of_its_own_learner_still_loads(untrained, name):
    from sb3_uav.learners.model_files import load_model

    _, learner, config = load_model(untrained[name])
    assert learner.name == name.removesuffix("-plain") and config == SMALL


# A scenario too big for the machine's memory ------------------------------------------------


def test_the_memory_estimate_is_what_the_core_allocates():
    """The estimate of each reward mode against tracemalloc's peak over a construction, a
    reset and two steps, for sizes where the product terms dominate."""
    import tracemalloc

    import numpy as np
    from sb3_uav.envs import UAVAoIBatch
    from sb3_uav.envs.config import core_memory_bytes

    cases = [
        (UAVAoIConfig(num_uavs=60, num_sensors=2_000, episode_length=3), 3),
        (UAVAoIConfig(num_uavs=600, num_sensors=10, episode_length=3), 2),
        (UAVAoIConfig(num_uavs=40, num_sensors=300, reward_mode="difference"), 2),
    ]
    for config, batch in cases:
        tracemalloc.start()
        core = UAVAoIBatch(config, num_envs=batch)
        core.reset(seed=0)
        for _ in range(2):
            core.step(np.full((batch, config.num_uavs, 2), 0.3))
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert 0.9 < peak / core_memory_bytes(config, batch) < 1.15, (config, batch, peak)


def test_a_core_too_big_for_the_memory_is_refused_before_any_array(monkeypatch):
    from sb3_uav.envs import UAVAoIBatch
    from sb3_uav.envs import config as config_module
    from sb3_uav.envs.config import ScenarioTooLarge, core_memory_bytes

    big = UAVAoIConfig(num_uavs=10_000, num_sensors=100_000)
    # 34 bytes per (copy, UAV, SN) entry and 16 per (copy, UAV, UAV) one.
    assert core_memory_bytes(big, 1) == 34 * 10**9 + 16 * 10**8
    monkeypatch.setattr(config_module, "machine_memory_bytes", lambda: 16 * 2**30)
    with pytest.raises(ScenarioTooLarge) as refused:
        UAVAoIBatch(big, num_envs=1)
    assert str(refused.value) == (
        "the scenario is too big for this machine's memory: 1 copy of N=10,000 UAVs and "
        "K=100,000 SNs (team rewards) needs an estimated 33.2 GiB of arrays, more than 50% of "
        "its 16.0 GiB (8.0 GiB): lower num_uavs or num_sensors"
    )
    # Where the machine's memory cannot be read, 16 GiB is assumed.
    monkeypatch.setattr(config_module, "machine_memory_bytes", lambda: None)
    with pytest.raises(ScenarioTooLarge, match="too big for an assumed"):
        UAVAoIBatch(big, num_envs=1)
    small = UAVAoIConfig(num_uavs=50, num_sensors=500, reward_mode="difference")
    with pytest.raises(ScenarioTooLarge, match="or reward_mode 'team'"):
        config_module.check_core_memory(small, 8, memory_bytes=2**20)
    config_module.check_core_memory(small, 8, memory_bytes=2**30)


@pytest.mark.parametrize(
    "argv",
    [
        ["evaluate", "--policy", "greedy", "--episodes", "2"],
        ["train", "--algo", "ddpg", "--env-steps", "10"],
        ["tune", "--algo", "ddpg", "--n-trials", "1", "--env-steps", "10"],
    ],
)
def test_a_scenario_too_big_for_the_memory_is_one_usage_line(tmp_path, capsys, monkeypatch, argv):
    """Before: 7.45 GiB allocated, then a MemoryError (issue 30.19)."""
    from sb3_uav.envs import config as config_module

    monkeypatch.setattr(config_module, "machine_memory_bytes", lambda: 16 * 2**30)
    monkeypatch.chdir(tmp_path)
    big = ["--set", "num_uavs=10000", "--set", "num_sensors=100000"]
    out = ["--out", str(tmp_path / "m")] if argv[0] == "train" else []
    line = usage_error(capsys, [*argv, *big, *out])
    assert f"sb3-uav {argv[0]}: error: the scenario is too big for this machine's memory" in line
    assert "needs an estimated 33.2 GiB of arrays, more than 50% of its 16.0 GiB" in line
    assert list(tmp_path.iterdir()) == []


def test_env_copies_too_many_for_the_memory_are_one_run_time_line(tmp_path, capsys, monkeypatch):
    from sb3_uav.envs import config as config_module

    # One copy of N=100, K=1,000 takes 3.4 MB; 16 of them more than half of 64 MiB.
    monkeypatch.setattr(config_module, "machine_memory_bytes", lambda: 64 * 2**20)
    argv = [
        "train", "--algo", "ddpg", "--env-steps", "10", "--n-envs", "16", "--set",
        "num_uavs=100", "--set", "num_sensors=1000", "--out", str(tmp_path / "m"), *QUIET,
    ]  # fmt: skip
    line = runtime_error(capsys, argv)
    assert line.startswith("sb3-uav train: error: the scenario is too big for this machine's")
    assert "16 copies of N=100 UAVs and K=1,000 SNs" in line and "step fewer copies" in line
    assert not (tmp_path / "m.zip").exists()


# Fuzzed run-record fields and state-critic settings --------------------------------------------

RECORD_FAULTS = [
    # (learner, the change to its NAME.yaml, what the line says); before, where not handled:
    # a traceback (policy_kwargs not a mapping) or evaluated in silence (every other
    # hyperparameter fault).
    ("td3", {"hyperparams.policy_kwargs": "x"}, "'policy_kwargs' must be a mapping, got 'x'"),
    ("td3", {"hyperparams.policy_kwargs": [1]}, "'policy_kwargs' must be a mapping, got [1]"),
    ("td3", {"hyperparams.policy_delay": {}}, "'policy_delay' must be an integer >= 1, got {}"),
    ("td3", {"hyperparams.policy_delay": 0}, "'policy_delay' must be an integer >= 1, got 0"),
    ("td3", {"hyperparams.target_policy_noise": "x"}, "'target_policy_noise' must be a finite"),
    ("td3", {"hyperparams.target_noise_clip": -1}, "'target_noise_clip' must be a finite"),
    # Null where TD3 takes none: a run with it would have failed at its first update.
    ("td3", {"hyperparams.target_policy_noise": None}, "'target_policy_noise' is null, which TD3"),
    ("td3", {"hyperparams.policy_delay": None}, "'policy_delay' is null, which TD3 does not"),
    ("ddpg", {"hyperparams.policy_delay": 2}, "unknown hyperparameter 'policy_delay'"),
    ("ddpg", {"hyperparams.bogus": 1}, "unknown hyperparameter 'bogus'"),
    ("ddpg", {"hyperparams.gamma": 1.5}, "'gamma' must be a finite number in [0.0, 1.0]"),
    ("ddpg", {"hyperparams.learning_rate": "x"}, "'learning_rate' must be"),
    ("ddpg", {"hyperparams.batch_size": 0}, "'batch_size' must be an integer in [1, 1,048,576]"),
    ("maddpg", {"hyperparams.policy_kwargs": {"net_arch": "x"}}, "'policy_kwargs.net_arch'"),
    ("matd3", {"hyperparams.imitation": {}}, "imitation warm-starts the per-agent learners"),
    # Handled before: the action noise and the record's own fields.
    ("ddpg", {"hyperparams.action_noise": {"type": "x"}}, "action_noise"),
    ("ddpg", {"n_envs": 0}, "n_envs must be an integer >= 1, got 0"),
    ("ddpg", {"n_envs": "x"}, "n_envs must be an integer >= 1, got 'x'"),
    ("ddpg", {"hyperparams": "x"}, "hyperparams must be a mapping, got 'x'"),
    ("ddpg", {"algo": 3}, "names the learner 3"),
    ("ddpg", {"algo": None}, "is not an sb3-uav run configuration (no algo and scenario)"),
    ("ddpg", {"scenario": None}, "is not an sb3-uav run configuration (no algo and scenario)"),
    ("ddpg", {"scenario": [1]}, "scenario must be a mapping of UAVAoIConfig fields"),
    ("ddpg", {"scenario.num_uavs": 0}, "UAVAoIConfig.num_uavs must be in [1, 10000], got 0"),
    ("ddpg", {"scenario.bogus": 1}, "unknown UAVAoIConfig field(s) ['bogus']"),
    ("ddpg", {"message_channel": {"loss": 2}}, "loss must be a probability in [0, 1], got 2"),
    # A record of another scenario than the zip's spaces.
    ("ddpg", {"scenario.observed_sensors": 3}, "is not the one its run record gives ddpg"),
]


def _changed(record: dict, changes: dict) -> dict:
    """A copy of ``record`` with each dotted key of ``changes`` set (None for a top-level
    ``algo``/``scenario`` removes it)."""
    import copy

    record = copy.deepcopy(record)
    for dotted, value in changes.items():
        *parents, key = dotted.split(".")
        inner = record
        for parent in parents:
            inner = inner[parent]
        if value is None and key in ("algo", "scenario"):
            del inner[key]
        else:
            inner[key] = value
    return record


@pytest.mark.parametrize(("algo", "changes", "message"), RECORD_FAULTS)
def test_a_faulty_run_record_is_one_usage_line(tmp_path, capsys, untrained, algo, changes, message):
    import yaml

    path = tmp_path / "m.zip"
    shutil.copy(untrained[algo], path)
    record = yaml.safe_load(untrained[algo].with_suffix(".yaml").read_text())
    path.with_suffix(".yaml").write_text(yaml.safe_dump(_changed(record, changes)))
    line = usage_error(capsys, ["evaluate", "--model", str(path), "--episodes", "1"])
    assert line.startswith("sb3-uav evaluate: error: --model") and message in line


@pytest.mark.parametrize(
    "changes",
    [
        # Not read when evaluating, or null (no hyperparameters given): the model is evaluated
        # as recorded.
        {"hyperparams": None},
        {"seed": "x", "env_steps": -1, "tensorboard_log": 3},
    ],
    ids=str,
)
def test_a_record_field_evaluation_does_not_read_is_not_refused(
    tmp_path, capsys, untrained, changes
):
    import yaml

    path = tmp_path / "m.zip"
    shutil.copy(untrained["td3"], path)
    record = yaml.safe_load(untrained["td3"].with_suffix(".yaml").read_text())
    path.with_suffix(".yaml").write_text(yaml.safe_dump(_changed(record, changes)))
    assert cli.main(["evaluate", "--model", str(path), "--episodes", "1"]) == 0


def test_a_state_critic_record_for_a_zip_without_the_state_is_refused(tmp_path, capsys):
    import yaml

    from sb3_uav.learners.factory import make_model

    run = TrainingRun(algo="cadtc", config=CADTC_SMALL, env_steps=12)
    make_model("cadtc", config=CADTC_SMALL, n_envs=1, seed=0).save(tmp_path / "m.zip")
    record = run.to_dict()
    record["hyperparams"]["policy_kwargs"] = {"critic_observation": "state"}
    (tmp_path / "m.yaml").write_text(yaml.safe_dump(record))
    line = usage_error(capsys, ["evaluate", "--model", str(tmp_path / "m.zip"), "--episodes", "1"])
    assert "its observation_space (shape [50], float32) is not the one its run record gives" in line
    record["hyperparams"]["policy_kwargs"] = {"critic_observation": "bogus"}
    (tmp_path / "m.yaml").write_text(yaml.safe_dump(record))
    line = usage_error(capsys, ["evaluate", "--model", str(tmp_path / "m.zip"), "--episodes", "1"])
    assert "'policy_kwargs.critic_observation' must be one of ['local', 'joint', 'state']" in line


STATE_CRITIC_FAULTS = [
    # (learner, critic_observation as YAML, what the line says).
    ("cadtc", "bogus", "must be one of ['local', 'joint', 'state'], got 'bogus'"),
    ("cadtc", "[state]", "must be one of ['local', 'joint', 'state'], got ['state']"),
    ("cadtc", "null", "must be one of ['local', 'joint', 'state'], got None"),
    ("cadtc", "State", "must be one of ['local', 'joint', 'state'], got 'State'"),
    ("cadtc-nosc", "1", "must be one of ['local', 'joint', 'state'], got 1"),
    ("mappo", "joint", "must be one of ['local', 'state'], got 'joint'"),
    ("mappo-targets", "''", "must be one of ['local', 'state'], got ''"),
    ("ddpg", "state", "unknown hyperparameter 'policy_kwargs.critic_observation'"),
    ("td3", "state", "unknown hyperparameter 'policy_kwargs.critic_observation'"),
    ("tqc", "state", "unknown hyperparameter 'policy_kwargs.critic_observation'"),
    ("maddpg", "state", "unknown hyperparameter 'policy_kwargs.critic_observation'"),
    ("matd3", "joint", "unknown hyperparameter 'policy_kwargs.critic_observation'"),
    ("ippo", "state", "unknown hyperparameter 'policy_kwargs.critic_observation'"),
    ("ippo-targets", "local", "unknown hyperparameter 'policy_kwargs.critic_observation'"),
    ("cadtc-ppo-targets", "state", "unknown hyperparameter 'policy_kwargs.critic_observation'"),
]
"""Each learner with a critic_observation it does not take (the learners that take one:
cadtc and cadtc-nosc ``local``/``joint``/``state``, mappo and mappo-targets ``local``/``state``,
which tests/test_state_critic.py trains)."""

STATE_IMITATION_FAULTS = [
    # (learner, the imitation section beside critic_observation: state, what the line says).
    ("cadtc", "{bc_alpha: 2.5, bc_reference: bogus}", "bc_reference must be one of"),
    ("cadtc-nosc", "{bc_alpha: .nan}", "bc_alpha must be a finite number > 0 or null"),
    ("cadtc", "{teacher: random, bc_alpha: 2.5}", "imitation.teacher must be one of"),
    ("cadtc", "{critic_warmup_episodes: -1}", "critic_warmup_episodes must be an integer >= 0"),
    ("mappo", "{bc_alpha: 2.5}", "unknown hyperparameter 'imitation'"),
]


@pytest.mark.parametrize(
    ("algo", "hyperparams", "message"),
    [
        *[(a, f"policy_kwargs: {{critic_observation: {v}}}", m) for a, v, m in STATE_CRITIC_FAULTS],
        *[
            (a, f"policy_kwargs: {{critic_observation: state}}\nimitation: {i}", m)
            for a, i, m in STATE_IMITATION_FAULTS
        ],
    ],
)
def test_a_state_critic_setting_a_learner_does_not_take_is_one_usage_line(
    tmp_path, capsys, algo, hyperparams, message
):
    path = tmp_path / "h.yaml"
    path.write_text(hyperparams + "\n")
    argv = [
        "train", "--algo", algo, "--hyperparams", str(path), "--out", str(tmp_path / "m"),
        "--env-steps", "10", *QUIET,
    ]  # fmt: skip
    line = usage_error(capsys, argv)
    assert line.startswith(f"sb3-uav train: error: hyperparameters of {algo}: ") and message in line
    assert not (tmp_path / "m.yaml").exists()
