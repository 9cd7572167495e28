"""The benchmark grid as an Optuna study on SQLite: every point done once, records in the
storage, duplicates pruned, interrupted and failed runs re-queued, replot from the storage,
and the refusals (another preset, a storage without heartbeat).

The real PostgreSQL server with two workers and a SIGKILL: tests/test_benchmark_postgres.py.
"""

from __future__ import annotations

import csv
import os

import optuna
import pytest
import yaml
from conftest import TINY_PRESET
from optuna.trial import TrialState
from sb3_uav.tuning.storage import make_storage

from sb3_uav.benchmark import BenchmarkError, load_preset, runner
from sb3_uav.benchmark.grid import (
    RUN_PARAM,
    grid_records,
    open_grid,
    requeue_failed,
    work_on_grid,
)
from sb3_uav.cli import commands as cli

# The tiny scenario of tests/test_benchmark.py, heuristics only (runs of well under a second).
GRID = {**TINY_PRESET, "description": "tiny grid", "learners": [], "eval_episodes": 3}

NAMES = {"greedy_lam0_seed0", "greedy_lam0.5_seed0", "random_lam0_seed0", "random_lam0.5_seed0"}


@pytest.fixture
def grid(tmp_path):
    path = tmp_path / "grid.yaml"
    path.write_text(yaml.safe_dump(GRID))
    return str(path)


@pytest.fixture
def url(tmp_path):
    return f"sqlite:///{tmp_path / 'grid.db'}"


def benchmark(grid, url, out, *extra) -> int:
    argv = ["benchmark", "--preset", grid, "--storage", url, "--study-name", "g", "--out"]
    return cli.main([*argv, str(out), "--no-progress", *extra])


def trials(url) -> list[optuna.trial.FrozenTrial]:
    return optuna.load_study(study_name="g", storage=make_storage(url)).get_trials()


def complete_points(url) -> list[str]:
    return sorted(t.params[RUN_PARAM] for t in trials(url) if t.state == TrialState.COMPLETE)


def test_every_grid_point_runs_once_its_record_is_stored_and_replots(grid, url, tmp_path, capsys):
    assert benchmark(grid, url, tmp_path / "a") == 0
    assert "4 runs done by this call" in capsys.readouterr().out
    assert complete_points(url) == sorted(NAMES)
    for trial in trials(url):
        record = trial.user_attrs["record"]
        assert record["name"] == trial.params[RUN_PARAM] == trial.user_attrs["run"]
        assert trial.value == record["evaluation"]["summary"]["episode_return"]["mean"]
        assert trial.user_attrs["worker"].endswith(f":{os.getpid()}")
        assert trial.user_attrs["wall_seconds"] > 0 and trial.user_attrs["model"] is None
    # A second worker on the finished grid runs nothing.
    study = open_grid(load_preset(grid), "g", make_storage(url))
    summary = work_on_grid(study, load_preset(grid), tmp_path / "b", write_outputs=False)
    assert (summary.done_here, summary.complete, len(trials(url))) == (0, 4, 4)
    # The tables and figures from the storage alone are those the worker wrote.
    argv = ["benchmark", "--replot", "--storage", url, "--study-name", "g"]
    assert cli.main([*argv, "--out", str(tmp_path / "replot")]) == 0
    assert "4 runs of 'g'" in capsys.readouterr().out
    for name in ("results.csv", "episodes.csv", "table.md", "fig4_pareto.png"):
        assert (tmp_path / "replot" / name).read_bytes() == (tmp_path / "a" / name).read_bytes()
    preset = yaml.safe_load((tmp_path / "replot" / "preset.yaml").read_text())
    assert preset["heuristics"] == ["greedy", "random"]
    with pytest.raises(SystemExit):
        cli.main([*argv[:-2], "--out", str(tmp_path / "x")])  # no --study-name
    assert "needs the grid's --study-name" in capsys.readouterr().err


def test_a_duplicate_trial_of_a_point_is_pruned_not_run(grid, url, tmp_path, monkeypatch):
    preset = load_preset(grid)
    study = open_grid(preset, "g", make_storage(url))
    # A second trial of one point, as two workers starting together on a new study make.
    study.enqueue_trial({RUN_PARAM: "greedy_lam0_seed0"}, user_attrs={"run": "greedy_lam0_seed0"})
    ran = []
    original = runner.run_job
    monkeypatch.setattr(
        "sb3_uav.benchmark.grid.run_job",
        lambda preset, job, out, device: ran.append(job.name) or original(preset, job, out),
    )
    summary = work_on_grid(study, preset, tmp_path / "a", write_outputs=False)
    assert sorted(ran) == sorted(NAMES) and summary.duplicates == 1
    pruned = [t for t in study.get_trials() if t.state == TrialState.PRUNED]
    assert len(pruned) == 1 and pruned[0].params[RUN_PARAM] == "greedy_lam0_seed0"
    first = min(t.number for t in study.get_trials() if t.params[RUN_PARAM] == "greedy_lam0_seed0")
    assert pruned[0].user_attrs["duplicate_of"] == first
    assert len(grid_records(study, preset)) == 4


def test_an_interrupted_run_is_re_queued_at_once(grid, url, tmp_path, monkeypatch):
    preset = load_preset(grid)
    study = open_grid(preset, "g", make_storage(url))

    def interrupted(preset, job, out, device):
        raise KeyboardInterrupt

    monkeypatch.setattr("sb3_uav.benchmark.grid.run_job", interrupted)
    with pytest.raises(KeyboardInterrupt):
        work_on_grid(study, preset, tmp_path / "a", write_outputs=False)
    states = [t.state for t in study.get_trials()]
    assert states.count(TrialState.FAIL) == 1 and states.count(TrialState.WAITING) == 4
    monkeypatch.undo()
    work_on_grid(study, preset, tmp_path / "a", write_outputs=False)
    assert complete_points(url) == sorted(NAMES)


def test_a_failed_run_is_reported_and_retried_on_request(grid, url, tmp_path, monkeypatch, capsys):
    original = runner.run_job

    def failing_for_random(preset, job, out, device="cpu"):
        if job.method == "random":
            raise RuntimeError("boom")
        return original(preset, job, out, device)

    monkeypatch.setattr("sb3_uav.benchmark.grid.run_job", failing_for_random)
    assert benchmark(grid, url, tmp_path / "a") == 1
    printed = capsys.readouterr().out
    assert "FAILED random_lam0_seed0: RuntimeError: boom (--retry-failed re-queues it)" in printed
    failed = [t for t in trials(url) if t.state == TrialState.FAIL]
    assert {t.user_attrs["error"] for t in failed} == {"RuntimeError: boom"}
    # Until it is re-queued (--retry-failed) a failed point stays failed; then it runs again.
    preset = load_preset(grid)
    study = open_grid(preset, "g", make_storage(url))
    assert work_on_grid(study, preset, tmp_path / "a", write_outputs=False).complete == 2
    monkeypatch.undo()
    assert sorted(requeue_failed(study, preset)) == ["random_lam0.5_seed0", "random_lam0_seed0"]
    summary = work_on_grid(study, preset, tmp_path / "a", write_outputs=False)
    assert summary.done_here == 2 and complete_points(url) == sorted(NAMES)


def test_a_run_already_in_out_is_reported_not_redone(grid, url, tmp_path, monkeypatch):
    out = tmp_path / "a"
    assert cli.main(["benchmark", "--preset", grid, "--out", str(out), "--no-progress"]) == 0
    monkeypatch.setattr("sb3_uav.benchmark.grid.run_job", pytest.fail)
    preset = load_preset(grid)
    study = open_grid(preset, "g", make_storage(url))
    assert work_on_grid(study, preset, out, write_outputs=False).done_here == 4
    assert all(t.user_attrs["reused"] for t in trials(url))
    with open(out / "results.csv", newline="") as handle:
        assert len(list(csv.DictReader(handle))) == 4


def test_refusals(grid, url, tmp_path, capsys):
    open_grid(load_preset(grid), "g", make_storage(url))
    with pytest.raises(SystemExit):
        benchmark(grid, url, tmp_path / "a", "--seeds", "1")
    assert "runs another grid (preset 'grid'; differing: overrides, seeds)" in (
        capsys.readouterr().err
    )
    journal = f"journal:///{tmp_path / 'grid.log'}"
    with pytest.raises(SystemExit):
        benchmark(grid, journal, tmp_path / "a")
    assert "needs a storage that tells dead workers by their heartbeat" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli.main(["benchmark", "--preset", grid, "--out", str(tmp_path / "a"), "--retry-failed"])
    assert "--retry-failed re-queues the failed runs of a grid study" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        benchmark(grid, url, tmp_path / "a", "--study-name", "bad name")
    assert "--study-name: study name must be" in capsys.readouterr().err
    tuning = optuna.create_study(study_name="tuning", storage=make_storage(url))
    tuning.optimize(lambda trial: trial.suggest_float("x", 0, 1), n_trials=1)
    with pytest.raises(BenchmarkError, match="'tuning' is not a benchmark grid"):
        open_grid(load_preset(grid), "tuning", make_storage(url))


@pytest.mark.slow
def test_jobs_runs_several_worker_processes_on_the_grid(grid, url, tmp_path, capsys):
    assert benchmark(grid, url, tmp_path / "a", "--jobs", "2") == 0
    assert "4 runs done by this call" in capsys.readouterr().out
    assert complete_points(url) == sorted(NAMES)
    assert len({t.user_attrs["worker"] for t in trials(url)}) in (1, 2)
    assert os.getpid() not in {int(t.user_attrs["worker"].rsplit(":", 1)[1]) for t in trials(url)}
    with open(tmp_path / "a" / "results.csv", newline="") as handle:
        assert len(list(csv.DictReader(handle))) == 4
