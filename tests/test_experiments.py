"""Smoke tests of the drivers in experiments/ (experiments/README.md): each Python driver runs
with a tiny budget where it takes one, else its argument parser answers ``--help``; each shell
driver passes ``bash -n`` and answers ``--help`` with its usage line. No driver is run at its
real budget, and nothing is written under docs/.

The drivers are loaded from their files in this process (one import of torch for all), not
run as subprocesses; the tests marked slow run the ones whose smallest budget trains.
"""

from __future__ import annotations

import importlib.util
import json
import shutil
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXPERIMENTS = ROOT / "experiments"
PYTHON_DRIVERS = sorted(path.name for path in EXPERIMENTS.glob("*.py"))
SHELL_DRIVERS = sorted(path.name for path in EXPERIMENTS.glob("*.sh"))
SOURCED = ("scenario_changes.sh",)
"""Shell files that other drivers source: they run nothing themselves."""


def load(name: str) -> ModuleType:
    """The driver ``experiments/<name>`` as a module (its ``__main__`` block not run)."""
    path = EXPERIMENTS / name
    spec = importlib.util.spec_from_file_location(f"experiments_{path.stem}", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def test_every_driver_is_listed_in_the_readme():
    readme = (EXPERIMENTS / "README.md").read_text(encoding="utf-8")
    assert PYTHON_DRIVERS and SHELL_DRIVERS
    for name in [*PYTHON_DRIVERS, *SHELL_DRIVERS]:
        assert f"experiments/{name}" in readme, name


@pytest.mark.parametrize("name", PYTHON_DRIVERS)
def test_python_driver_answers_help(name, capsys):
    module = load(name)
    with pytest.raises(SystemExit) as stopped:
        module.main(["--help"])
    assert stopped.value.code == 0
    assert capsys.readouterr().out.startswith("usage:")


@pytest.mark.parametrize("name", SHELL_DRIVERS)
def test_shell_driver_parses(name):
    subprocess.run(["bash", "-n", str(EXPERIMENTS / name)], check=True)


@pytest.mark.parametrize("name", sorted(set(SHELL_DRIVERS) - set(SOURCED)))
def test_shell_driver_prints_its_usage(name, tmp_path):
    # From another folder: a driver finds the repository root itself.
    for flag in ("--help", "-h"):
        done = subprocess.run(
            ["bash", str(EXPERIMENTS / name), flag],
            cwd=tmp_path,
            capture_output=True,
            text=True,
            check=True,
        )
        assert done.stdout.startswith("usage:") and f"experiments/{name}" in done.stdout
    refused = subprocess.run(
        ["bash", str(EXPERIMENTS / name), "extra"], cwd=tmp_path, capture_output=True, text=True
    )
    assert refused.returncode == 2 and refused.stderr.startswith("usage:")
    assert list(tmp_path.iterdir()) == []


def test_the_scenario_changes_make_a_csv_row():
    """scenario_changes.sh, sourced as the one-change drivers source it: its changes and the
    CSV row it writes from `sb3-uav evaluate --json`'s summary."""
    summary = {
        metric: {"mean": value, "ci95": 0.5}
        for metric, value in {
            "mean_aoi": 6.31,
            "mean_energy": 0.9,
            "collisions": 1.0,
            "episode_return": -142.4,
        }.items()
    }
    script = (
        "set -euo pipefail; source experiments/scenario_changes.sh; "
        'echo "${changes[geometry]}"; echo "$metric_columns"; summary_row paper auction'
    )
    done = subprocess.run(
        ["bash", "-c", script],
        cwd=ROOT,
        input=json.dumps({"summary": summary}),
        capture_output=True,
        text=True,
        check=True,
    )
    geometry, columns, row = done.stdout.splitlines()
    assert "--set area_size_m=100" in geometry
    assert row.split(",")[:2] == ["paper", "auction"]
    assert len(row.split(",")) == 2 + len(columns.split(","))
    assert row.endswith("-142.4000,0.5000")
    refused = subprocess.run(["bash", "experiments/scenario_changes.sh"], cwd=ROOT)
    assert refused.returncode == 2


def test_one_change_table_from_the_shipped_csvs(capsys):
    load("one_change_table.py").main([])
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("| scenario | auction: return |")
    assert any(line.startswith("| paper |") for line in lines[2:])


def test_pareto_points_replot_into_another_folder(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    data = ROOT / "docs/benchmark-data/fig4/pareto"
    shutil.copy(data / "episodes.csv", tmp_path / "episodes.csv")
    load("pareto_points.py").main(["--replot", "--data", str(tmp_path), "--fig4", str(data.parent)])
    table = (tmp_path / "table.md").read_text(encoding="utf-8")
    assert table == (data / "table.md").read_text(encoding="utf-8")
    assert table in capsys.readouterr().out
    assert (tmp_path / "fig4_with_study.png").stat().st_size > 0
    assert (tmp_path / "hypervolume.png").stat().st_size > 0


def test_readme_figure_from_the_shipped_csv_whose_numbers_are_the_overviews(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    module = load("readme_figure.py")
    rows = module.read_rows(ROOT / "docs/benchmark-data/overview.csv")
    # Every number drawn is one of the Overview table of docs/results.md (above its first
    # section after the Overview), and the README's figure is the one drawn from them.
    results = (ROOT / "docs/results.md").read_text(encoding="utf-8")
    overview = results[
        results.index("## Overview") : results.index("\n## ", results.index("## Overview") + 1)
    ]
    assert {row["kind"] for row in rows} == {"bound", "oracle", "learner", "heuristic"}
    for row in rows:
        value, half_width = float(row["return"]), float(row["return_ci95"])
        drawn = f"<= {value:.1f}" if row["kind"] == "bound" else f"{value:.1f} ± {half_width:.1f}"
        assert drawn in overview, row["method"]
    assert "images/overview.png" in overview
    assert "docs/images/overview.png" in (ROOT / "README.md").read_text(encoding="utf-8")
    out = tmp_path / "overview.png"
    module.main(["--out", str(out)])
    assert out.stat().st_size > 0
    assert capsys.readouterr().out.strip() == f"wrote {out}"


def test_tuning_retrain_exports_a_tiny_study(tmp_path, capsys):
    optuna = pytest.importorskip("optuna")
    from sb3_uav.envs import UAVAoIConfig
    from sb3_uav.tuning.study import SETUP_ATTR

    storage = f"sqlite:///{tmp_path / 'studies.db'}"
    study = optuna.create_study(study_name="ddpg-tuned", storage=storage, direction="maximize")
    config = UAVAoIConfig(aoi_weight=0.5, reward_mode="difference")
    study.set_user_attr(
        SETUP_ATTR,
        {
            "algo": "ddpg",
            "scenario": config.to_dict(),
            "timesteps": 2_000 * config.episode_length * config.num_uavs,
            "n_envs": 32,
            "eval_episodes": 50,
            "eval_seed": 1,
        },
    )
    for value, decay in ((-151.2, 858), (-157.5, 1333), (-153.0, 1000)):
        noise = {"type": "normal", "sigma": 0.3, "decay_episodes": decay, "final_scale": 0.0}
        study.add_trial(
            optuna.trial.create_trial(
                value=value, user_attrs={"hyperparams": {"action_noise": noise}}
            )
        )
    out = tmp_path / "retrain"
    load("tuning_retrain.py").main(
        ["--storage", storage, "--study", "ddpg-tuned", "--top", "2", "--out", str(out)]
    )
    commands = capsys.readouterr().out.splitlines()
    # The best trial (0) at seeds 0, 1 and 2, the second (2) at seed 0.
    assert [command.split("--out ")[1] for command in commands] == [
        str(out / f"ddpg_trial{trial}_seed{seed}")
        for trial, seed in ((0, 0), (0, 1), (0, 2), (2, 0))
    ]
    assert all("--env-steps 300000" in command for command in commands)
    assert "decay_episodes: 5148" in (out / "ddpg-tuned_trial0.yaml").read_text(encoding="utf-8")


@pytest.mark.slow
def test_maddpg_probe_with_a_tiny_budget(capsys):
    load("maddpg_probe.py").main(["--episodes", "2", "--tag", "smoke"])
    assert "smoke EVAL" in capsys.readouterr().out


@pytest.mark.slow
def test_maddpg_first_call_of_the_smallest_case(capsys):
    module = load("maddpg_first_call.py")
    smallest = min(range(len(module.CASES)), key=lambda index: module.CASES[index][0][3])
    module.main(["--case", str(smallest)])
    assert capsys.readouterr().out.startswith(str(module.CASES[smallest][0]))
