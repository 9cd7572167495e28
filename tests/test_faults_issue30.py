"""Issue 30's frictions and bad inputs: each one a clear line (``sb3-uav CMD: error: ...``),
exit 2 for usage and 1 at run time, checked before any work starts, in the style of
tests/test_faults.py."""

from __future__ import annotations

import pytest

from sb3_uav import cli


def usage_error(capsys, argv: list[str]) -> str:
    """Run ``sb3-uav argv``, expecting a usage error (exit 2) of one line and no traceback;
    return that line."""
    with pytest.raises(SystemExit) as exit_info:
        cli.main(argv)
    assert exit_info.value.code == 2
    error = capsys.readouterr().err
    assert "Traceback" not in error
    (line,) = [line for line in error.splitlines() if "error:" in line]
    return line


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
