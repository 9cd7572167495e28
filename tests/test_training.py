"""Training runs: outputs, TensorBoard tags, checkpoints and resume, the train CLI."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
import torch as th
import yaml
from sb3_uav.envs import UAVAoIConfig

from sb3_uav.cli import commands as cli
from sb3_uav.learners.factory import sb3_kwargs
from sb3_uav.learners.model_files import load_model, load_run_config
from sb3_uav.learners.registry import default_hyperparams
from sb3_uav.training.checkpoints import latest_checkpoint
from sb3_uav.training.run import RunSetupError, TrainingRun
from sb3_uav.training.trainer import train

SMALL = UAVAoIConfig(num_uavs=2, num_sensors=3, episode_length=5)
FAST = {"learning_starts": 40, "batch_size": 32, "buffer_size": 5_000, "gradient_steps": 1}


def small_run(tmp_path, algo="ddpg", **changes) -> TrainingRun:
    values = {
        "algo": algo,
        "config": SMALL,
        "env_steps": 100,
        "n_envs": 2,
        "hyperparams": FAST,
        "out": tmp_path / "models" / "run",
        "tensorboard_log": str(tmp_path / "runs"),
        "checkpoint_freq": 40,
        "eval_freq": 40,
        "eval_episodes": 3,
    }
    values.update(changes)
    return TrainingRun(**values)


def interrupt_at(steps: int):
    """A callback raising KeyboardInterrupt once the model reaches ``steps`` timesteps (a
    user's Ctrl-C)."""
    from stable_baselines3.common.callbacks import BaseCallback

    class InterruptAt(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps >= steps:
                raise KeyboardInterrupt
            return True

    return InterruptAt()


# Each training test runs on the budget it was written for (slow) and, in the default suite,
# on a smoke budget: the same code path and assertions, a few dozen env steps.
SMOKE = {"env_steps": 32, "checkpoint_freq": 16, "eval_freq": 16, "eval_episodes": 1}


@pytest.mark.parametrize(
    "budget", [pytest.param({}, marks=pytest.mark.slow, id="full"), pytest.param(SMOKE, id="smoke")]
)
@pytest.mark.parametrize("algo", ["cadtc", "ddpg"])
def test_train_writes_model_config_checkpoints_and_tensorboard(tmp_path, algo, budget, scalar_tags):
    run = small_run(tmp_path, algo, **budget)
    model = train(run, progress_bar=False)
    assert model.num_timesteps == run.timesteps
    assert run.model_path.exists()
    written = yaml.safe_load(run.config_path.read_text())
    assert written["algo"] == algo
    assert UAVAoIConfig.from_dict(written["scenario"]) == SMALL
    assert written["hyperparams"]["batch_size"] == 32
    assert latest_checkpoint(run.checkpoint_dir, run.name, SMALL.num_uavs) is not None
    tags = scalar_tags(tmp_path / "runs")
    for key in ("mean_aoi", "mean_energy", "collisions", "served"):
        assert f"uav/{key}" in tags
        assert f"eval/{key}" in tags


@pytest.mark.parametrize(
    ("env_steps", "interrupt", "checkpoint_freq"),
    [
        pytest.param(120, 120, 40, marks=pytest.mark.slow, id="full"),
        pytest.param(32, 40, 8, id="smoke"),
    ],
)
def test_interrupted_run_resumes_without_losing_anything(
    tmp_path, env_steps, interrupt, checkpoint_freq
):
    from stable_baselines3.common.callbacks import BaseCallback

    run = small_run(tmp_path, env_steps=env_steps, checkpoint_freq=checkpoint_freq)
    timesteps = env_steps * SMALL.num_uavs
    assert run.timesteps == timesteps
    with pytest.raises(KeyboardInterrupt):
        train(run, progress_bar=False, extra_callbacks=[interrupt_at(interrupt)])
    model_path, buffer_path = latest_checkpoint(run.checkpoint_dir, run.name, SMALL.num_uavs)
    # SB3 calls callbacks before storing a step, so the interrupted step (one step of the
    # 2 x 2 slots) is not in the checkpoint, neither in its buffer nor in its step count.
    stored = interrupt - 4
    # Named in env steps: one per UAV slot of a copy.
    assert model_path.name == f"run_{stored // SMALL.num_uavs}_env_steps.zip"
    assert buffer_path is not None

    resumed_from = {}

    class RecordStart(BaseCallback):
        def _on_training_start(self) -> None:
            resumed_from["steps"] = self.model.num_timesteps
            resumed_from["buffer"] = self.model.replay_buffer.size() * self.model.n_envs

        def _on_step(self) -> bool:
            return True

    model = train(run, resume=True, progress_bar=False, extra_callbacks=[RecordStart()])
    assert resumed_from == {"steps": stored, "buffer": stored}
    assert model.num_timesteps == timesteps
    assert model.replay_buffer.size() * model.n_envs == timesteps


@pytest.mark.parametrize(
    "env_steps",
    [pytest.param(100, marks=pytest.mark.slow, id="full"), pytest.param(32, id="smoke")],
)
def test_same_seed_same_parameters(tmp_path, env_steps):
    first = train(small_run(tmp_path / "a", env_steps=env_steps, eval_freq=0), progress_bar=False)
    second = train(small_run(tmp_path / "b", env_steps=env_steps, eval_freq=0), progress_bar=False)
    for a, b in zip(first.policy.parameters(), second.policy.parameters(), strict=True):
        np.testing.assert_array_equal(a.detach().numpy(), b.detach().numpy())


def test_default_hyperparams_are_the_authors():
    values = default_hyperparams("cadtc")
    assert values["batch_size"] == 1024 and values["buffer_size"] == 100_000
    assert values["learning_rate"] == pytest.approx(1e-3)
    assert values["policy_kwargs"]["net_arch"]["pi"] == [128, 128, 64]
    kwargs = sb3_kwargs(values)
    assert kwargs["action_noise"]().shape == (2,)
    with pytest.raises(ValueError, match="action_noise"):
        sb3_kwargs({"action_noise": {"type": "pink"}})


def test_out_is_a_stem_even_with_dots_in_the_name(tmp_path):
    run = TrainingRun("ddpg", out=tmp_path / "ddpg_lam0.5_seed1")
    assert run.model_path == tmp_path / "ddpg_lam0.5_seed1.zip"
    assert run.config_path == tmp_path / "ddpg_lam0.5_seed1.yaml"
    assert run.checkpoint_dir == tmp_path / "ddpg_lam0.5_seed1_checkpoints"
    assert TrainingRun("ddpg", out=tmp_path / "m.zip").model_path == tmp_path / "m.zip"
    run.config_path.write_text("algo: ddpg\nscenario: {}\n")
    assert load_run_config(run.model_path)["algo"] == "ddpg"


def test_bad_run_arguments_raise(tmp_path):
    with pytest.raises(ValueError, match="unknown learner"):
        small_run(tmp_path, algo="ppo")
    with pytest.raises(ValueError, match="training seed"):
        small_run(tmp_path, seed=10**7)


@pytest.mark.parametrize(
    ("env_steps", "episodes"),
    [pytest.param(60, 4, marks=pytest.mark.slow, id="full"), pytest.param(24, 1, id="smoke")],
)
def test_cli_train_then_evaluate_model(tmp_path, capsys, env_steps, episodes):
    hyperparams = tmp_path / "fast.yaml"
    hyperparams.write_text(yaml.safe_dump(FAST))
    out = tmp_path / "models" / "cli"
    args = [
        "train", "--algo", "cadtc-nosc", "--env-steps", str(env_steps), "--n-envs", "1",
        "--hyperparams", str(hyperparams), "--out", str(out), "--eval-freq", "0",
        "--set", "num_uavs=2", "--set", "num_sensors=3", "--set", "episode_length=5",
        "--no-progress",
    ]  # fmt: skip
    assert cli.main(args) == 0
    # The budget counts env steps: N = 2 SB3 timesteps each for a per-agent learner.
    assert f"for {env_steps} env steps ({2 * env_steps} SB3 timesteps)" in capsys.readouterr().out
    model, learner, config = load_model(out.with_suffix(".zip"))
    assert learner.name == "cadtc-nosc" and config.num_uavs == 2
    assert model.num_timesteps == 2 * env_steps
    assert cli.main(["evaluate", "--model", str(out.with_suffix(".zip")), "--episodes",
                     str(episodes), "--json", "--no-progress"]) == 0  # fmt: skip
    result = json.loads(capsys.readouterr().out)
    assert result["algo"] == "cadtc-nosc"
    assert result["n_episodes"] == episodes
    assert result["config"]["num_uavs"] == 2


def test_cli_train_rejects_bad_hyperparams_file(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("- not\n- a mapping\n")
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["train", "--algo", "ddpg", "--hyperparams", str(bad), "--out",
                  str(tmp_path / "m")])  # fmt: skip
    assert exit_info.value.code == 2
    assert "must hold a mapping" in capsys.readouterr().err


def test_an_unwritable_out_is_refused_before_anything_is_built(tmp_path, capsys):
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("")
    run = small_run(tmp_path, out=blocker / "models" / "run")
    with pytest.raises(RunSetupError, match="not-a-folder is a file, not a folder"):
        train(run, progress_bar=False)
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["train", "--algo", "ddpg", "--out", str(blocker / "run"), "--no-progress"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "cannot write the run's outputs" in err and "Traceback" not in err


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes to read-only folders")
def test_a_read_only_out_is_refused(tmp_path):
    folder = tmp_path / "read-only"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        with pytest.raises(RunSetupError, match="cannot be written: Permission denied"):
            train(small_run(tmp_path, out=folder / "run"), progress_bar=False)
    finally:
        folder.chmod(0o700)


def test_evaluate_a_missing_model_says_the_zip_is_missing(tmp_path, capsys):
    missing = tmp_path / "missing.zip"
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["evaluate", "--model", str(missing), "--no-progress"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert f"{missing} not found: there is no model file there" in err
    assert "missing.yaml" not in err


def test_bad_hyperparams_are_refused_before_anything_is_built(tmp_path, capsys):
    with pytest.raises(ValueError, match=r"'learning_rat'.*did you mean 'learning_rate'"):
        small_run(tmp_path, hyperparams={**FAST, "learning_rat": 1e-3})
    with pytest.raises(ValueError, match="'seed' is given by sb3-uav itself"):
        small_run(tmp_path, hyperparams={"seed": 3})
    # The fixed hyperparameters of a tuning study are checked before its first trial.
    from sb3_uav.tuning.objective import TuningSetup

    with pytest.raises(ValueError, match="'batch_sise'"):
        TuningSetup("ddpg", config=SMALL, hyperparams={"batch_sise": 64})
    bad = tmp_path / "typo.yaml"
    bad.write_text("gama: 0.9\n")
    out = tmp_path / "models" / "m"
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["train", "--algo", "ddpg", "--hyperparams", str(bad), "--out", str(out)])
    assert exit_info.value.code == 2
    assert "'gama'" in capsys.readouterr().err
    assert not out.parent.exists()


# One writer, one run per output ------------------------------------------------------------


def test_a_fresh_run_never_replaces_another_run_unless_told(tmp_path):
    first = small_run(tmp_path, seed=1)
    train(first, progress_bar=False)
    record = yaml.safe_load(first.config_path.read_text())
    second = small_run(tmp_path, seed=2)
    with pytest.raises(RunSetupError, match=r"already holds a run .*--overwrite"):
        train(second, progress_bar=False)
    # Refused before anything was written: the first run is as it was.
    assert yaml.safe_load(first.config_path.read_text()) == record
    stale = first.out.parent / f"{first.name}_best.zip"
    stale.write_bytes(b"an earlier run's best model")
    train(second, progress_bar=False, overwrite=True)
    replaced = yaml.safe_load(second.config_path.read_text())
    assert replaced["seed"] == 2 and replaced["run_id"] != record["run_id"]
    # Nothing of the first run is left beside the second (its best model is the second's own).
    assert stale.read_bytes() != b"an earlier run's best model"
    with pytest.raises(RunSetupError, match="not both"):
        train(second, resume=True, overwrite=True)


def test_a_resume_uses_only_its_own_runs_checkpoints(tmp_path, caplog):
    first = small_run(tmp_path, seed=1, checkpoint_freq=20)
    train(first, progress_bar=False)
    leftovers = sorted(first.checkpoint_dir.iterdir())
    saved = {path.name: path.read_bytes() for path in leftovers}
    second = small_run(tmp_path, seed=1, checkpoint_freq=20, env_steps=first.env_steps * 2)
    with pytest.raises(KeyboardInterrupt):
        train(second, progress_bar=False, overwrite=True, extra_callbacks=[interrupt_at(20)])
    # Put the first run's checkpoints back beside the second's record: a resume skips them.
    for name, data in saved.items():
        (second.checkpoint_dir / name).write_bytes(data)
    first_id = json.loads(saved["run_progress_100_env_steps.json"])["run_id"]
    train(second, resume=True, progress_bar=False)
    assert f"run_100_env_steps.zip: it belongs to run {first_id}, not to this run" in caplog.text
    assert "resuming from" in caplog.text and "run_8_env_steps.zip" in caplog.text


def test_a_second_writer_to_one_output_is_refused_with_the_first_ones_pid(tmp_path):
    from sb3_uav.files import OutputLock

    run = small_run(tmp_path)
    with OutputLock(run.out), pytest.raises(RunSetupError, match=rf"process {os.getpid()}"):
        train(run, progress_bar=False)
    # Released: the run trains, and its lock file is gone after.
    train(run, progress_bar=False)
    assert not (run.out.parent / f"{run.name}.lock").exists()


def test_a_failed_final_write_keeps_the_previous_file_and_leaves_no_temporary(tmp_path):
    from sb3_uav.files import ResultWriteError, write_with

    target = tmp_path / "NAME.zip"
    target.write_bytes(b"the previous version")

    def full_disk(path):
        path.write_bytes(b"half")
        raise OSError(28, "No space left on device")

    with pytest.raises(ResultWriteError, match=r"NAME\.zip: No space left on device; its previous"):
        write_with(target, full_disk)
    assert target.read_bytes() == b"the previous version"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["NAME.zip"]


# No non-finite model is ever saved -------------------------------------------------------


def test_a_diverged_imitation_fit_stops_at_once_and_writes_no_model(tmp_path):
    from sb3_uav.imitation import ImitationDiverged

    imitation = {"teacher": "greedy", "learning_rate": 1e30, "episodes": 2, "batch_size": 16}
    run = small_run(tmp_path, hyperparams={**FAST, "imitation": imitation})
    with pytest.raises(ImitationDiverged, match=r"imitation\.learning_rate = 1e\+30: lower it"):
        train(run, progress_bar=False)
    assert not run.model_path.exists()


def test_diverged_td_training_stops_with_the_setting_and_writes_no_model(tmp_path, capsys):
    run = small_run(tmp_path, hyperparams={**FAST, "learning_rate": 1e30}, checkpoint_freq=None)
    from sb3_uav.training.callbacks import TrainingDiverged

    with pytest.raises(TrainingDiverged, match="learning_rate = 1e"):
        train(run, progress_bar=False)
    assert not run.model_path.exists()
    assert not (run.out.parent / f"{run.name}_best.zip").exists()
    hyperparams = tmp_path / "diverging.yaml"
    hyperparams.write_text(yaml.safe_dump({**FAST, "learning_rate": 1e30}))
    argv = [
        "train", "--algo", "ddpg", "--env-steps", "100", "--n-envs", "2", "--eval-freq", "0",
        "--hyperparams", str(hyperparams), "--out", str(tmp_path / "cli" / "run"),
        "--no-progress", "--set", "num_uavs=2", "--set", "num_sensors=3",
        "--set", "episode_length=5",
    ]  # fmt: skip
    assert cli.main(argv) == 1
    error = capsys.readouterr().err
    assert error.startswith("sb3-uav train: error: train/") and "Traceback" not in error
    assert not (tmp_path / "cli" / "run.zip").exists()


def test_a_resumed_warm_started_run_keeps_the_cloning_term():
    """The TD3+BC objective is code, not saved state: a resume must set it again (a mutation
    that drops it would train the resumed part as plain DDPG and pass every end-state test)."""
    import tempfile

    imitation = {
        "teacher": "auction-local", "bc_alpha": 2.5, "episodes": 2, "gradient_steps": 20,
        "batch_size": 16,
    }  # fmt: skip
    with tempfile.TemporaryDirectory() as folder:
        run = small_run(
            Path(folder), hyperparams={**FAST, "imitation": imitation}, checkpoint_freq=20
        )
        with pytest.raises(KeyboardInterrupt):
            train(run, progress_bar=False, extra_callbacks=[interrupt_at(60)])
        resumed = train(run, resume=True, progress_bar=False)
        critic = resumed.critic
        assert critic.q1_forward is not critic.td_q1_forward
        observations = th.zeros((4, *resumed.observation_space.shape))
        actions = th.zeros((4, 2))
        resumed.num_timesteps = 10**9  # past any critic warm-up
        assert not th.allclose(
            critic.q1_forward(observations, actions + 1.0)
            - critic.td_q1_forward(observations, actions + 1.0),
            th.zeros(4, 1),
        )


def test_a_run_is_frozen_and_its_record_reads_back_to_the_same_run(tmp_path):
    import dataclasses

    from sb3_uav.envs.uav_aoi.message_channel import MessageChannel

    run = small_run(
        tmp_path,
        algo="cadtc",
        seed=3,
        eval_seed=1,
        message_channel=MessageChannel(loss=0.25),
        hyperparams={**FAST, "action_noise": {"type": "normal", "sigma": 0.2}},
    )
    with pytest.raises(dataclasses.FrozenInstanceError):
        run.env_steps = 5  # type: ignore[misc]
    record = yaml.safe_load(yaml.safe_dump(run.to_dict(), sort_keys=False))
    again = TrainingRun.from_dict(record, out=run.out)
    assert again == run and again.to_dict() == run.to_dict()
    # Another value of any recorded setting is another run.
    assert TrainingRun.from_dict({**record, "seed": 4}, out=run.out) != run
    assert run.replace(env_steps=7).timesteps == 7 * SMALL.num_uavs
    with pytest.raises(ValueError, match="unknown key"):
        TrainingRun.from_dict({**record, "timestep": 5})
    with pytest.raises(ValueError, match="env_steps must be an integer >= 1"):
        run.replace(env_steps=np.float64(3.0))


def test_the_noise_and_imitation_sections_are_parsed_once_per_run(tmp_path, monkeypatch):
    from sb3_uav.imitation import ImitationSpec
    from sb3_uav.noise import ActionNoiseSpec, ScheduledActionNoise

    calls = {"noise": 0, "imitation": 0}
    noise_parse = ActionNoiseSpec.from_mapping.__func__
    imitation_parse = ImitationSpec.from_mapping.__func__

    def count_noise(cls, values):
        calls["noise"] += 1
        return noise_parse(cls, values)

    def count_imitation(cls, values):
        calls["imitation"] += 1
        return imitation_parse(cls, values)

    monkeypatch.setattr(ActionNoiseSpec, "from_mapping", classmethod(count_noise))
    monkeypatch.setattr(ImitationSpec, "from_mapping", classmethod(count_imitation))
    imitation = {"teacher": "greedy", "episodes": 2, "gradient_steps": 2, "batch_size": 8}
    noise = {"type": "normal", "sigma": 0.2, "decay_episodes": 4, "final_scale": 0.5}
    run = small_run(
        tmp_path,
        hyperparams={**FAST, "imitation": imitation, "action_noise": noise},
        env_steps=20,
        eval_freq=0,
        checkpoint_freq=None,
    )
    assert run.action_noise == ActionNoiseSpec(**noise)
    parsed = dict(calls)
    model = train(run, progress_bar=False)
    # The model build took the run's specs: no section was parsed again below the run.
    assert calls == parsed == {"noise": 1, "imitation": 1}
    schedule = model.action_noise.noises[0]
    assert isinstance(schedule, ScheduledActionNoise)
    # 4 joint episodes of 5 steps over 2 copies: 10 vector steps, down to a scale of 0.5.
    assert (schedule.decay_steps, schedule.final_scale) == (10, 0.5)


def test_specs_given_from_python_are_recorded_as_their_data(tmp_path):
    from sb3_uav.imitation import ImitationSpec
    from sb3_uav.noise import ActionNoiseSpec

    spec = ActionNoiseSpec("ornstein_uhlenbeck", sigma=0.05)
    imitation = ImitationSpec(teacher="greedy", episodes=2, batch_size=8)
    run = small_run(tmp_path, hyperparams={**FAST, "action_noise": spec, "imitation": imitation})
    record = run.to_dict()["hyperparams"]
    assert record["action_noise"] == {"type": "ornstein_uhlenbeck", "sigma": 0.05}
    assert record["imitation"] == imitation.to_dict()
    assert (run.action_noise, run.imitation) == (spec, imitation)
    assert yaml.safe_load(yaml.safe_dump(run.to_dict())) == run.to_dict()


@pytest.mark.parametrize(
    ("section", "message"),
    [
        ({"type": "uniform"}, "type in"),
        ({"type": "normal", "sigma": -0.1}, r"'action_noise.sigma' must be a finite number"),
        ({"type": "normal", "decay_episodes": 0}, r"decay_episodes' must be a finite number in \("),
        ({"type": "normal", "final_scale": float("nan")}, "final_scale"),
        ({"type": "normal", "sigma": True}, "sigma"),
        ({"type": "normal", "sigmas": 0.1}, "did you mean 'sigma'"),
    ],
)
def test_a_bad_noise_section_is_refused_by_the_run_naming_the_field(tmp_path, section, message):
    with pytest.raises(ValueError, match=message):
        small_run(tmp_path, hyperparams={**FAST, "action_noise": section})


def test_the_run_record_holds_exactly_its_settings(tmp_path):
    """Keys added to or removed from the record show here: a resume compares every one."""
    run = small_run(tmp_path)
    train(run, progress_bar=False)
    record = yaml.safe_load(run.config_path.read_text())
    assert set(record) == {
        "algo", "seed", "env_steps", "timesteps", "n_envs", "device", "checkpoint_freq",
        "eval_freq", "eval_episodes", "eval_seed", "tensorboard_log", "hyperparams", "scenario",
        "run_id",
    }  # fmt: skip
    # eval_seed is recorded whatever its value, 0 included.
    assert small_run(tmp_path, eval_seed=0).to_dict()["eval_seed"] == 0


def test_models_are_chosen_on_the_validation_layouts_by_default(tmp_path, capsys):
    """Issue 30.2: with no --eval-seed, NAME_best.zip is chosen on evaluation seed 1 (the
    validation layouts), never on the test layouts of seed 0 that results are scored on;
    train, tune and the benchmark's curves alike."""
    from sb3_uav.cli import commands as cli
    from sb3_uav.cli_args import VALIDATION_EVAL_SEED

    assert VALIDATION_EVAL_SEED == 1
    run = small_run(tmp_path)
    assert run.eval_seed == VALIDATION_EVAL_SEED
    assert run.to_dict()["eval_seed"] == VALIDATION_EVAL_SEED
    from sb3_uav.cli.train import _run_of_args

    parser = cli.build_parser()
    args = parser.parse_args(["train", "--algo", "ddpg", "--out", str(tmp_path / "m")])
    assert _run_of_args(args, parser).eval_seed == VALIDATION_EVAL_SEED
    for command in ("train", "tune"):
        with pytest.raises(SystemExit):
            cli.main([command, "--help"])
        text = " ".join(capsys.readouterr().out.split())
        assert "default 1: the validation layouts" in text, command


def test_a_record_without_eval_seed_reads_as_seed_0_and_resumes_unchanged(tmp_path):
    """A run recorded before the validation default (no eval_seed key: it evaluated on seed 0)
    reads back as seed 0, and resuming it with seed 0 reports no changed setting."""
    from sb3_uav.training.checkpoints import resume_settings_note
    from sb3_uav.training.resume import RunState

    run = small_run(tmp_path, eval_seed=0)
    record = {key: value for key, value in run.to_dict().items() if key != "eval_seed"}
    assert TrainingRun.from_dict(record, out=run.out) == run
    run.config_path.parent.mkdir(parents=True)
    run.config_path.write_text(yaml.safe_dump(record, sort_keys=False))
    recorded = RunState.read(run.out).record
    note = resume_settings_note(run, recorded)
    assert note is None or "changed settings" not in note
    note = resume_settings_note(run.replace(eval_seed=1), recorded)
    assert note is not None and "eval_seed: recorded 0, given 1" in note


@pytest.mark.parametrize("algo", ["cadtc", "ddpg", "ippo", "mappo"])
def test_the_shipped_tuned_hyperparameters_are_a_valid_run(tmp_path, algo):
    from sb3_uav.learners.registry import load_hyperparams

    shipped = Path(__file__).resolve().parents[1] / "sb3_uav/hyperparams/tuned" / f"{algo}.yaml"
    if not shipped.exists():
        with pytest.raises(ValueError, match=f"no tuned hyperparameters for {algo}"):
            load_hyperparams("tuned", algo)
        return
    hyperparams = load_hyperparams("tuned", algo)
    run = TrainingRun(algo=algo, hyperparams=hyperparams, out=tmp_path / "run")
    if algo in ("ippo", "mappo"):
        # PPO's batch follows the rollout: the study tunes its mini-batches per rollout.
        assert run.resolved_hyperparams["minibatches"] == hyperparams["minibatches"] >= 1
        return
    # The authors' regime of the study: updates per joint episode, never gradient_steps.
    assert "gradient_steps" not in hyperparams and hyperparams["updates_per_episode"] > 0
    assert run.resolved_hyperparams["batch_size"] == hyperparams["batch_size"]


def test_a_warm_started_run_parses_its_imitation_section_once(tmp_path, monkeypatch):
    """The run parses the mapping into one ImitationSpec when it is built (its validation
    reads it too); building the model and resuming it use that object and parse nothing."""
    from sb3_uav.imitation import ImitationSpec

    imitation = {"teacher": "auction-local", "episodes": 2, "gradient_steps": 5, "batch_size": 16}
    parses = []
    original = ImitationSpec.from_mapping.__func__
    monkeypatch.setattr(
        ImitationSpec,
        "from_mapping",
        classmethod(lambda cls, values: parses.append(values) or original(cls, values)),
    )
    run = small_run(tmp_path, hyperparams={**FAST, "imitation": imitation}, checkpoint_freq=20)
    assert run.imitation == ImitationSpec(**imitation)
    at_construction = len(parses)
    with pytest.raises(KeyboardInterrupt):
        train(run, progress_bar=False, extra_callbacks=[interrupt_at(60)])
    assert len(parses) == at_construction <= 2
    train(run, resume=True, progress_bar=False)
    # Only the checkpoint's loader reads a spec again: from the record a model zip carries,
    # as for any model file (sb3_uav.learners.model_files), not from the run's mapping.
    assert len(parses) == at_construction + 1


def test_a_record_in_sb3_timesteps_is_upgraded_to_env_steps_by_hand():
    """A record from before env steps: its budget and both frequencies were SB3 timesteps
    (2 per env step here, one slot per UAV), and each is divided by them; a record of
    today's units is returned as it is."""
    from sb3_uav.training.run import upgrade_record

    old = {"algo": "ddpg", "scenario": SMALL.to_dict(), "timesteps": 240}
    upgraded = upgrade_record({**old, "checkpoint_freq": 80, "eval_freq": 40})
    counts = [upgraded[key] for key in ("env_steps", "checkpoint_freq", "eval_freq")]
    assert counts == [120, 40, 20]
    # The centralized learner has one slot per env step: nothing to divide.
    central = upgrade_record({**old, "algo": "maddpg", "eval_freq": 40})
    assert (central["env_steps"], central["eval_freq"]) == (240, 40)
    # SB3's "no evaluation" (-1) stays none.
    assert upgrade_record({**old, "eval_freq": -1})["eval_freq"] == 0
    today = {**old, "env_steps": 120, "eval_freq": 40}
    assert upgrade_record(today) is today


def test_evaluations_come_every_eval_freq_env_steps(tmp_path):
    """eval_freq counts env steps: with 2 copies of 2 UAVs, 20 env steps are 10 vector steps
    and 40 SB3 timesteps, so a 100-step budget is evaluated 5 times."""
    seen = []
    run = small_run(tmp_path, env_steps=100, eval_freq=20, eval_episodes=1, checkpoint_freq=None)
    train(run, progress_bar=False, on_eval=lambda steps, result: seen.append(steps) or True)
    assert seen == [40, 80, 120, 160, 200]


def test_a_resumed_run_keeps_its_warm_starts_clone_in_the_objective(tmp_path):
    """``bc_reference: clone``: the frozen warm-start actor is saved beside the run, a resume
    compares the actor with it again, and a resume without it is refused, not rebuilt."""
    from sb3_uav.imitation import bc_reference_of

    imitation = {
        "teacher": "planner",
        "episodes": 2,
        "gradient_steps": 5,
        "batch_size": 16,
        "bc_alpha": 2.5,
        "bc_reference": "clone",
    }
    run = small_run(tmp_path, hyperparams={**FAST, "imitation": imitation}, checkpoint_freq=20)
    with pytest.raises(KeyboardInterrupt):
        train(run, progress_bar=False, extra_callbacks=[interrupt_at(60)])
    saved = th.load(run.clone_path, weights_only=True)
    model = train(run, resume=True, progress_bar=False)
    reference = bc_reference_of(model)
    assert reference is not None
    for name, value in reference.state_dict().items():
        assert th.equal(value, saved[name])
    # The actor trained on; the reference stayed the warm start's.
    assert not all(th.equal(v, model.actor.state_dict()[k]) for k, v in saved.items())
    run.clone_path.unlink()
    longer = run.replace(env_steps=140)
    with pytest.raises(RunSetupError, match=r"_clone\.pth is missing"):
        train(longer, resume=True, progress_bar=False)


# Checkpoints off (issue 32.5) ---------------------------------------------------------------


def test_a_run_without_checkpoints_writes_no_checkpoint_and_no_replay_buffer(tmp_path):
    """``--checkpoint-freq 0`` is off, with no margin past the budget: a margin of one env step
    (the benchmark's was budget + 1) still falls due with 4 copies, each vector step being 4 env
    steps. After the run, the folder holds the model, its record and the best model only."""
    hyperparams = tmp_path / "fast.yaml"
    hyperparams.write_text(yaml.safe_dump(FAST))
    out = tmp_path / "models" / "run"
    args = [
        "train", "--algo", "ddpg", "--env-steps", "40", "--n-envs", "4",
        "--hyperparams", str(hyperparams), "--out", str(out), "--checkpoint-freq", "0",
        "--eval-freq", "20", "--eval-episodes", "1", "--no-progress", "--quiet",
        "--set", "num_uavs=2", "--set", "num_sensors=3", "--set", "episode_length=5",
    ]  # fmt: skip
    assert cli.main(args) == 0
    written = sorted(path.relative_to(out.parent).as_posix() for path in out.parent.rglob("*"))
    assert written == ["run.yaml", "run.zip", "run_best.json", "run_best.zip"]
    assert yaml.safe_load((out.parent / "run.yaml").read_text())["checkpoint_freq"] == 0


def test_checkpoints_off_still_checkpoint_an_interrupt_which_resumes(tmp_path):
    """Off covers the periodic checkpoints only: Ctrl-C still writes one (model and replay
    buffer), and the run resumes from it. None, how older records say off, reads as 0."""
    from sb3_uav.training.trainer import TrainingInterrupted

    assert small_run(tmp_path, checkpoint_freq=None).checkpoint_freq == 0
    run = small_run(tmp_path, checkpoint_freq=0, eval_freq=0)
    with pytest.raises(TrainingInterrupted) as interrupt:
        train(run, progress_bar=False, extra_callbacks=[interrupt_at(40)])
    saved = interrupt.value.checkpoint
    assert saved.exists() and saved.name == "run_18_env_steps.zip"
    assert [path.name for path in run.checkpoint_dir.glob("*.pkl")] == [
        "run_replay_buffer_18_env_steps.pkl"
    ]
    model = train(run, resume=True, progress_bar=False)
    assert model.num_timesteps == run.timesteps
    # No periodic checkpoint after the interrupt's.
    assert [path.name for path in run.checkpoint_dir.glob("*.zip")] == [saved.name]


def test_the_benchmark_and_tune_turn_checkpoints_off_without_a_margin(tmp_path, monkeypatch):
    """A benchmark preset without mid-run checkpoints and a tune trial write none: their old
    margins past the budget (+ 1 env step, + 2 vector steps) fell due within the budget or
    its last rollout."""
    import optuna
    from conftest import TINY_PRESET
    from sb3_uav.tuning.objective import Objective, TuningSetup

    from sb3_uav.benchmark import Job, load_preset, runner
    from sb3_uav.training.checkpoints import SafeCheckpointCallback

    saved = []
    original = SafeCheckpointCallback.save

    def save(callback):
        saved.append(callback.model.num_timesteps)
        return original(callback)

    monkeypatch.setattr(SafeCheckpointCallback, "save", save)
    # 60 env steps of 2 copies: the margin's checkpoint (every 61 // 2 vector steps) fell due.
    preset_file = tmp_path / "preset.yaml"
    preset = {**TINY_PRESET, "learners": ["ddpg"], "heuristics": [], "n_envs": 2}
    preset_file.write_text(yaml.safe_dump({**preset, "aoi_weights": [0.5]}))
    runner.run_job(load_preset(str(preset_file)), Job("ddpg", "learner", 0.5, 0), tmp_path / "b")
    assert saved == []
    tiny = {"learning_starts": 4, "batch_size": 8, "buffer_size": 1000}
    # 24 SB3 timesteps: 12 env steps, 6 vector steps of 2 copies, trained as 2 rollouts of 5.
    setup = TuningSetup("ddpg", config=SMALL, timesteps=24, n_envs=2, eval_freq=0, hyperparams=tiny)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(direction="maximize", sampler=optuna.samplers.RandomSampler(0))
    study.optimize(Objective(setup, tmp_path / "trials"), n_trials=1)
    assert study.trials[0].state == optuna.trial.TrialState.COMPLETE
    assert saved == []
    assert not list((tmp_path / "trials").rglob("*_checkpoints"))
