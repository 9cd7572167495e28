"""The sb3-uav console entry point: evaluate output, config handling, usage errors."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys

import pytest
import yaml

from sb3_uav.cli import commands as cli
from sb3_uav.evaluation import METRICS

QUICK = ["evaluate", "--policy", "greedy", "--episodes", "3", "--no-progress"]


def run_json(capsys, *extra: str) -> dict:
    assert cli.main([*QUICK, "--json", *extra]) == 0
    return json.loads(capsys.readouterr().out)


def usage_error(capsys, argv: list[str]) -> str:
    with pytest.raises(SystemExit) as exit_info:
        cli.main(argv)
    assert exit_info.value.code == 2
    return capsys.readouterr().err


def test_evaluate_json(capsys):
    argv = ["evaluate", "--policy", "greedy", "--episodes", "3", "--json", "--per-episode"]
    assert cli.main(argv) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["policy"] == "greedy"
    assert data["n_episodes"] == 3 and data["seed"] == 0
    assert set(data["summary"]) == set(METRICS)
    for stats in data["summary"].values():
        assert set(stats) == {"mean", "ci95"}
    assert len(data["episodes"]["mean_aoi"]) == 3


def test_evaluate_table(capsys):
    assert cli.main(["evaluate", "--policy", "auction", "--episodes", "2", "--no-progress"]) == 0
    out = capsys.readouterr().out
    for label in ("mean AoI", "mean energy", "collisions", "return"):
        assert label in out


def test_same_seed_same_output(capsys):
    first = run_json(capsys, "--seed", "4")
    assert run_json(capsys, "--seed", "4") == first
    assert run_json(capsys, "--seed", "5")["summary"] != first["summary"]


def test_config_file_then_set_then_aoi_weight(capsys, tmp_path):
    path = tmp_path / "scenario.yaml"
    path.write_text("num_uavs: 4\nnum_sensors: 6\naoi_weight: 0.9\n")
    data = run_json(capsys, "--config", str(path), "--set", "num_sensors=7", "--aoi-weight", "0.25")
    assert data["config"]["num_uavs"] == 4
    assert data["config"]["num_sensors"] == 7
    assert data["config"]["aoi_weight"] == 0.25


def test_set_converts_to_the_field_type(capsys):
    config = run_json(capsys, "--set", "num_uavs=3", "--set", "area_size_m=150")["config"]
    assert config["num_uavs"] == 3 and isinstance(config["num_uavs"], int)
    assert config["area_size_m"] == 150.0 and isinstance(config["area_size_m"], float)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--policy", "ppo"], "invalid choice: 'ppo'"),
        (["--policy", "greedy", "--set", "speed=3"], "unknown UAVAoIConfig field 'speed'"),
        (["--policy", "greedy", "--set", "num_uavs=0"], "UAVAoIConfig.num_uavs must be in"),
        (["--policy", "greedy", "--set", "num_uavs=2.5"], "'2.5' is not a valid int"),
        (["--policy", "greedy", "--set", "num_uavs"], "--set expects FIELD=VALUE"),
        (["--policy", "greedy", "--aoi-weight", "2"], "UAVAoIConfig.aoi_weight must be in"),
        (["--policy", "greedy", "--episodes", "0"], "must be an integer >= 1"),
        (["--policy", "greedy", "--seed", "-1"], "must be an integer >= 0"),
        ([], "one of the arguments --policy --model is required"),
    ],
)
def test_usage_errors_exit_2(capsys, extra, message):
    assert message in usage_error(capsys, ["evaluate", *extra])


def test_bad_config_files_exit_2(capsys, tmp_path):
    missing = tmp_path / "missing.yaml"
    assert "cannot read --config" in usage_error(capsys, [*QUICK, "--config", str(missing)])
    listing = tmp_path / "list.yaml"
    listing.write_text("- 1\n- 2\n")
    assert "must hold a mapping" in usage_error(capsys, [*QUICK, "--config", str(listing)])
    code = tmp_path / "code.yaml"
    code.write_text("num_uavs: !!python/object/apply:os.getcwd []\n")
    assert "not valid YAML" in usage_error(capsys, [*QUICK, "--config", str(code)])
    unknown = tmp_path / "unknown.yaml"
    unknown.write_text("rotors: 4\n")
    assert "unknown UAVAoIConfig field" in usage_error(capsys, [*QUICK, "--config", str(unknown)])


def test_subcommands_come_from_the_registry(capsys, monkeypatch):
    def add_arguments(parser):
        parser.add_argument("--steps", type=int, default=1)
        cli.add_config_arguments(parser)

    def run(args, parser):
        config = cli.config_from_args(args, parser)
        print(f"steps={args.steps} uavs={config.num_uavs}")
        return 0

    extra = cli.Subcommand("demo", "train a policy", add_arguments, run)
    monkeypatch.setitem(cli.SUBCOMMANDS, "demo", extra)
    assert cli.main(["demo", "--steps", "7", "--set", "num_uavs=2"]) == 0
    assert capsys.readouterr().out.strip() == "steps=7 uavs=2"
    with pytest.raises(ValueError, match="already registered"):
        cli.register_subcommand(extra)


def test_the_console_counts_env_steps_and_sb3_timesteps_stay_inside(tmp_path, capsys):
    from sb3_uav.envs.config import UAVAoIConfig

    from sb3_uav.cli_args import timesteps_per_env_step

    config = UAVAoIConfig(num_uavs=3)
    assert timesteps_per_env_step("ddpg", config) == 3
    assert timesteps_per_env_step("maddpg", config) == 1
    out = tmp_path / "run"
    argv = [
        "train", "--algo", "ddpg", "--env-steps", "20", "--eval-freq", "10",
        "--checkpoint-freq", "10", "--eval-episodes", "1", "--n-envs", "2", "--no-progress",
        "--set", "num_uavs=3", "--set", "num_sensors=3", "--set", "episode_length=5",
        "--hyperparams", str(fast_hyperparams(tmp_path)), "--out", str(out),
    ]  # fmt: skip
    assert cli.main(argv) == 0
    recorded = yaml.safe_load((tmp_path / "run.yaml").read_text())
    # Every flag and the record count env steps; SB3's timesteps (x N per-agent slots) are
    # recorded beside the budget for reference.
    assert (recorded["env_steps"], recorded["eval_freq"], recorded["checkpoint_freq"]) == (
        20,
        10,
        10,
    )
    assert recorded["timesteps"] == 60
    assert "trained ddpg for 20 env steps" in capsys.readouterr().out
    for command in (["train", "--algo", "ddpg", "--out", "m"], ["tune", "--algo", "ddpg"]):
        assert "--timesteps" in usage_error(capsys, [*command, "--timesteps", "100"])


def fast_hyperparams(folder):
    path = folder / "fast.yaml"
    path.write_text(yaml.safe_dump({"learning_starts": 10, "batch_size": 8, "buffer_size": 500}))
    return path


def test_a_misspelt_option_gets_the_subcommands_usage_and_the_closest_option(capsys):
    message = usage_error(capsys, ["train", "--algo", "cadtc", "--n_envs", "4", "--out", "m"])
    assert message.startswith("usage: sb3-uav train")
    assert "unrecognized arguments: --n_envs 4 (--n_envs: did you mean --n-envs?)" in message
    scenario = usage_error(capsys, ["evaluate", "--policy", "greedy", "--set", "num_uav=3"])
    assert "unknown UAVAoIConfig field 'num_uav'; did you mean num_uavs?" in scenario


def test_the_evaluation_table_has_fixed_decimals_and_no_scientific_notation(capsys):
    assert cli.main(["evaluate", "--policy", "greedy", "--episodes", "3"]) == 0
    table = capsys.readouterr().out
    assert "e-" not in table and "e+" not in table
    # energy: 3 decimals; return: 1; collisions and uploads: 2.
    assert re.search(r"mean energy \(C/C_max\) +│ +1\.000 │ +± 0\.000", table)
    assert re.search(r"return +│ +-\d+\.\d │ +± \d+\.\d │", table)
    assert re.search(r"uploads served +│ +\d+\.\d\d │", table)


def test_training_prints_one_line_per_evaluation_unless_quiet(tmp_path, capsys):
    argv = [
        "train", "--algo", "ddpg", "--env-steps", "40", "--eval-freq", "20", "--eval-episodes",
        "2", "--n-envs", "2", "--no-progress", "--set", "num_uavs=2", "--set", "num_sensors=3",
        "--set", "episode_length=5", "--hyperparams", str(fast_hyperparams(tmp_path)),
    ]  # fmt: skip
    assert cli.main([*argv, "--out", str(tmp_path / "a")]) == 0
    lines = [line for line in capsys.readouterr().out.splitlines() if line.startswith("eval at")]
    assert len(lines) == 2 and lines[0].startswith("eval at 20 env steps: mean AoI ")
    assert re.fullmatch(
        r"eval at 40 env steps: mean AoI \d+\.\d{3} ± \d+\.\d{3}, return -\d+\.\d ± \d+\.\d "
        r"\(best -\d+\.\d; 2 layouts\)",
        lines[1],
    )
    assert cli.main([*argv, "--out", str(tmp_path / "b"), "--quiet"]) == 0
    assert "eval at" not in capsys.readouterr().out


def test_the_lower_bound_is_skipped_for_long_episodes_and_on_request(capsys):
    argv = ["evaluate", "--policy", "greedy", "--episodes", "1", "--no-progress"]
    assert cli.main([*argv, "--set", "episode_length=201"]) == 0
    out = capsys.readouterr().out
    assert "note: the AoI lower bound is skipped for episode_length 201 > 200" in out
    assert "lower bound (any policy)" not in out
    assert cli.main([*argv, "--set", "episode_length=5", "--no-bound", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["lower_bound"] is None
    assert cli.main([*argv, "--set", "episode_length=5"]) == 0
    assert "lower bound (any policy)" in capsys.readouterr().out


def test_a_closed_pipe_ends_quietly():
    # `sb3-uav ... | head` closes the pipe before we are done writing: no traceback, exit 1.
    reader, writer = os.pipe()
    os.close(reader)
    argv = [*QUICK, "--json"]
    script = f"import sys; from sb3_uav.cli.commands import main; sys.exit(main({argv!r}))"
    try:
        done = subprocess.run(
            [sys.executable, "-c", script], stdout=writer, stderr=subprocess.PIPE, timeout=120
        )
    finally:
        os.close(writer)
    assert "Traceback" not in done.stderr.decode(), done.stderr.decode()
    assert done.returncode == 1


@pytest.mark.parametrize("command", ["train", "tune", "evaluate", "transfer", "benchmark"])
def test_every_torch_command_has_torch_threads_defaulting_to_one(command, capsys):
    """Issue 31.4: one --torch-threads for every command that runs torch, one thread per
    process unless told."""
    with pytest.raises(SystemExit):
        cli.main([command, "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--torch-threads N" in text and "(default 1: one per process" in text


def test_torch_threads_is_set_before_the_work(capsys):
    import torch

    before = torch.get_num_threads()
    small = ["--set", "num_uavs=2", "--set", "num_sensors=3", "--set", "episode_length=5"]
    try:
        for threads, expected in (([], 1), (["--torch-threads", "2"], 2)):
            torch.set_num_threads(3)
            args = ["evaluate", "--policy", "greedy", "--episodes", "2", *small, *threads]
            assert cli.main(args) == 0
            assert torch.get_num_threads() == expected
    finally:
        torch.set_num_threads(before)
    capsys.readouterr()
