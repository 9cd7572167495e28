"""Issue 30, continued (tests/test_faults_issue30.py holds the first part): the tests that catch
the next bug of the same kind, the ``--out`` edge cases, SIGTERM to a benchmark's workers and
tampered model files; each bad input one line (``sb3-uav CMD: error: ...``), exit 2 for usage
and 1 at run time."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import usage_error
from sb3_uav.envs import UAVAoIConfig

from sb3_uav.training.run import RunSetupError, TrainingRun

SMALL = UAVAoIConfig(num_uavs=2, num_sensors=3, episode_length=5)


# A resume whose record gains or loses a key ---------------------------------------------------


def _recorded(tmp_path, record: dict) -> TrainingRun:
    """The small ddpg run of ``tmp_path``, with ``record`` written as its NAME.yaml."""
    run = TrainingRun(
        algo="ddpg", config=SMALL, env_steps=100, hyperparams={"tau": 0.01}, out=tmp_path / "m"
    )
    run.config_path.write_text(yaml.safe_dump(record, sort_keys=False))
    return run


def _without(values: dict, path: str) -> dict:
    """A deep copy of ``values`` less the key at the dotted ``path``."""
    values = yaml.safe_load(yaml.safe_dump(values))
    *parents, key = path.split(".")
    inner = values
    for parent in parents:
        inner = inner[parent]
    del inner[key]
    return values


@pytest.mark.parametrize(
    ("change", "line"),
    [
        # The given run has a hyperparameter its record lacks (a key gained).
        ("record lacks hyperparams.tau", "hyperparams.tau: recorded (not set), given 0.01"),
        # The record has a hyperparameter the given run lacks (a key lost).
        (
            "record has train_freq",
            "hyperparams.train_freq: recorded 5, given (not set)",
        ),
        # A whole top-level section only the record has.
        ("record has message_channel", "message_channel.loss: recorded 0.5, given (not set)"),
    ],
)
def test_a_resume_whose_record_gains_or_loses_a_key_is_refused(tmp_path, change, line):
    """Only a key's value compared on the keys both sides have would let each through: the
    run resumes with settings its checkpoints were not trained with."""
    from sb3_uav.training.checkpoints import resume_differences, resume_settings_note
    from sb3_uav.training.resume import RunState

    given = TrainingRun(
        algo="ddpg", config=SMALL, env_steps=100, hyperparams={"tau": 0.01}, out=tmp_path / "m"
    ).to_dict()
    if change == "record lacks hyperparams.tau":
        record = _without(given, "hyperparams.tau")
    elif change == "record has train_freq":
        record = {**given, "hyperparams": {**given["hyperparams"], "train_freq": 5}}
    else:
        record = {**given, "message_channel": {"loss": 0.5}}
    refused, accepted = resume_differences(record, given)
    assert refused == [f"  {line}"] and accepted == []
    # Both ways round: a key gained is a key lost seen from the other side.
    refused_back, _ = resume_differences(given, record)
    assert len(refused_back) == 1
    run = _recorded(tmp_path, record)
    with pytest.raises(RunSetupError, match="these settings differ") as refusal:
        resume_settings_note(run, RunState.read(run.out).record)
    assert line in str(refusal.value)


def test_a_resume_whose_record_matches_is_not_refused(tmp_path):
    """The control of the test above: its run against its own record resumes in silence."""
    from sb3_uav.training.checkpoints import resume_settings_note
    from sb3_uav.training.resume import RunState

    run = _recorded(tmp_path, {})
    run.config_path.write_text(yaml.safe_dump(run.to_dict(), sort_keys=False))
    note = resume_settings_note(run, RunState.read(run.out).record)
    assert note is None or "changed settings" not in note


# A confidence interval at another level than 95% ----------------------------------------------


@pytest.mark.parametrize(
    ("confidence", "quantile"),
    [
        # Student-t table, 3 degrees of freedom: t_{0.95, 3} and t_{0.995, 3}.
        (0.90, 2.353363434801823),
        (0.95, 3.182446305284263),
        (0.99, 5.840909309733349),
    ],
)
def test_a_confidence_interval_at_another_level_uses_it(confidence, quantile):
    """A half-width that kept 95%'s quantile (0.975), or took the level as the quantile
    (``ppf(confidence)``), would pass a 95%-only test."""
    from scipy import stats

    from sb3_uav.evaluation import confidence_half_width

    values = np.array([1.0, 2.0, 3.0, 4.0])  # sample std sqrt(5/3), n = 4
    assert stats.t.ppf(0.5 + confidence / 2, df=3) == pytest.approx(quantile)
    expected = quantile * math.sqrt(5.0 / 3.0) / math.sqrt(4.0)
    assert confidence_half_width(values, confidence=confidence) == pytest.approx(expected)
    assert confidence_half_width(values, confidence) == pytest.approx(expected)


@pytest.mark.parametrize("confidence", [0.0, 1.0, 95.0, -0.5, float("nan"), float("inf")])
def test_a_confidence_level_outside_0_1_is_refused(confidence):
    from sb3_uav.evaluation import confidence_half_width

    with pytest.raises(ValueError, match="confidence must be in"):
        confidence_half_width(np.array([1.0, 2.0, 3.0]), confidence=confidence)


# MADDPG's reward normalisation with n-step returns --------------------------------------------


def test_maddpg_normalises_an_n_step_reward_by_its_n_step_shift(monkeypatch):
    """Rewards 1..6 of one env, gamma 0.5, n = 3, an episode end after the second step,
    mean m = 2 and std s = 4 frozen: the critic's target is (R - m (1 + ... + gamma^(k-1))) / s
    for the k <= n steps R sums (next Q-values 0 here). A shift by m alone, by n m, or by the
    full n-step sum at an episode end each gives another target."""
    import torch as th
    from stable_baselines3.common.logger import configure

    from sb3_uav.maddpg import MADDPG, maddpg, make_centralized_vec_env

    env = make_centralized_vec_env(SMALL, n_envs=1, seed=0)
    model = MADDPG(
        "MlpPolicy", env, n_steps=3, gamma=0.5, buffer_size=20, learning_starts=0, seed=0,
        device="cpu",
    )  # fmt: skip
    model.set_logger(configure(None, []))
    buffer = model.replay_buffer
    buffer.rewards[:6, 0] = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    buffer.dones[1, 0] = 1.0  # the first episode ends after its second step
    buffer.pos = 6
    model.reward_mean, model.reward_std = 2.0, 4.0
    indices = np.array([0, 1, 2, 3, 5])
    monkeypatch.setattr(buffer, "sample", lambda size, env=None: buffer._get_samples(indices, env))
    next_q_values = model.critic_target.agent_q_values
    monkeypatch.setattr(
        model.critic_target,
        "agent_q_values",
        lambda obs, actions: [th.zeros_like(q) for q in next_q_values(obs, actions)],
    )
    targets = []
    mse_loss = maddpg.F.mse_loss

    def recording(current, target):
        targets.append(target.detach().clone())
        return mse_loss(current, target)

    monkeypatch.setattr(maddpg.F, "mse_loss", recording)
    model.train(gradient_steps=1, batch_size=len(indices))
    # index 0: 1 + 0.5 * 2 (the episode ends), shift 2 * 1.5; index 1: 2, shift 2;
    # index 2: 3 + 0.5 * 4 + 0.25 * 5, shift 2 * 1.75; index 3: 4 + 2.5 + 1.5;
    # index 5, the last stored step: 6 alone, shift 2.
    expected = [(2 - 3) / 4, (2 - 2) / 4, (6.25 - 3.5) / 4, (8 - 3.5) / 4, (6 - 2) / 4]
    # The team reward is every agent's: one column per UAV, all equal.
    assert targets[0].shape == (len(indices), SMALL.num_uavs)
    np.testing.assert_allclose(targets[0].numpy(), np.tile(np.c_[expected], 2), rtol=1e-6)


# 20. --out edge cases and path templates ------------------------------------------------------

TRAIN = ["train", "--algo", "ddpg", "--env-steps", "10", "--eval-freq", "0", "--no-progress"]


@pytest.mark.parametrize(
    ("out", "message"),
    [
        # Before: .zip and .yaml written (hidden), ...zip for "..", m.zip beside the folder m/.
        ("", "'' names no run"),
        (".", "'.' is a folder"),
        ("..", "'..' is a folder"),
        ("m/", "'m/' is a folder: --out names a run's files"),
        ("folder", "'folder' is a folder"),
    ],
)
def test_train_out_that_names_no_run_is_one_usage_line(tmp_path, monkeypatch, capsys, out, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "folder").mkdir()
    line = usage_error(capsys, [*TRAIN, "--out", out])
    assert line.startswith("sb3-uav train: error: argument --out: ") and message in line
    assert "models/NAME" in line
    assert sorted(path.name for path in tmp_path.iterdir()) == ["folder"]


@pytest.mark.parametrize("out", ["", ".", ".."])
def test_a_run_whose_out_names_no_file_is_refused_from_python(out):
    with pytest.raises(ValueError, match="names no run"):
        TrainingRun(algo="ddpg", out=Path(out))


@pytest.mark.parametrize(
    ("template", "message"),
    [
        # Before: accepted, formatted to "a_<class 'str'>.zip".
        ("a_{aoi_weight.__class__}.zip", "{aoi_weight.__class__} is none of them"),
        ("a_{seed[0]}.zip", "{seed[0]} is none of them"),
        ("a_{seed!r}.zip", "{seed} has a conversion"),
        ("a_{seed:{aoi_weight}}.zip", "{seed} has a conversion or a nested field"),
        ("a_{seed.zip", "ValueError"),
    ],
)
def test_a_path_template_with_more_than_its_fields_is_refused(tmp_path, capsys, template, message):
    from conftest import TINY_PRESET

    preset = tmp_path / "preset.yaml"
    preset.write_text(yaml.safe_dump({**TINY_PRESET, "models": {"mine": template}}))
    argv = ["benchmark", "--preset", str(preset), "--out", str(tmp_path / "o"), "--no-progress"]
    line = usage_error(capsys, argv)
    assert "may use only the placeholders {aoi_weight} and {seed}" in line and message in line
    assert not (tmp_path / "o").exists()


def test_a_path_template_with_a_format_spec_is_still_accepted(tmp_path):
    from sb3_uav.benchmark.trained import check_models, model_file

    check_models("p", {"mine": "m/lam{aoi_weight}_seed{seed:02d}.zip"}, set())
    assert model_file("m/lam{aoi_weight}_seed{seed:02d}.zip", 0.5, 3) == Path("m/lam0.5_seed03.zip")


# 16. SIGTERM to a benchmark with --jobs 2 stops its workers -----------------------------------


def _children(pid: int) -> set[int]:
    """The processes whose parent is ``pid`` (from /proc)."""
    children = set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue  # it ended meanwhile
        if int(fields[1]) == pid:
            children.add(int(stat.parent.name))
    return children


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")
def test_sigterm_to_a_benchmark_with_two_jobs_stops_its_workers_checkpointed(tmp_path):
    """Before: the parent exited 143 at once; its two workers and the resource tracker lived
    on and wrote run files 4-10 s later. Now each worker checkpoints its learner and ends,
    the parent waits for them, and no process of the benchmark is left."""
    import os
    import signal
    import subprocess
    import sys
    import time

    from conftest import TINY_PRESET

    preset = tmp_path / "preset.yaml"
    budget = {"env_steps": 10_000_000, "curve_every_env_steps": 0}
    preset.write_text(
        yaml.safe_dump({**TINY_PRESET, **budget, "learners": ["ddpg"], "heuristics": []})
    )
    out = tmp_path / "o"
    argv = ["benchmark", "--preset", str(preset), "--out", str(out), "--jobs", "2"]
    worker = "import sys; from sb3_uav.cli.commands import main; sys.exit(main(sys.argv[1:]))"
    process = subprocess.Popen(
        [sys.executable, "-c", worker, *argv, "--no-progress"],
        cwd=tmp_path,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    models = out / "runs" / "models"
    try:
        deadline = time.monotonic() + 240
        # Each run's NAME.yaml is written just before it learns.
        while len(list(models.glob("*.yaml"))) < 2:
            assert process.poll() is None, process.communicate()[0]
            assert time.monotonic() < deadline, "the workers never started training"
            time.sleep(0.2)
        children = _children(process.pid)
        assert len(children) >= 2  # the two workers, and the resource tracker
        process.send_signal(signal.SIGTERM)
        output, _ = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == 128 + signal.SIGTERM, output
    assert "interrupted (SIGTERM)" in output and "Traceback" not in output, output
    deadline = time.monotonic() + 10
    while any(_alive(pid) for pid in children) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not [pid for pid in children if _alive(pid)], output
    # Each learner wrote its checkpoint before it ended, and no run finished after.
    for record in models.glob("*.yaml"):
        assert list(models.glob(f"{record.stem}_checkpoints/*_env_steps.zip")), output
    assert not list((out / "runs").glob("*.json"))


# 19. Tampered model files: one usage line each, via evaluate --model ----------------------------


class _Pickled:
    def __reduce__(self):
        return (print, ("code ran from the model file",))


@pytest.fixture(scope="module")
def trained_zip(tmp_path_factory):
    """A tiny ddpg run's NAME.zip and NAME.yaml, and the weights of one with another net."""
    from sb3_uav.training.trainer import train

    folder = tmp_path_factory.mktemp("tampered")
    paths = {}
    for name, net in (("m", [16]), ("w", [8])):
        hyperparams = {"learning_starts": 5, "batch_size": 4, "policy_kwargs": {"net_arch": net}}
        run = TrainingRun(
            algo="ddpg", config=SMALL, env_steps=10, hyperparams=hyperparams,
            out=folder / name, checkpoint_freq=None, eval_freq=0,
        )  # fmt: skip
        train(run, progress_bar=False)
        paths[name] = run.model_path
    return paths


def _tampered(tmp_path, source: Path, entries=None, data=None) -> Path:
    """A copy of ``source`` (with its NAME.yaml) whose ``entries`` are replaced or added and
    whose data has ``data`` changed."""
    import json
    import shutil
    import zipfile

    out = tmp_path / "t.zip"
    entries = dict(entries or {})
    with zipfile.ZipFile(source) as original, zipfile.ZipFile(out, "w") as copy:
        for name in original.namelist():
            content = entries.pop(name, original.read(name))
            if name == "data" and data:
                content = json.dumps({**json.loads(content), **data}).encode()
            copy.writestr(name, content)
        for name, content in entries.items():
            copy.writestr(name, content)
    shutil.copy(source.with_suffix(".yaml"), out.with_suffix(".yaml"))
    return out


def _pickled_weights() -> bytes:
    import io

    import torch as th

    buffer = io.BytesIO()
    th.save({"x": _Pickled()}, buffer)
    return buffer.getvalue()


@pytest.mark.parametrize(
    ("tamper", "message"),
    [
        # Before: UnpicklingError (pickled or corrupt), KeyError: 'policy.optimizer', a torch
        # size mismatch, TypeError (policy_delay, target_policy_noise), ZeroDivisionError.
        ("pickled policy", "its policy.pth does not read as weights: torch.load(weights_only"),
        ("pickled variables", "its pytorch_variables.pth does not read as weights"),
        ("corrupt policy", "its policy.pth does not read as weights"),
        ("extra entry", "holds extra.pth, an entry no DDPG model saves"),
        ("other weights", "its weights do not fit the ddpg model its data describes"),
        ("policy_delay {}", "its data's policy_delay is {}, not an integer >= 1"),
        ("target_policy_noise null", "its data's target_policy_noise is None, not a number"),
        ("n_envs 0", "its data's n_envs is 0, not an integer >= 1"),
    ],
)
def test_a_tampered_model_file_is_one_usage_line(tmp_path, capsys, trained_zip, tamper, message):
    import zipfile

    model = trained_zip["m"]
    weights = zipfile.ZipFile(model).read("policy.pth")
    other = zipfile.ZipFile(trained_zip["w"]).read("policy.pth")
    changes = {
        "pickled policy": {"entries": {"policy.pth": _pickled_weights()}},
        "pickled variables": {"entries": {"pytorch_variables.pth": _pickled_weights()}},
        "corrupt policy": {"entries": {"policy.pth": b"not a torch file"}},
        "extra entry": {"entries": {"extra.pth": weights}},
        "other weights": {"entries": {"policy.pth": other}},
        "policy_delay {}": {"data": {"policy_delay": {}}},
        "target_policy_noise null": {"data": {"target_policy_noise": None}},
        "n_envs 0": {"data": {"n_envs": 0}},
    }[tamper]
    path = _tampered(tmp_path, model, **changes)
    line = usage_error(capsys, ["evaluate", "--model", str(path), "--episodes", "1"])
    assert line.startswith(f"sb3-uav evaluate: error: --model: {path}") and message in line
    assert "code ran" not in capsys.readouterr().out


def test_an_untampered_copy_still_loads(tmp_path, trained_zip):
    from sb3_uav.learners.model_files import load_model

    model, learner, _ = load_model(_tampered(tmp_path, trained_zip["m"]))
    assert learner.name == "ddpg" and model.n_envs >= 1
