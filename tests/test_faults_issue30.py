"""Issue 30's frictions and bad inputs: each one a clear line (``sb3-uav CMD: error: ...``),
exit 2 for usage and 1 at run time, checked before any work starts, in the style of
tests/test_faults.py."""

from __future__ import annotations

import pytest
from conftest import usage_error

from sb3_uav.cli import commands as cli

# 9. The CLI names the real mistake ------------------------------------------------------------


@pytest.mark.parametrize(
    ("argv", "hint"),
    [
        # Before: "one of the arguments --policy --model is required".
        (["evaluate", "--polcy", "greedy"], "--polcy: did you mean --policy?"),
        # Before: "the following arguments are required: --out".
        (["train", "--algo", "ddpg", "--otu", "m"], "--otu: did you mean --out?"),
    ],
)
def test_a_typo_is_named_before_a_missing_required_argument(capsys, argv, hint):
    line = usage_error(capsys, argv)
    assert line.startswith(f"sb3-uav {argv[0]}: error: unrecognized arguments: ")
    assert hint in line


def test_a_missing_required_argument_is_still_named_without_a_typo(capsys):
    line = usage_error(capsys, ["evaluate", "--episodes", "1"])
    assert "one of the arguments --policy --model is required" in line


@pytest.mark.parametrize("algo", ["CADTC", "Cadtc_NoSC"])
def test_a_learner_name_in_another_case_is_accepted(capsys, tmp_path, algo):
    # Before: "argument --algo: invalid choice: 'CADTC'". Accepted, so the run's own checks
    # come next: here the refusal of a resume of nothing.
    line = usage_error(capsys, ["train", "--algo", algo, "--out", str(tmp_path / "m"), "--resume"])
    assert "holds no run to resume" in line


# 10. The evaluate table names its scenario ----------------------------------------------------


@pytest.mark.parametrize(
    ("flags", "named"),
    [
        ([], "scenario paper"),
        (["--config", "authors-code"], "scenario authors-code"),
        (["--set", "num_uavs=3"], "scenario paper with num_uavs=3"),
        (["--config", "authors-code", "--set", "wind_std_mps=1.5"], "authors-code with wind_std"),
    ],
)
def test_the_evaluate_table_names_its_scenario(capsys, flags, named):
    argv = ["evaluate", "--policy", "greedy", "--episodes", "1", "--no-bound", "--no-progress"]
    assert cli.main([*argv, *flags]) == 0
    # Before: the same title for the paper's and the authors' code's scenario.
    assert named in capsys.readouterr().out


# 12 and 5. What a budget trains, said at the start --------------------------------------------

TINY = ["--set", "episode_length=10", "--set", "num_sensors=3", "--set", "num_uavs=2"]
QUIET = ["--no-progress", "--eval-freq", "0", *TINY]


def test_a_budget_rounded_up_to_whole_rollouts_is_said_at_the_start(tmp_path, capsys):
    argv = ["train", "--algo", "ddpg", "--env-steps", "50", "--n-envs", "2"]
    assert cli.main([*argv, "--out", str(tmp_path / "m"), *QUIET]) == 0
    captured = capsys.readouterr()
    # Before: only the last line said 60 env steps were trained.
    assert "the budget of 50 env steps trains 60: SB3 collects whole rollouts of 20 env" in (
        captured.err
    )
    assert "10 vector steps x 2 copies" in captured.err
    assert "trained ddpg for 60 env steps" in captured.out


def test_a_budget_that_ends_before_the_first_update_is_said_at_the_start(tmp_path, capsys):
    argv = ["train", "--algo", "td3", "--env-steps", "40", "--out", str(tmp_path / "m")]
    assert cli.main([*argv, *QUIET]) == 0
    # Before: nothing said; the model was an untrained network.
    assert "ends before the first gradient step" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("algo", "learning_starts", "env_steps", "n_envs"),
    [
        ("ddpg", 40, 20, 1),  # 40 timesteps = 20 env steps: not past it at 20
        ("ddpg", 40, 30, 1),  # past it after the second rollout (20 env steps)
        ("ddpg", 39, 20, 1),
        ("maddpg", 25, 20, 2),
        ("maddpg", 25, 40, 2),
    ],
)
def test_the_budget_plan_says_what_sb3_trains(algo, learning_starts, env_steps, n_envs):
    from sb3_uav.envs import UAVAoIConfig

    from sb3_uav.learners.factory import make_model
    from sb3_uav.training.budget import plan_budget
    from sb3_uav.training.run import TrainingRun
    from sb3_uav.vec_env import make_vec_env

    config = UAVAoIConfig(num_uavs=2, num_sensors=3, episode_length=10)
    hyperparams = {"learning_starts": learning_starts, "batch_size": 8, "buffer_size": 500}
    run = TrainingRun(algo, config, env_steps, n_envs=n_envs, hyperparams=hyperparams)
    plan = plan_budget(run)
    env = make_vec_env(run.learner, config, n_envs, 0)
    model = make_model(algo, env, config=config, n_envs=n_envs, hyperparams=hyperparams)
    model.learn(run.timesteps)
    assert plan.trained * run.timesteps_per_env_step == model.num_timesteps
    assert (plan.first_update is None) == (model._n_updates == 0)


def test_a_tune_trial_whose_budget_ends_before_the_first_update_fails_with_its_reason(tmp_path):
    pytest.importorskip("optuna")
    from optuna.trial import TrialState
    from sb3_uav.envs import UAVAoIConfig
    from sb3_uav.tuning.objective import Objective, TuningSetup
    from sb3_uav.tuning.storage import make_storage
    from sb3_uav.tuning.study import make_pruner, make_sampler, open_study, run_study

    setup = TuningSetup(
        algo="ddpg",
        config=UAVAoIConfig(num_uavs=2, num_sensors=3, episode_length=5),
        timesteps=40,
        seeds=(0,),
        eval_freq=40,
        eval_episodes=1,
        hyperparams={"learning_starts": 1000, "batch_size": 8},
    )
    storage = make_storage(f"sqlite:///{tmp_path / 'studies.db'}")
    study = open_study(setup, "s", storage, make_sampler("random", seed=0), make_pruner("none"))
    run_study(study, Objective(setup, tmp_path / "runs"), n_trials=2)
    # Before: two complete trials, each scoring the same untrained network.
    for trial in study.trials:
        assert trial.state == TrialState.FAIL
        assert trial.user_attrs["fail_reason"].startswith("untrained: the budget of 20 env steps")
    assert not (tmp_path / "runs" / "trial_0000" / "seed_0.zip").exists()


# 8. Progress bars do not flood a log ----------------------------------------------------------


def test_progress_written_to_a_log_is_a_few_plain_lines(tmp_path, capsys):
    argv = ["train", "--algo", "ddpg", "--env-steps", "400", "--out", str(tmp_path / "m")]
    assert cli.main([*argv, "--eval-freq", "200", "--eval-episodes", "1", *TINY]) == 0
    err = capsys.readouterr().err
    # Before: a carriage-return redraw per refresh (137 for a captured 1,000-step run).
    assert "\r" not in err
    bar_lines = [line for line in err.splitlines() if "env steps" in line and "%" in line]
    assert 2 <= len(bar_lines) <= 6, bar_lines
    assert bar_lines[-1].startswith("100% 400/400") or " 400/400 " in bar_lines[-1]


def test_progress_on_a_terminal_is_tqdm_s_bar(monkeypatch):
    import sys

    from tqdm import tqdm

    from sb3_uav.progress import LineProgress, progress

    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    with progress(total=3, disable=True) as bar:
        assert type(bar) is tqdm
    monkeypatch.setattr(sys.stderr, "isatty", lambda: False, raising=False)
    with progress(total=3, disable=True) as bar:
        assert isinstance(bar, LineProgress)


# 7. TensorBoard's axis is the CLI's: env steps ------------------------------------------------


def scalar_steps(log_dir) -> dict[str, list[int]]:
    """Every TensorBoard scalar tag under ``log_dir`` with the steps it was written at."""
    from pathlib import Path

    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    steps: dict[str, list[int]] = {}
    for events in sorted(Path(log_dir).rglob("events.out.tfevents.*")):
        accumulator = EventAccumulator(str(events))
        accumulator.Reload()
        for tag in accumulator.Tags()["scalars"]:
            steps.setdefault(tag, []).extend(e.step for e in accumulator.Scalars(tag))
    return steps


def test_tensorboard_tags_are_at_env_steps_once_per_step_and_on_the_grid_after_a_resume(
    tmp_path, capsys
):
    out, runs = str(tmp_path / "m"), str(tmp_path / "runs")
    argv = ["train", "--algo", "ddpg", "--out", out, "--tensorboard-log", runs, *TINY]
    flags = ["--eval-freq", "40", "--eval-episodes", "1", "--checkpoint-freq", "30"]
    assert cli.main([*argv, "--env-steps", "60", "--no-progress", *flags]) == 0
    assert cli.main([*argv, "--env-steps", "120", "--resume", "--no-progress", *flags]) == 0
    steps = scalar_steps(runs)
    # Before: at SB3 timesteps (N = 2 per env step: 80, 160, ...) and, after the resume from
    # the checkpoint at 60 env steps, 40 env steps later (100) instead of at 80.
    assert sorted(set(steps["eval/episode_return"])) == [40, 80, 120]
    # Before: written several times at one step (once per UAV slot, every 4 slot-episodes).
    rewards = steps["rollout/ep_rew_mean"]
    assert len(rewards) == len(set(rewards))
    assert set(steps["uav/mean_aoi"]) <= {10 * k for k in range(1, 13)}


# 15. The docs say what the code does ----------------------------------------------------------


def test_docs_tuning_names_the_on_policy_learners():
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    intro = (root / "docs/tuning.md").read_text().split("\n\n")[1]
    # Before: ippo and mappo (and the target-action learners) were left out.
    for learner in ("ippo", "mappo", "ippo-targets", "mappo-targets", "cadtc-ppo-targets"):
        assert f"`{learner}`" in intro, learner
        assert (root / f"tuning/spaces/{learner}.yaml").exists()


def test_the_readme_names_the_metrics_callback_with_its_argument():
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    readme = (root / "README.md").read_text()
    # The monitoring section moved from the README to docs/usage.md (issue 32.7).
    usage = (root / "docs/usage.md").read_text()
    # Before: `UAVMetricsCallback` without its signature; UAVMetricsCallback() fails.
    assert "UAVMetricsCallback(slots_per_env)" in usage
    assert "UAVMetricsCallback()" not in readme + usage
    assert "an evaluation of\nthe baselines" not in readme
    assert "an evaluation of\nthe baselines" not in usage
    assert "docs/usage.md" in readme


def test_the_readme_train_command_has_the_noise_decay_of_the_cadtc_defaults_row(tmp_path):
    import re
    import shlex
    from pathlib import Path

    import yaml

    root = Path(__file__).resolve().parents[1]
    readme = (root / "README.md").read_text()
    # The printf that writes the command's --hyperparams file, and the train command itself.
    printf = re.search(r"^printf '(.*?)\\n' \\\n +> (\S+)$", readme, re.MULTILINE)
    assert printf is not None
    written = yaml.safe_load(printf.group(1))
    start = readme.index("sb3-uav train --algo cadtc --aoi-weight 0.5 --env-steps 300000")
    command = shlex.split(readme[start : readme.index("\n", readme.index("--out", start))])
    assert command[command.index("--hyperparams") + 1] == printf.group(2)
    # Before: no --hyperparams, so the default decay of 20,000 episodes, not the row's 8,000.
    recorded = yaml.safe_load(
        (root / "docs/benchmark-data/models/cadtc_lam0.5_seed0.yaml").read_text()
    )
    noise = recorded["hyperparams"]["action_noise"]
    assert written["action_noise"] == noise
    assert f"noise decay {noise['decay_episodes']:,} episodes" in readme


# 18. No data loss: an earlier transfer, an unrelated file --------------------------------------


def test_a_transfer_into_the_folder_of_an_earlier_one_is_refused_without_overwrite(
    tmp_path, capsys
):
    out = tmp_path / "transfer"
    argv = ["transfer", "--heuristics", "greedy", "--num-uavs", "2", "--num-sensors", "3"]
    argv += ["--episodes", "1", "--no-progress", "--out", str(out)]
    assert cli.main(argv) == 0
    capsys.readouterr()
    (out / "heatmap_old-method.png").write_bytes(b"an earlier transfer's heat map")
    before = (out / "transfer.csv").read_text()
    # Before: transfer.csv and table.md replaced, the old heat maps left beside them.
    line = usage_error(capsys, argv)
    assert "holds an earlier transfer" in line and "--overwrite" in line
    assert (out / "transfer.csv").read_text() == before
    assert cli.main([*argv, "--overwrite"]) == 0
    assert not (out / "heatmap_old-method.png").exists()
    assert (out / "heatmap_greedy.png").exists()


def test_tune_export_over_an_unrelated_file_is_refused_before_the_study(tmp_path, capsys):
    pytest.importorskip("optuna")
    import sb3_uav.tuning.cli  # noqa: F401  (registers tune)

    unrelated = tmp_path / "notes.yaml"
    unrelated.write_text("my notes: keep\n")
    storage = f"sqlite:///{tmp_path / 's.db'}"
    argv = ["tune", "--algo", "ddpg", "--n-trials", "0", "--storage", storage]
    argv += ["--export", str(unrelated), "--log-dir", str(tmp_path / "runs"), "--no-plots"]
    # Before: overwritten by the export (here: the study, created first, had no trial).
    line = usage_error(capsys, argv)
    assert "exists and is not an export of study 'ddpg-single'" in line
    assert "--overwrite" in line
    assert unrelated.read_text() == "my notes: keep\n"
    assert not (tmp_path / "s.db").exists()


def test_tune_refuses_an_empty_study_name(capsys):
    pytest.importorskip("optuna")
    import sb3_uav.tuning.cli  # noqa: F401

    # Before: the default name, in silence.
    line = usage_error(capsys, ["tune", "--algo", "ddpg", "--study-name", ""])
    assert "--study-name: must not be empty" in line


# 19, 20. Hyperparameters only SB3 or a constructor checked: one line, before any work ------

PPO_MISTAKES = [
    # Before: a TypeError from SB3's schedule, or accepted (19, 20).
    ("ippo", "clip_range: abc", "'clip_range' must be a finite number > 0 or a schedule"),
    ("ippo", "clip_range: -0.5", "'clip_range' must be a finite number > 0 or a schedule"),
    ("mappo", "clip_range_vf: -1", "'clip_range_vf' must be a finite number > 0 or a schedule"),
    ("ippo", "target_kl: -1", "'target_kl' must be a finite number in (0.0, inf)"),
    ("ippo", "policy_kwargs: {ortho_init: maybe}", "'policy_kwargs.ortho_init' must be true or"),
    # Before: recorded batch_size 7, trained with the rollout / minibatches (20).
    ("ippo", "batch_size: 7", "'batch_size' and 'minibatches' are both set"),
    # Before: a ValueError traceback from the policy's constructor (19).
    ("cadtc", "policy_kwargs: {critic_observation: bogus}", "must be one of ['local', 'joint'"),
    ("cadtc", "policy_kwargs: {critic_observation: [state]}", "critic_observation' must be"),
    ("mappo", "policy_kwargs: {critic_observation: bogus}", "must be one of ['local', 'state']"),
    ("mappo", "policy_kwargs: {critic_observation: [state]}", "got ['state']"),
    # Before: replaced by the scenario's, the ignored value recorded (20).
    ("mappo", "policy_kwargs: {state_size: 7}", "'policy_kwargs.state_size' is set by sb3-uav"),
]


@pytest.mark.parametrize(("algo", "text", "message"), PPO_MISTAKES)
def test_hyperparameters_only_sb3_checked_are_one_usage_line(tmp_path, capsys, algo, text, message):
    hyperparams = tmp_path / "h.yaml"
    hyperparams.write_text(text + "\n")
    out = tmp_path / "m"
    argv = ["train", "--algo", algo, "--hyperparams", str(hyperparams), "--out", str(out)]
    line = usage_error(capsys, [*argv, "--env-steps", "10", *QUIET])
    assert line.startswith("sb3-uav train: error: hyperparameters of ") and message in line
    assert not (tmp_path / "m.yaml").exists()


@pytest.mark.parametrize(
    ("device", "message"),
    [
        # Before: a torch RuntimeError traceback.
        ("bogus", "device 'bogus' is not a torch device"),
        # Before: trained on the CPU, NAME.yaml said cuda (on a machine without CUDA).
        ("cuda", "this machine has no CUDA device"),
    ],
)
def test_a_device_this_machine_lacks_is_one_usage_line(tmp_path, capsys, device, message):
    import torch

    if device == "cuda" and torch.cuda.is_available():
        pytest.skip("this machine has CUDA")
    argv = ["train", "--algo", "ddpg", "--device", device, "--out", str(tmp_path / "m")]
    line = usage_error(capsys, [*argv, "--env-steps", "10", *QUIET])
    assert message in line
    assert not (tmp_path / "m.yaml").exists()


def test_device_auto_records_the_device_that_ran(tmp_path, capsys):
    import torch
    import yaml

    argv = ["train", "--algo", "ddpg", "--device", "auto", "--out", str(tmp_path / "m")]
    assert cli.main([*argv, "--env-steps", "10", *QUIET]) == 0
    recorded = yaml.safe_load((tmp_path / "m.yaml").read_text())["device"]
    assert recorded == ("cuda" if torch.cuda.is_available() else "cpu")


# 20 (minor), 19, 21. Flags ignored in silence; settings files -----------------------------------


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        # Before: both ignored in silence.
        (["--per-episode"], "--per-episode goes with --json"),
        (["--trust-model"], "--trust-model goes with --model"),
    ],
)
def test_evaluate_flags_that_do_nothing_are_refused(capsys, flags, message):
    line = usage_error(capsys, ["evaluate", "--policy", "greedy", "--episodes", "1", *flags])
    assert message in line


@pytest.mark.parametrize(
    ("text", "message"),
    [
        # Before: the last value kept in silence.
        ("num_uavs: 3\nnum_uavs: 4\n", "the key 'num_uavs' is given twice (again at line 2"),
        # Before: TypeError "keywords must be strings".
        ("1: 2\n", "its keys must be UAVAoIConfig field names, got [1]"),
    ],
)
@pytest.mark.parametrize("command", ["evaluate", "train"])
def test_a_scenario_file_with_a_bad_key_is_one_usage_line(tmp_path, capsys, text, message, command):
    scenario = tmp_path / "s.yaml"
    scenario.write_text(text)
    if command == "evaluate":
        argv = ["evaluate", "--policy", "greedy", "--episodes", "1"]
    else:
        argv = ["train", "--algo", "ddpg", "--out", str(tmp_path / "m"), "--env-steps", "10"]
    line = usage_error(capsys, [*argv, "--config", str(scenario)])
    assert message in line
    assert not (tmp_path / "m.yaml").exists()


def test_a_merge_key_may_still_override_what_it_merges(tmp_path):
    from sb3_uav.files import read_yaml_mapping

    path = tmp_path / "h.yaml"
    path.write_text("a: &x {b: 1, c: 2}\nd:\n  <<: *x\n  b: 3\n")
    assert read_yaml_mapping(path, "t")["d"] == {"b": 3, "c": 2}


def test_config_dev_zero_is_refused_without_reading_it_all(capsys):
    import os

    if not os.path.exists("/dev/zero"):
        pytest.skip("no /dev/zero")
    # Before: read until memory ran out.
    line = usage_error(capsys, ["evaluate", "--policy", "greedy", "--config", "/dev/zero"])
    assert "is larger than 10 MiB: not a settings file" in line
