"""Resuming never lies: corrupt or incomplete checkpoints, changed settings, nothing to
resume, the env's layout stream, SIGTERM."""

from __future__ import annotations

import json
import logging
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml
from sb3_uav.envs import UAVAoIConfig
from stable_baselines3.common.callbacks import BaseCallback

from sb3_uav.cli import commands as cli
from sb3_uav.training.checkpoints import checkpoint_cpu_seconds, checkpoint_files, list_checkpoints
from sb3_uav.training.run import RunSetupError, TrainingRun
from sb3_uav.training.trainer import train

# No wind: the env's generator then draws layouts only, one per copy and episode.
SMALL = UAVAoIConfig(num_uavs=2, num_sensors=3, episode_length=5, wind_std_mps=0.0)
FAST = {"learning_starts": 40, "batch_size": 32, "buffer_size": 5_000, "gradient_steps": 1}
ENV_STEPS = 120
"""2 copies of 5 env steps per episode: 12 episodes (240 SB3 timesteps, 4 slots per step)."""
PER_STEP = 2
"""SB3 timesteps per env step (one slot per UAV): checkpoint names count env steps."""


def make_run(folder, **changes) -> TrainingRun:
    values = {
        "algo": "ddpg",
        "config": SMALL,
        "env_steps": ENV_STEPS,
        "n_envs": 2,
        "hyperparams": FAST,
        "out": folder / "models" / "run",
        "tensorboard_log": None,
        "checkpoint_freq": 40,
        "eval_freq": 0,
        "eval_episodes": 3,
    }
    values.update(changes)
    return TrainingRun(**values)


class InterruptAt(BaseCallback):
    """Raises KeyboardInterrupt once the model reaches ``steps`` timesteps (a user's Ctrl-C)."""

    def __init__(self, steps: int) -> None:
        super().__init__()
        self.steps = steps

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.steps:
            raise KeyboardInterrupt
        return True


class Resumed(Exception):
    """Raised by :class:`StopAtStart` with the state a run starts training from."""

    def __init__(self, steps: int, buffer: int) -> None:
        super().__init__(steps, buffer)
        self.steps = steps
        self.buffer = buffer


class StopAtStart(BaseCallback):
    """Stops a run as soon as it starts learning, telling from which step and buffer size."""

    def _on_training_start(self) -> None:
        raise Resumed(self.model.num_timesteps, self.model.replay_buffer.size() * self.model.n_envs)

    def _on_step(self) -> bool:
        return True


class RecordLayouts(BaseCallback):
    """Records the sensor layout of every episode the run starts (all copies)."""

    def __init__(self) -> None:
        super().__init__()
        self.layouts: list[np.ndarray] = []

    def _on_training_start(self) -> None:
        self.layouts.append(self.training_env.core.sensor_positions_m.copy())

    def _on_step(self) -> bool:
        if np.any(self.locals["dones"]):
            self.layouts.append(self.training_env.core.sensor_positions_m.copy())
        return True


@pytest.fixture(scope="module")
def interrupted(tmp_path_factory):
    """A run interrupted at 200 timesteps: checkpoints at 160 and 196 (80 pruned)."""
    folder = tmp_path_factory.mktemp("interrupted")
    with pytest.raises(KeyboardInterrupt):
        train(make_run(folder), progress_bar=False, extra_callbacks=[InterruptAt(200)])
    return folder


@pytest.fixture
def copy(interrupted, tmp_path):
    """A copy of the interrupted run's folder that a test may damage."""
    target = tmp_path / "copy"
    shutil.copytree(interrupted, target)
    return target


def steps_of(folder) -> list[int]:
    return [
        steps
        for steps, _ in list_checkpoints(folder / "models" / "run_checkpoints", "run", PER_STEP)
    ]


def files_of(folder, steps):
    return checkpoint_files(folder / "models" / "run_checkpoints", "run", steps, PER_STEP)


def resume(folder, caplog=None, **changes) -> Resumed:
    if caplog is not None:
        caplog.set_level(logging.INFO, logger="sb3_uav.training")
    without_buffer = changes.pop("resume_without_buffer", False)
    with pytest.raises(Resumed) as resumed:
        train(
            make_run(folder, **changes),
            resume=True,
            progress_bar=False,
            extra_callbacks=[StopAtStart()],
            resume_without_buffer=without_buffer,
        )
    return resumed.value


def test_checkpoints_hold_the_env_rng_state_and_are_pruned_whole(interrupted):
    assert steps_of(interrupted) == [160, 196]
    for steps in (160, 196):
        files = files_of(interrupted, steps)
        assert files.replay_buffer.exists()
        state = yaml.safe_load(files.env_rng.read_text())
        assert state["bit_generator"] == "PCG64"
    assert not any(path.exists() for path in files_of(interrupted, 80))
    folder = interrupted / "models" / "run_checkpoints"
    cpu = [checkpoint_cpu_seconds(folder, "run", steps, PER_STEP) for steps in (160, 196)]
    assert 0 < cpu[0] <= cpu[1]


def test_a_resumed_run_counts_the_cpu_seconds_of_its_earlier_part(copy):
    folder = copy / "models" / "run_checkpoints"
    before = checkpoint_cpu_seconds(folder, "run", 196, PER_STEP)
    # Pretend the first part was slower: the resumed checkpoints add to what was recorded.
    progress = files_of(copy, 196).progress
    progress.write_text(json.dumps({**json.loads(progress.read_text()), "cpu_seconds": 1000.0}))
    with pytest.raises(KeyboardInterrupt):
        train(make_run(copy), resume=True, progress_bar=False, extra_callbacks=[InterruptAt(240)])
    newest = steps_of(copy)[-1]
    assert newest > 196
    after = checkpoint_cpu_seconds(folder, "run", newest, PER_STEP)
    assert 1000.0 < after < 1000.0 + 60 and before < 60
    # A checkpoint of an older sb3-uav (no record) or a damaged record reads as unknown.
    for text in ("", "[]", '{"cpu_seconds": -1}', '{"cpu_seconds": "x"}'):
        files_of(copy, newest).progress.write_text(text)
        assert checkpoint_cpu_seconds(folder, "run", newest, PER_STEP) is None


def truncate(path):
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


CORRUPTIONS = {
    "truncated zip": lambda files: truncate(files.model),
    "empty zip": lambda files: files.model.write_bytes(b""),
    "random-bytes zip": lambda files: files.model.write_bytes(np.random.default_rng(0).bytes(4096)),
    "truncated replay buffer": lambda files: truncate(files.replay_buffer),
    "empty env RNG state": lambda files: files.env_rng.write_text(""),
}


@pytest.mark.parametrize("corruption", list(CORRUPTIONS))
def test_a_corrupt_newest_checkpoint_falls_back_to_the_older_one(copy, caplog, corruption):
    CORRUPTIONS[corruption](files_of(copy, 196))
    resumed = resume(copy, caplog)
    assert (resumed.steps, resumed.buffer) == (160, 160)
    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert any("skipping checkpoint" in w and "run_98_env_steps.zip" in w for w in warnings)
    assert any("resuming from" in w and "run_80_env_steps.zip" in w for w in warnings)


def test_no_checkpoint_that_loads_is_refused_listing_each(copy):
    for steps in (160, 196):
        files_of(copy, steps).model.write_bytes(b"")
    with pytest.raises(RunSetupError, match=r"no checkpoint in .* loads") as error:
        train(make_run(copy), resume=True, progress_bar=False)
    assert "run_98_env_steps.zip: the model does not load" in str(error.value)
    assert "run_80_env_steps.zip: the model does not load" in str(error.value)


def test_a_missing_replay_buffer_is_refused_unless_asked_for(copy, caplog):
    files_of(copy, 196).replay_buffer.unlink()
    with pytest.raises(RunSetupError, match="no replay buffer") as error:
        resume(copy)
    message = str(error.value)
    assert "--resume-without-buffer" in message
    assert "run_98_env_steps.zip" in message and "resume from run_80_env_steps.zip" in message
    resumed = resume(copy, caplog, resume_without_buffer=True)
    assert (resumed.steps, resumed.buffer) == (196, 0)
    assert "resuming with an empty one, as asked" in caplog.text


REFUSED = {
    "algo": ({"algo": "td3"}, 'algo: recorded "ddpg", given "td3"'),
    "aoi_weight": (
        {"config": SMALL.replace(aoi_weight=0.9)},
        f"scenario.aoi_weight: recorded {SMALL.aoi_weight}, given 0.9",
    ),
    "num_uavs": ({"config": SMALL.replace(num_uavs=3)}, "scenario.num_uavs: recorded 2, given 3"),
    "hyperparams": (
        {"hyperparams": {**FAST, "batch_size": 64}},
        "hyperparams.batch_size: recorded 32, given 64",
    ),
    "n_envs": ({"n_envs": 1}, "n_envs: recorded 2, given 1"),
    "seed": ({"seed": 1}, "seed: recorded 0, given 1"),
}


@pytest.mark.parametrize("setting", list(REFUSED))
def test_resuming_with_other_settings_is_refused_listing_the_difference(copy, setting):
    changes, line = REFUSED[setting]
    recorded = (copy / "models" / "run.yaml").read_text()
    with pytest.raises(RunSetupError, match="recorded vs given") as error:
        resume(copy, **changes)
    assert f"  {line}" in str(error.value).splitlines()
    # Nothing was rewritten with settings the model never trained with.
    assert (copy / "models" / "run.yaml").read_text() == recorded


def test_every_difference_is_listed(copy):
    with pytest.raises(RunSetupError) as error:
        resume(copy, seed=3, n_envs=1, config=SMALL.replace(num_uavs=3, aoi_weight=0.9))
    listed = [line for line in str(error.value).splitlines() if line.startswith("  ")]
    assert [line.split(":")[0].strip() for line in listed] == [
        "n_envs",
        "scenario.aoi_weight",
        "scenario.num_uavs",
        "seed",
    ]


def test_settings_safe_on_resume_are_accepted_and_said(copy, caplog):
    resumed = resume(copy, caplog, env_steps=200, eval_freq=20, eval_episodes=2, checkpoint_freq=60)
    assert resumed.steps == 196
    assert "env_steps: recorded 120, given 200" in caplog.text
    assert "eval_episodes: recorded 3, given 2" in caplog.text
    record = yaml.safe_load((copy / "models" / "run.yaml").read_text())
    assert (record["env_steps"], record["timesteps"]) == (200, 400)


def test_a_record_of_sb3_timesteps_resumes_as_the_same_run(copy, caplog):
    """A run recorded before budgets counted env steps (timesteps and frequencies in SB3
    timesteps) resumes with the same settings in env steps: nothing is refused."""
    path = copy / "models" / "run.yaml"
    record = yaml.safe_load(path.read_text())
    old = {key: value for key, value in record.items() if key != "env_steps"}
    old.update(timesteps=ENV_STEPS * PER_STEP, checkpoint_freq=40 * PER_STEP, eval_freq=0)
    path.write_text(yaml.safe_dump(old, sort_keys=False))
    resumed = resume(copy, caplog)
    assert resumed.steps == 196
    assert "differ" not in caplog.text and "changed settings" not in caplog.text
    assert TrainingRun.from_dict(old, out=copy / "models" / "run") == make_run(copy)


def test_cli_resume_with_another_scenario_is_a_usage_error(copy, capsys):
    hyperparams = copy / "fast.yaml"
    hyperparams.write_text(yaml.safe_dump(FAST))
    args = [
        "train", "--algo", "ddpg", "--env-steps", str(ENV_STEPS), "--n-envs", "2",
        "--hyperparams", str(hyperparams), "--out", str(copy / "models" / "run"),
        "--eval-freq", "0", "--checkpoint-freq", "40", "--eval-episodes", "3", "--resume",
        "--set", "num_uavs=3", "--set", "num_sensors=3", "--set", "episode_length=5",
        "--set", "wind_std_mps=0", "--no-progress",
    ]  # fmt: skip
    with pytest.raises(SystemExit) as exit_info:
        cli.main(args)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "scenario.num_uavs: recorded 2, given 3" in err
    assert "Traceback" not in err


def test_resume_without_checkpoint_says_so_and_never_overwrites_a_finished_model(tmp_path, caplog):
    caplog.set_level(logging.INFO, logger="sb3_uav.training")
    handler = signal.getsignal(signal.SIGTERM)
    run = make_run(tmp_path, env_steps=20, checkpoint_freq=None)
    train(run, resume=True, progress_bar=False)
    assert "no checkpoint of run" in caplog.text and "training from scratch" in caplog.text
    # train's SIGTERM handler is gone again.
    assert signal.getsignal(signal.SIGTERM) is handler
    finished = run.model_path.read_bytes()
    with pytest.raises(RunSetupError, match="is a finished run of 20 env steps") as error:
        train(make_run(tmp_path, env_steps=40, checkpoint_freq=None), resume=True)
    assert "overwrite" in str(error.value)
    caplog.clear()
    model = train(run, resume=True, progress_bar=False)
    assert model.num_timesteps == 40
    assert "nothing to resume, it is left as it is" in caplog.text
    assert run.model_path.read_bytes() == finished


def test_a_resumed_run_goes_on_drawing_the_layouts_of_the_uninterrupted_one(interrupted, tmp_path):
    uninterrupted = RecordLayouts()
    train(make_run(tmp_path / "whole"), progress_bar=False, extra_callbacks=[uninterrupted])
    # 13 layouts: the first, then one per finished episode.
    assert len(uninterrupted.layouts) == 13
    copy = tmp_path / "copy"
    shutil.copytree(interrupted, copy)
    after = RecordLayouts()
    train(make_run(copy), resume=True, progress_bar=False, extra_callbacks=[after])
    # The checkpoint at 196 timesteps was written after the interrupted step had drawn the
    # 11th layout (index 10): the resumed run goes on with the 12th, then the 13th...
    for index, layout in enumerate(after.layouts[:2]):
        np.testing.assert_array_equal(layout, uninterrupted.layouts[11 + index])
    # ...and replays none of the layouts the run started with.
    for layout in after.layouts:
        for earlier in uninterrupted.layouts[:11]:
            assert not np.array_equal(layout, earlier)


WORKER = "import sys; from sb3_uav.cli.commands import main; sys.exit(main(sys.argv[1:]))"


def test_sigterm_writes_a_checkpoint_then_exits(tmp_path):
    hyperparams = tmp_path / "fast.yaml"
    hyperparams.write_text(yaml.safe_dump(FAST))
    out = tmp_path / "models" / "run"
    # No periodic checkpoint ever falls due: only the interrupt can write one.
    args = [
        "train", "--algo", "ddpg", "--env-steps", "50000000", "--n-envs", "1",
        "--hyperparams", str(hyperparams), "--out", str(out), "--eval-freq", "0",
        "--checkpoint-freq", "50000000", "--no-progress",
        "--set", "num_uavs=2", "--set", "num_sensors=3", "--set", "episode_length=5",
    ]  # fmt: skip
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    process = subprocess.Popen(
        [sys.executable, "-c", WORKER, *args],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        deadline = time.monotonic() + 120
        # NAME.yaml is written just before learning starts.
        while not (tmp_path / "models" / "run.yaml").exists():
            assert process.poll() is None, process.communicate()[0]
            assert time.monotonic() < deadline, "training never started"
            time.sleep(0.1)
        time.sleep(1.0)
        process.send_signal(signal.SIGTERM)
        output, _ = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == 128 + signal.SIGTERM, output
    assert "interrupted (SIGTERM): checkpoint" in output
    (steps, _), *_ = list_checkpoints(out.parent / "run_checkpoints", "run", PER_STEP)
    assert steps > 0
    files = checkpoint_files(out.parent / "run_checkpoints", "run", steps, PER_STEP)
    assert files.replay_buffer.exists() and files.env_rng.exists()
    assert not (out.parent / "run.zip").exists()


def test_a_replay_buffer_that_is_not_the_checkpoints_own_is_refused_before_loading(copy):
    from sb3_uav.training.checkpoints import checkpoint_files as files_at

    steps = steps_of(copy)[-1]
    files = files_at(copy / "models" / "run_checkpoints", "run", steps, PER_STEP)
    assert "replay_buffer_sha256" in json.loads(files.progress.read_text())
    files.replay_buffer.write_bytes(files.replay_buffer.read_bytes() + b"tampered")
    for other in steps_of(copy)[:-1]:
        # Every buffer but the tampered one removed: nothing else to fall back to.
        for path in files_at(copy / "models" / "run_checkpoints", "run", other, PER_STEP):
            path.unlink()
    with pytest.raises(RunSetupError, match="its SHA-256 differs"):
        train(make_run(copy), resume=True, progress_bar=False)


@pytest.mark.parametrize("keep", [1, 3])
def test_pruning_keeps_the_newest_keep_checkpoints(tmp_path, keep):
    """``keep`` is used, not only its default of 2: after four checkpoints the newest
    ``keep`` are on disk and the older ones are gone with every file."""
    from sb3_uav.learners.factory import make_model
    from sb3_uav.training.checkpoints import SafeCheckpointCallback

    model = make_model("ddpg", config=SMALL, n_envs=1, seed=0, **FAST)
    callback = SafeCheckpointCallback(
        1, tmp_path, name_prefix="run", keep=keep, timesteps_per_env_step=PER_STEP
    )
    callback.init_callback(model)
    saved = [2, 4, 6, 8]
    for steps in saved:
        model.num_timesteps = steps
        callback.save()
    kept = [steps for steps, _ in list_checkpoints(tmp_path, "run", PER_STEP)]
    assert kept == saved[-keep:]
    for steps in saved[:-keep]:
        files = checkpoint_files(tmp_path, "run", steps, PER_STEP)
        assert not any(path.exists() for path in files)


EVALUATED = {"eval_freq": 20, "eval_episodes": 2}
"""Held-out evaluations every 20 env steps (10 vector steps of 2 copies) on 2 layouts."""


def shifted_evaluations(monkeypatch, shift: float) -> None:
    """Every held-out evaluation of the training callback returns ``shift`` more: a resumed
    part made worse (or better) than the part before, whatever the learner learns."""
    import dataclasses

    from sb3_uav.training import callbacks

    real = callbacks.evaluate_on_heldout

    def evaluate(*args, **kwargs):
        result = real(*args, **kwargs)
        return dataclasses.replace(result, episode_return=result.episode_return + shift)

    monkeypatch.setattr(callbacks, "evaluate_on_heldout", evaluate)


@pytest.fixture(scope="module")
def evaluated(tmp_path_factory):
    """A run with held-out evaluations, interrupted (Ctrl-C) at 200 timesteps (100 env steps:
    5 evaluations, checkpoints at 80 and 98 env steps)."""
    folder = tmp_path_factory.mktemp("evaluated")
    lines: list[str] = []
    from sb3_uav.training.callbacks import EvaluationPrinter

    with pytest.raises(KeyboardInterrupt):
        train(
            make_run(folder, **EVALUATED),
            progress_bar=False,
            extra_callbacks=[InterruptAt(200)],
            on_eval=EvaluationPrinter(PER_STEP, print_fn=lines.append),
        )
    return folder, lines


def best_files(folder):
    return folder / "models" / "run_best.zip", folder / "models" / "run_best.json"


def resume_evaluated(folder, monkeypatch, shift, **changes):
    from sb3_uav.training.callbacks import EvaluationPrinter

    shifted_evaluations(monkeypatch, shift)
    lines: list[str] = []
    train(
        make_run(folder, **{**EVALUATED, **changes}),
        resume=True,
        progress_bar=False,
        on_eval=EvaluationPrinter(PER_STEP, print_fn=lines.append),
    )
    return lines


@pytest.mark.parametrize("fallback", [False, True], ids=["newest", "older-checkpoint"])
def test_a_resume_whose_evaluations_are_worse_keeps_the_best_model_and_its_score(
    evaluated, tmp_path, monkeypatch, fallback
):
    """Issue 30.1: the resumed part evaluates 1,000 lower than anything before, so none of its
    evaluations may replace NAME_best.zip, and every line shows the earlier best. Also when the
    newest checkpoint does not load and the run falls back to the older one."""
    original, before = evaluated
    folder = tmp_path / "copy"
    shutil.copytree(original, folder)
    best_zip, best_json = best_files(folder)
    record = json.loads(best_json.read_text())
    run_id = yaml.safe_load((folder / "models" / "run.yaml").read_text())["run_id"]
    assert record["run_id"] == run_id and record["env_steps"] % 20 == 0
    assert (record["eval_seed"], record["eval_episodes"]) == (1, 2)  # the validation layouts
    assert f"(best {record['episode_return']:.1f}; 2 layouts)" in before[-1]
    zip_bytes = best_zip.read_bytes()
    if fallback:
        files_of(folder, steps_of(folder)[-1]).model.write_bytes(b"truncated")
    after = resume_evaluated(folder, monkeypatch, -1_000.0)
    assert after, "the resumed part evaluated nothing"
    for line in after:
        assert f"(best {record['episode_return']:.1f}; 2 layouts)" in line
    assert best_zip.read_bytes() == zip_bytes
    assert json.loads(best_json.read_text()) == record
    assert (folder / "models" / "run.zip").exists()


def test_a_resume_whose_evaluation_is_better_replaces_the_best_model(
    evaluated, tmp_path, monkeypatch
):
    original, _ = evaluated
    folder = tmp_path / "copy"
    shutil.copytree(original, folder)
    best_zip, best_json = best_files(folder)
    earlier = json.loads(best_json.read_text())
    zip_bytes = best_zip.read_bytes()
    after = resume_evaluated(folder, monkeypatch, 1_000.0)
    record = json.loads(best_json.read_text())
    assert record["episode_return"] > earlier["episode_return"] + 500
    assert record["env_steps"] > 100 and record["run_id"] == earlier["run_id"]
    assert best_zip.read_bytes() != zip_bytes
    assert f"(best {record['episode_return']:.1f}; 2 layouts)" in after[-1]


@pytest.mark.parametrize("case", ["no-record", "other-eval-seed"])
def test_a_best_model_without_a_record_of_these_evaluations_is_scored_again(
    evaluated, tmp_path, monkeypatch, caplog, case
):
    """A best model of an older sb3-uav (no NAME_best.json), or one scored on other layouts
    (a resume changing --eval-seed), is scored on the resumed run's evaluations first."""
    from sb3_uav.evaluation import evaluate_on_heldout
    from sb3_uav.learners.model_files import load_sb3_model

    original, _ = evaluated
    folder = tmp_path / "copy"
    shutil.copytree(original, folder)
    best_zip, best_json = best_files(folder)
    zip_bytes = best_zip.read_bytes()
    changes = {"eval_seed": 3} if case == "other-eval-seed" else {}
    if case == "no-record":
        best_json.unlink()
    run = make_run(folder, **{**EVALUATED, **changes})
    model = load_sb3_model(best_zip, run.learner, run.to_dict())
    expected = evaluate_on_heldout(model, SMALL, n_episodes=2, seed=run.eval_seed)
    score = float(expected.summary()["episode_return"]["mean"])
    caplog.set_level(logging.INFO, logger="sb3_uav.training")
    after = resume_evaluated(folder, monkeypatch, -1_000.0, **changes)
    assert "scored again on evaluation seed" in caplog.text
    assert best_zip.read_bytes() == zip_bytes
    record = json.loads(best_json.read_text())
    assert record["episode_return"] == score and record["eval_seed"] == run.eval_seed
    assert f"(best {score:.1f}; 2 layouts)" in after[-1]


def test_a_best_record_of_another_run_is_not_restored(evaluated, tmp_path, monkeypatch, caplog):
    original, _ = evaluated
    folder = tmp_path / "copy"
    shutil.copytree(original, folder)
    _, best_json = best_files(folder)
    record = json.loads(best_json.read_text())
    best_json.write_text(json.dumps({**record, "run_id": "0123456789ab"}))
    caplog.set_level(logging.INFO, logger="sb3_uav.training")
    resume_evaluated(folder, monkeypatch, -1_000.0)
    assert "belongs to run 0123456789ab" in caplog.text
    # The first evaluation of the resumed part replaced the other run's model.
    assert json.loads(best_json.read_text())["run_id"] == record["run_id"]
    assert json.loads(best_json.read_text())["env_steps"] > 100


def test_overwrite_removes_the_best_record_with_the_other_outputs(evaluated, tmp_path):
    original, _ = evaluated
    folder = tmp_path / "copy"
    shutil.copytree(original, folder)
    best_zip, best_json = best_files(folder)
    best_zip.unlink()
    with pytest.raises(RunSetupError, match=r"run_best\.json"):
        train(make_run(folder, env_steps=10, checkpoint_freq=None), progress_bar=False)
    train(make_run(folder, env_steps=10, checkpoint_freq=None), progress_bar=False, overwrite=True)
    assert not best_json.exists() and not best_zip.exists()


def test_cli_resume_reads_every_setting_from_the_record(copy, capsys, caplog):
    """Issue 30.3: `train --out M --resume` continues with the settings of M.yaml (learner,
    env copies, hyperparameters, scenario): the flags left out are not "given"."""
    out = copy / "models" / "run"
    code = cli.main(["train", "--out", str(out), "--resume", "--no-progress", "--quiet"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "changed settings" not in caplog.text
    assert f"trained ddpg for {ENV_STEPS} env steps" in captured.out
    # A larger budget: only --env-steps is given, and recorded.
    code = cli.main(
        ["train", "--out", str(out), "--resume", "--env-steps", "140", "--no-progress", "--quiet"]
    )
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "env_steps: recorded 120, given 140" in caplog.text
    assert "trained ddpg for 140 env steps" in captured.out
    record = yaml.safe_load((copy / "models" / "run.yaml").read_text())
    assert (record["env_steps"], record["n_envs"], record["hyperparams"]["batch_size"]) == (
        140,
        2,
        FAST["batch_size"],
    )
    assert record["scenario"]["num_uavs"] == SMALL.num_uavs


def test_cli_resume_compares_only_the_flags_given_and_names_no_removed_flag(copy, capsys):
    out = copy / "models" / "run"
    recorded = (copy / "models" / "run.yaml").read_text()
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["train", "--out", str(out), "--resume", "--n-envs", "1", "--seed", "0"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    listed = [line.strip() for line in err.splitlines() if line.startswith("  ") and ":" in line]
    # --seed 0 is the recorded seed: given, and equal.
    assert listed == ["n_envs: recorded 2, given 1"]
    assert "--timesteps" not in err and "--env-steps" in err
    assert (copy / "models" / "run.yaml").read_text() == recorded


def test_cli_resume_to_an_out_without_a_run_is_refused(tmp_path, capsys):
    """Issue 30.4: a mistyped --out with --resume starts nothing: exit 2, saying how to start a
    new run."""
    out = tmp_path / "models" / "typo"
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["train", "--algo", "ddpg", "--out", str(out), "--resume", "--no-progress"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "holds no run to resume" in err and "drop --resume to start a new run" in err
    assert not out.parent.exists() or not any(out.parent.iterdir())


def test_cli_a_new_run_still_needs_its_learner(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["train", "--out", str(tmp_path / "run")])
    assert exit_info.value.code == 2
    assert "required: --algo" in capsys.readouterr().err


# One plan decides (issue 32.5) -----------------------------------------------------------------


def test_the_plan_says_fresh_continue_or_finished_and_why(copy, tmp_path):
    """One object decides from the run's files, read once: fresh, continue (from which
    checkpoint, falling back to which) or finished, with the reason."""
    from sb3_uav.training.resume import ResumePlan, RunState

    interrupted = copy
    assert ResumePlan.decide(make_run(tmp_path / "new")).kind == "fresh"
    with pytest.raises(RunSetupError, match="already holds a run"):
        ResumePlan.decide(make_run(interrupted))
    plan = ResumePlan.decide(make_run(interrupted), resume=True)
    assert plan.kind == "continue" and plan.start.timesteps == 196
    assert [point.timesteps for point in plan.fallbacks] == [160]
    assert plan.reason.startswith("resuming from") and "run_98_env_steps.zip" in plan.reason
    state = RunState.read(interrupted / "models" / "run")
    assert (
        state.holds_a_run()
        and state.run_id
        == yaml.safe_load((interrupted / "models" / "run.yaml").read_text())["run_id"]
    )
    assert [checkpoint.env_steps for checkpoint in state.checkpoints] == [80, 98]
    replaced = ResumePlan.decide(make_run(interrupted), overwrite=True, state=state)
    assert replaced.kind == "fresh" and set(replaced.remove) == set(state.outputs)
    train(make_run(interrupted), plan=plan, progress_bar=False)
    finished = ResumePlan.decide(make_run(interrupted), resume=True)
    assert finished.kind == "finished" and "nothing to resume" in finished.reason


def test_cli_resume_reads_the_record_and_each_manifest_once(copy, capsys, monkeypatch):
    """`train --out M --resume` reads M.yaml once (it read it three times: the flags, the
    settings check, the run id) and each checkpoint's manifest once (three times)."""
    from pathlib import Path

    reads: dict[str, int] = {}
    real_open = Path.open

    def counting_open(self, mode="r", *args, **kwargs):
        if "r" in mode and self.suffix in (".yaml", ".json"):
            reads[self.name] = reads.get(self.name, 0) + 1
        return real_open(self, mode, *args, **kwargs)

    monkeypatch.setattr(Path, "open", counting_open)
    out = copy / "models" / "run"
    assert cli.main(["train", "--out", str(out), "--resume", "--no-progress", "--quiet"]) == 0
    assert reads["run.yaml"] == 1
    assert reads["run_progress_98_env_steps.json"] == 1
    assert reads["run_progress_80_env_steps.json"] == 1


class RecordStart(BaseCallback):
    """Records the step count a run starts training from."""

    def __init__(self) -> None:
        super().__init__()
        self.steps: int | None = None

    def _on_training_start(self) -> None:
        self.steps = self.model.num_timesteps

    def _on_step(self) -> bool:
        return True


PPO_FAST = {"n_steps": 10, "n_epochs": 1}
"""IPPO rollouts of 10 vector steps (10 env steps of one copy), one epoch each."""


def test_extending_a_finished_ppo_run_continues_from_its_final_model(tmp_path, caplog):
    """Issue 30.20: a PPO run of 30 env steps checkpointed at 20 went on from that checkpoint
    when extended, training 10 env steps again without a word. Its final model is newer, and
    an on-policy learner's model is its whole state: it goes on from there, and says so."""
    caplog.set_level(logging.INFO, logger="sb3_uav.training")
    run = make_run(
        tmp_path, algo="ippo", hyperparams=PPO_FAST, n_envs=1, env_steps=30, checkpoint_freq=20
    )
    train(run, progress_bar=False)
    assert steps_of(tmp_path) == [40]  # 20 env steps; the final model is at 30
    start = RecordStart()
    model = train(
        run.replace(env_steps=50), resume=True, progress_bar=False, extra_callbacks=[start]
    )
    assert start.steps == 60 and model.num_timesteps == 100
    assert "continuing from run.zip (30 env steps), newer than every checkpoint" in caplog.text


def test_extending_a_finished_off_policy_run_says_which_checkpoint_it_uses_and_why(
    tmp_path, caplog
):
    """An off-policy run goes on from its newest checkpoint, which holds its replay buffer,
    not from its newer final model: one line says so, and which steps are trained again."""
    run = make_run(tmp_path, env_steps=120, checkpoint_freq=50)
    train(run, progress_bar=False)
    assert steps_of(tmp_path) == [100, 200]  # 50 and 100 env steps; the final model is at 120
    resumed = resume(tmp_path, caplog, env_steps=140)
    assert resumed.steps == 200
    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert any(
        "resuming from checkpoint run_100_env_steps.zip (100 env steps), not from run.zip (120 "
        "env steps)"
        in line
        and "the 20 env steps between are trained again" in line
        for line in warnings
    )


def test_a_resumed_or_loaded_model_is_of_the_class_a_fresh_one_is(copy):
    """Issue 31: fresh DDPG/TD3 models train with the fast update class; resumed ones (and
    those load_model reads) loaded with SB3's stock class, the slower path."""
    from sb3_uav.learners.factory import make_model
    from sb3_uav.learners.model_files import load_model

    fresh = make_model("ddpg", config=SMALL, n_envs=2, seed=0, **FAST)
    resumed = train(make_run(copy), resume=True, progress_bar=False)
    assert type(resumed) is type(fresh)
    loaded, _, _ = load_model(copy / "models" / "run.zip")
    assert type(loaded) is type(fresh)
    # A finished run resumed is its final model, loaded: the same class.
    assert type(train(make_run(copy), resume=True, progress_bar=False)) is type(fresh)
