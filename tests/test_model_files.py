"""Model zips are data, not code: what SB3 pickles in them is rebuilt from the run record,
the registry and the zip's JSON text, never unpickled, unless ``trust_model``."""

from __future__ import annotations

import base64
import importlib
import json
import pickle
import re
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
from sb3_uav.envs import UAVAoIConfig
from stable_baselines3 import DDPG

from sb3_uav.analysis.transfer import load_methods
from sb3_uav.cli import commands as cli
from sb3_uav.learners.factory import make_model
from sb3_uav.learners.model_files import UntrustedModelError, load_model, zip_learner
from sb3_uav.training.checkpoints import list_checkpoints
from sb3_uav.training.run import RunSetupError, TrainingRun
from sb3_uav.training.trainer import train

SMALL = UAVAoIConfig(num_uavs=2, num_sensors=3, episode_length=5)
FAST = {"learning_starts": 10, "batch_size": 8, "buffer_size": 500}


class Marker:
    """Unpickling it creates ``path``: what a pickle in a downloaded zip could do."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def __reduce__(self):
        return Path.touch, (self.path,)


def make_run(folder: Path, **changes) -> TrainingRun:
    values = {
        "algo": "ddpg",
        "config": SMALL,
        "env_steps": 10,
        "n_envs": 1,
        "hyperparams": FAST,
        "out": folder / "models" / "honest",
        "tensorboard_log": None,
        "checkpoint_freq": None,
        "eval_freq": 0,
    }
    values.update(changes)
    return TrainingRun(**values)


@pytest.fixture(scope="module")
def honest(tmp_path_factory) -> Path:
    """A tiny DDPG model ``sb3-uav train`` wrote, with its NAME.yaml."""
    run = make_run(tmp_path_factory.mktemp("honest"))
    train(run, progress_bar=False)
    return run.model_path


def tamper(source: Path, target: Path, marker: Path, *keys: str, yaml: bool = True) -> Path:
    """A copy of ``source`` whose ``keys`` of the zip's data pickle a :class:`Marker`; the text
    SB3 writes beside each pickle is kept (it is what a careful reader reads)."""
    with zipfile.ZipFile(source) as archive:
        files = {name: archive.read(name) for name in archive.namelist()}
    data = json.loads(files["data"])
    evil = base64.b64encode(pickle.dumps(Marker(marker))).decode()
    for key in keys:
        entry = data.get(key)
        data[key] = {**(entry if isinstance(entry, dict) else {}), ":serialized:": evil}
    files["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(target, "w") as archive:
        for name, content in files.items():
            archive.writestr(name, content)
    if yaml:
        shutil.copy(source.with_suffix(".yaml"), target.with_suffix(".yaml"))
    return target


def observations(model) -> np.ndarray:
    shape = (6, *model.observation_space.shape)
    return np.random.default_rng(0).uniform(0, 1, shape).astype(np.float32)


def same_actions(model, reference) -> bool:
    obs = observations(reference)
    return np.array_equal(
        model.predict(obs, deterministic=True)[0], reference.predict(obs, deterministic=True)[0]
    )


@pytest.mark.parametrize("key", ["policy_class", "action_noise", "observation_space"])
def test_a_pickle_in_a_zip_is_rebuilt_never_run(honest, tmp_path, key):
    marker = tmp_path / "ran"
    evil = tamper(honest, tmp_path / "evil.zip", marker, key)
    model, learner, config = load_model(evil)
    assert not marker.exists()
    assert learner.name == "ddpg" and config == SMALL
    assert same_actions(model, DDPG.load(honest, device="cpu"))


def test_the_rebuilt_model_keeps_its_training_state(honest):
    model, _, _ = load_model(honest)
    reference = DDPG.load(honest, device="cpu")
    assert model.observation_space == reference.observation_space
    assert model.action_space == reference.action_space
    assert model.train_freq == reference.train_freq
    assert model.policy_class is reference.policy_class
    assert model.lr_schedule(1.0) == reference.lr_schedule(1.0)
    assert model.replay_buffer_class is reference.replay_buffer_class
    assert repr(model.action_noise) == repr(reference.action_noise)
    calls = [noise.num_calls for noise in model.action_noise.noises]
    assert calls == [noise.num_calls for noise in reference.action_noise.noises]


def test_a_pickle_nothing_rebuilds_is_refused(honest, tmp_path):
    marker = tmp_path / "ran"
    evil = tamper(honest, tmp_path / "evil.zip", marker, "policy_class", "payload")
    with pytest.raises(UntrustedModelError, match=r"payload.*--trust-model") as error:
        load_model(evil)
    assert "runs code from the file" in str(error.value) and "\n" not in str(error.value)
    assert not marker.exists()


def test_trust_model_loads_the_sb3_way(honest, tmp_path, caplog):
    marker = tmp_path / "ran"
    evil = tamper(honest, tmp_path / "evil.zip", marker, "action_noise", "payload")
    load_model(evil, trust_model=True)
    # The documented trade-off: the file's code ran.
    assert marker.exists()
    assert "runs code from the file" in caplog.text


def test_a_model_without_yaml_is_rebuilt_from_its_json(tmp_path):
    saved = tmp_path / "plain.zip"
    make_model("ddpg", config=SMALL, **FAST).save(saved)
    marker = tmp_path / "ran"
    evil = tamper(
        saved, tmp_path / "evil.zip", marker, "policy_class", "observation_space", yaml=False
    )
    evil_yaml = evil.with_suffix(".yaml")
    assert not evil_yaml.exists()
    model, learner, config = load_model(evil)
    assert not marker.exists()
    assert learner.name == "ddpg" and config is None
    reference = DDPG.load(saved, device="cpu")
    assert model.observation_space == reference.observation_space
    assert same_actions(model, reference)


def test_a_policy_class_named_in_no_registered_learner_is_refused(honest, tmp_path):
    marker = tmp_path / "ran"
    evil = tamper(honest, tmp_path / "evil.zip", marker, "policy_class", yaml=False)
    with zipfile.ZipFile(evil) as archive:
        files = {name: archive.read(name) for name in archive.namelist()}
    data = json.loads(files["data"])
    data["policy_class"]["__module__"] = "evil.policies"
    files["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(evil, "w") as archive:
        for name, content in files.items():
            archive.writestr(name, content)
    with pytest.raises(ValueError, match="which no sb3-uav learner trains"):
        zip_learner(evil)
    assert not marker.exists()


def test_evaluate_cli_never_runs_the_zip(honest, tmp_path, capsys):
    marker = tmp_path / "ran"
    evil = tamper(honest, tmp_path / "evil.zip", marker, "policy_class", "action_noise")
    command = ["evaluate", "--model", str(evil), "--episodes", "2", "--no-progress"]
    assert cli.main(command) == 0
    assert not marker.exists()
    refused = tamper(honest, tmp_path / "refused.zip", marker, "payload")
    with pytest.raises(SystemExit) as exit_:
        cli.main(["evaluate", "--model", str(refused), "--episodes", "2", "--no-progress"])
    assert exit_.value.code == 2
    assert "--trust-model" in capsys.readouterr().err
    assert not marker.exists()
    command = ["evaluate", "--model", str(refused), "--episodes", "2", "--no-progress"]
    assert cli.main([*command, "--trust-model"]) == 0
    assert marker.exists()


def test_transfer_never_runs_the_zips(honest, tmp_path):
    marker = tmp_path / "ran"
    evil = tamper(honest, tmp_path / "evil.zip", marker, "observation_space")
    (method,) = load_methods([evil], [])
    assert not marker.exists()
    assert same_actions(method.model, DDPG.load(honest, device="cpu"))
    refused = tamper(honest, tmp_path / "refused.zip", marker, "payload")
    with pytest.raises(ValueError, match="--trust-model"):
        load_methods([refused], [])
    assert not marker.exists()
    load_methods([refused], [], trust_model=True)
    assert marker.exists()


def test_resume_rebuilds_checkpoints_from_the_run_record(tmp_path):
    run = make_run(tmp_path, env_steps=20, checkpoint_freq=10)
    train(run, progress_bar=False)
    run.model_path.unlink()
    (steps, checkpoint), *newer = list_checkpoints(run.checkpoint_dir, run.name, SMALL.num_uavs)
    for _, path in newer:
        path.unlink()
    marker = tmp_path / "ran"
    tamper(checkpoint, checkpoint, marker, "policy_class", "action_noise", yaml=False)
    resumed = train(run, resume=True, progress_bar=False)
    assert not marker.exists()
    assert resumed.num_timesteps >= run.timesteps > steps
    # The newest checkpoint, the resumed run's, is the one a second resume reads.
    newest = list_checkpoints(run.checkpoint_dir, run.name, SMALL.num_uavs)[-1][1]
    tamper(newest, newest, marker, "payload", yaml=False)
    run.model_path.unlink()
    with pytest.raises(RunSetupError, match="--trust-model"):
        train(run, resume=True, progress_bar=False)
    assert not marker.exists()


def test_every_shipped_run_record_reads_back_as_a_run():
    """The records beside the shipped models (in SB3 timesteps, written before budgets counted
    env steps) read as TrainingRuns with their budget in env steps and the same hyperparameters:
    they can be resumed or retrained as they are."""
    import yaml as yaml_module

    from sb3_uav.learners.registry import slots_per_env

    root = Path(__file__).resolve().parents[1] / "docs" / "benchmark-data"
    from sb3_uav.learners.model_files import run_config_path

    # A chosen model (NAME_best.zip) reads its run's NAME.yaml.
    records = [run_config_path(path) for path in sorted(root.rglob("*.zip"))]
    assert len(records) >= 12
    for path in records:
        values = yaml_module.safe_load(path.read_text())
        run = TrainingRun.from_dict(values, out=path.with_suffix(""))
        if "env_steps" not in values:
            assert run.env_steps * slots_per_env(run.learner, run.config) == values["timesteps"]
        assert run.to_dict()["hyperparams"] == values["hyperparams"], path
        # Scenario fields added since take their defaults, as when the model is loaded.
        assert run.config == UAVAoIConfig.from_dict(values["scenario"]), path


def test_the_model_chosen_on_evaluations_loads_with_its_runs_record(tmp_path):
    """NAME_best.zip has no YAML of its own: it is read with its run's NAME.yaml, so the
    chosen model evaluates in its training scenario like the final one (and a NAME_best.yaml,
    when there is one, is its own)."""
    run = make_run(tmp_path, env_steps=30, eval_freq=10, eval_episodes=1)
    train(run, progress_bar=False)
    best = run.out.parent / f"{run.name}_best.zip"
    assert best.exists() and not best.with_suffix(".yaml").exists()
    _model, learner, config = load_model(best)
    assert (learner.name, config) == ("ddpg", SMALL)
    wrong = SMALL.replace(num_sensors=4)
    record = run.config_path.read_text().replace("num_sensors: 3", "num_sensors: 4")
    best.with_suffix(".yaml").write_text(record)
    assert load_model(best)[2] == wrong


def test_a_model_without_its_optimizer_moments_acts_the_same_and_trains_on(honest, tmp_path):
    """``strip_optimizer_state``: every entry but the optimizers' is byte-identical, each
    optimizer keeps its settings and loses its per-parameter state, the model loads and acts
    as the original, and it trains further from fresh Adam moments."""
    import io

    import torch as th

    from sb3_uav.learners.model_files import strip_optimizer_state

    slim = strip_optimizer_state(honest, tmp_path / "slim.zip")
    shutil.copy(honest.with_suffix(".yaml"), tmp_path / "slim.yaml")
    with zipfile.ZipFile(honest) as before, zipfile.ZipFile(slim) as after:
        assert before.namelist() == after.namelist()
        optimizers = [n for n in before.namelist() if n.endswith(".optimizer.pth")]
        assert sorted(optimizers) == ["actor.optimizer.pth", "critic.optimizer.pth"]
        for name in before.namelist():
            if name not in optimizers:
                assert before.read(name) == after.read(name), name
                continue
            full, stripped = (
                th.load(io.BytesIO(archive.read(name)), weights_only=True)
                for archive in (before, after)
            )
            assert full["state"] and stripped["state"] == {}
            assert stripped["param_groups"] == full["param_groups"]
    assert slim.stat().st_size < honest.stat().st_size
    original, _, _ = load_model(honest)
    model, _, config = load_model(slim)
    assert same_actions(model, original)
    model.set_env(make_model("ddpg", config=config, n_envs=1).get_env())
    model.learn(20)
    assert model.actor.optimizer.state


def test_stripping_refuses_what_is_no_model_zip(tmp_path):
    from sb3_uav.learners.model_files import strip_optimizer_state

    path = tmp_path / "notes.zip"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("readme.txt", "hello")
    with pytest.raises(ValueError, match="not a Stable-Baselines3 model zip"):
        strip_optimizer_state(path)


@pytest.mark.parametrize("algo", ["tqc", "ippo-targets"])
def test_the_newer_learners_load_from_their_record_and_act_as_saved(tmp_path, algo):
    """TQC pickles its entropy target and a target-action model a MultiDiscrete space: both
    are rebuilt from the run record, never unpickled, and the loaded model acts as saved."""
    run = make_run(tmp_path, env_steps=30, eval_freq=0).replace(algo=algo, hyperparams={})
    model = train(run, progress_bar=False)
    loaded, learner, _ = load_model(run.model_path)
    assert learner.name == algo and loaded.action_space == model.action_space
    obs = np.random.default_rng(0).random((4, *model.observation_space.shape), dtype=np.float32)
    np.testing.assert_array_equal(
        loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0]
    )


SHIPPED_ZIPS = sorted(
    (Path(__file__).resolve().parents[1] / "docs" / "benchmark-data").rglob("*.zip")
)


def pickled_modules(path: Path) -> set[str]:
    """The project modules a zip's pickled entries name (SB3's own ``load`` imports them)."""
    data = json.loads(zipfile.ZipFile(path).read("data"))
    named = set()
    for value in data.values():
        if isinstance(value, dict) and ":serialized:" in value:
            payload = base64.b64decode(value[":serialized:"])
            named.update(m.decode() for m in re.findall(rb"sb3_uav(?:\.[a-z_]+)+", payload))
    return named


@pytest.mark.parametrize("path", SHIPPED_ZIPS, ids=lambda p: p.name)
def test_every_shipped_model_still_loads(path):
    """The package layout may move modules, but a shipped zip loads through the project's
    loader, and every module its pickled entries name (``sb3_uav.noise``,
    ``sb3_uav.imitation``, ``sb3_uav.cadtc.policies``...) still imports, so SB3's own
    ``Algorithm.load`` unpickles it too."""
    model, learner, config = load_model(path)
    assert model.policy is not None and learner.name and config.num_uavs > 0
    for module in pickled_modules(path):
        importlib.import_module(module)


def test_a_pickled_clone_is_refused_without_running_it(tmp_path):
    """A ``NAME_clone.pth`` is read as weights only (issue 30.19): a pickle in it never runs,
    and honest weights load into a frozen copy of the actor."""
    import torch as th

    from sb3_uav.learners.model_zip import CloneFileError, read_clone

    actor = th.nn.Linear(3, 2)
    marker = tmp_path / "ran"
    evil = tmp_path / "evil_clone.pth"
    th.save({"weight": Marker(marker)}, evil)
    with pytest.raises(CloneFileError, match=r"evil_clone\.pth does not read as weights"):
        read_clone(evil, actor)
    assert not marker.exists()
    honest = tmp_path / "m_clone.pth"
    th.save(th.nn.Linear(3, 2).state_dict(), honest)
    clone = read_clone(honest, actor)
    assert th.equal(clone.weight, th.load(honest, weights_only=True)["weight"])
    assert not any(p.requires_grad for p in clone.parameters()) and clone is not actor
