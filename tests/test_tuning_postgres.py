"""Several `sb3-uav tune` workers on one study in a real PostgreSQL server.

Needs SB3_UAV_TEST_POSTGRES_URL (a database the tests may write to); `.ci/run` starts a
throw-away server with `.ci/postgres.sh` and sets it. Without it these tests skip, except
under CI, where they fail: CI must run them.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import uuid

import optuna
import pytest
from optuna.trial import TrialState
from sb3_uav.envs import UAVAoIConfig
from sb3_uav.tuning.objective import TuningSetup
from sb3_uav.tuning.storage import make_storage
from sb3_uav.tuning.study import open_study, write_plots

WORKER = "import sys; from sb3_uav.cli.commands import main; sys.exit(main(sys.argv[1:]))"
"""A worker: `sb3-uav tune` (sb3_uav.cli.commands registers the subcommand of
sb3_uav.tuning.cli)."""

BUDGET = [
    "--algo", "ddpg", "--env-steps", "120", "--n-envs", "2", "--eval-freq", "40",
    "--eval-episodes", "3", "--sampler", "random", "--pruner", "none", "--no-plots",
    "--set", "num_uavs=2", "--set", "num_sensors=3", "--set", "episode_length=5",
]  # fmt: skip


@pytest.fixture
def fast_hyperparams(tmp_path):
    path = tmp_path / "fast.yaml"
    path.write_text("learning_starts: 40\nbatch_size: 32\nbuffer_size: 5000\ngradient_steps: 1\n")
    return path


def start_worker(tmp_path, url, study, n_trials, sampler_seed, hyperparams, *extra):
    argv = [
        "tune", *BUDGET, "--storage", url, "--study-name", study, "--n-trials", str(n_trials),
        "--sampler-seed", str(sampler_seed), "--hyperparams", str(hyperparams),
        "--log-dir", str(tmp_path / "runs"), *extra,
    ]  # fmt: skip
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    # The worker writes to its own copy of the file descriptor.
    with open(tmp_path / f"worker{sampler_seed}.log", "w") as log:
        return subprocess.Popen(
            [sys.executable, "-c", WORKER, *argv], cwd=tmp_path, env=env, stdout=log, stderr=log
        )


def wait(process, tmp_path, name, timeout=150):
    try:
        code = process.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        process.kill()
        raise
    assert code == 0, (tmp_path / name).read_text()[-3000:]


def load(url, study):
    return optuna.load_study(study_name=study, storage=make_storage(url))


def tune(tmp_path, url, study, n_trials, sampler_seed, hyperparams, *extra) -> str:
    """Run one `sb3-uav tune` call to its end; return its output."""
    worker = start_worker(tmp_path, url, study, n_trials, sampler_seed, hyperparams, *extra)
    wait(worker, tmp_path, f"worker{sampler_seed}.log")
    return (tmp_path / f"worker{sampler_seed}.log").read_text()


def kill_in_its_trial(url, study, victim) -> tuple[int, float]:
    """SIGKILL ``victim`` once it runs a trial of ``study``: ``(trial number, when)``."""
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:
        try:
            running = load(url, study).get_trials(states=(TrialState.RUNNING,))
        except KeyError:  # the study does not exist yet
            running = []
        for trial in running:
            # "hyperparams" is set once every parameter is sampled: a kill before it would
            # leave a trial with some parameters, whose retry samples the rest.
            mine = trial.user_attrs.get("worker", "").endswith(f":{victim.pid}")
            if mine and "hyperparams" in trial.user_attrs:
                victim.send_signal(signal.SIGKILL)
                assert victim.wait(timeout=10) == -signal.SIGKILL
                return trial.number, time.monotonic()
        time.sleep(0.05)
    victim.kill()
    raise AssertionError("the victim never ran a trial")


def states(url, study) -> dict[int, TrialState]:
    return {trial.number: trial.state for trial in load(url, study).get_trials()}


@pytest.mark.slow
def test_two_workers_share_one_study(tmp_path, postgres_url, fast_hyperparams):
    study = f"two-workers-{uuid.uuid4().hex[:8]}"
    workers = [
        start_worker(tmp_path, postgres_url, study, 10, seed, fast_hyperparams) for seed in (1, 2)
    ]
    for seed, worker in zip((1, 2), workers, strict=True):
        wait(worker, tmp_path, f"worker{seed}.log")
    trials = load(postgres_url, study).get_trials()
    numbers = [trial.number for trial in trials]
    assert sorted(numbers) == list(range(len(trials)))  # each number exactly once
    assert len(trials) >= 10
    assert all(trial.state == TrialState.COMPLETE for trial in trials)
    pids = {trial.user_attrs["worker"].rsplit(":", 1)[1] for trial in trials}
    assert pids == {str(worker.pid) for worker in workers}


def test_two_workers_share_one_study_smoke(tmp_path, postgres_url, fast_hyperparams):
    """The smoke version of the test above: two workers, two trials of 64 timesteps."""
    study = f"two-workers-smoke-{uuid.uuid4().hex[:8]}"
    tiny = ["--env-steps", "32", "--eval-freq", "16", "--eval-episodes", "1"]
    workers = [
        start_worker(tmp_path, postgres_url, study, 2, seed, fast_hyperparams, *tiny)
        for seed in (1, 2)
    ]
    for seed, worker in zip((1, 2), workers, strict=True):
        wait(worker, tmp_path, f"worker{seed}.log")
    trials = load(postgres_url, study).get_trials()
    assert sorted(trial.number for trial in trials) == list(range(len(trials)))
    assert len(trials) >= 2
    assert all(trial.state == TrialState.COMPLETE for trial in trials)
    # Either worker may have run every trial: each ran by one of them.
    pids = {trial.user_attrs["worker"].rsplit(":", 1)[1] for trial in trials}
    assert pids <= {str(worker.pid) for worker in workers}


@pytest.mark.slow
def test_a_killed_workers_trial_is_failed_and_retried_by_the_survivor(
    tmp_path, postgres_url, fast_hyperparams
):
    study = f"killed-{uuid.uuid4().hex[:8]}"
    # Heartbeat every second, stale after 2 s; trials of about a second (600 timesteps),
    # enough of them that the survivor starts several after the killed one turned stale.
    heartbeat = ["--heartbeat-interval", "1", "--grace-period", "2", "--env-steps", "300"]
    victim, survivor = (
        start_worker(tmp_path, postgres_url, study, 12, seed, fast_hyperparams, *heartbeat)
        for seed in (1, 2)
    )
    killed = None
    deadline = time.monotonic() + 90
    while killed is None and time.monotonic() < deadline:
        try:
            running = load(postgres_url, study).get_trials(states=(TrialState.RUNNING,))
        except KeyError:  # the study does not exist yet
            running = []
        for trial in running:
            # "hyperparams" is set once every parameter is sampled: a kill before it would
            # leave a trial with some parameters, whose retry samples the rest.
            mine = trial.user_attrs.get("worker", "").endswith(f":{victim.pid}")
            if mine and "hyperparams" in trial.user_attrs:
                victim.send_signal(signal.SIGKILL)
                killed = trial.number
                break
        time.sleep(0.05)
    assert killed is not None, "the victim never ran a trial"
    assert victim.wait(timeout=10) == -signal.SIGKILL
    wait(survivor, tmp_path, "worker2.log")
    trials = {trial.number: trial for trial in load(postgres_url, study).get_trials()}
    assert sorted(trials) == list(range(len(trials)))
    assert trials[killed].state == TrialState.FAIL
    retries = [t for t in trials.values() if t.system_attrs.get("failed_trial") == killed]
    assert len(retries) == 1
    (retry,) = retries
    assert retry.state == TrialState.COMPLETE
    assert retry.params == trials[killed].params
    assert retry.user_attrs["worker"].endswith(f":{survivor.pid}")
    # Nothing is left running or waiting: every other trial finished.
    others = [t for n, t in trials.items() if n != killed]
    assert all(t.state == TrialState.COMPLETE for t in others)


# Heartbeat every second, stale after 2 s, trials of about a second.
HEARTBEAT = ["--heartbeat-interval", "1", "--grace-period", "2", "--env-steps", "300"]


# Several worker processes and grace periods to wait out: a minute or more each on the
# 2-core machine, so in the slow suite (CI runs it).
@pytest.mark.slow
def test_a_trial_killed_as_the_study_ends_is_not_left_running(
    tmp_path, postgres_url, fast_hyperparams
):
    study = f"last-{uuid.uuid4().hex[:8]}"
    victim = start_worker(tmp_path, postgres_url, study, 1, 1, fast_hyperparams, *HEARTBEAT)
    killed, when = kill_in_its_trial(postgres_url, study, victim)
    # Another worker completes the study's one trial meanwhile; its long grace period keeps
    # it from failing the victim's trial (as when it ran before the grace period was over).
    output = tune(
        tmp_path, postgres_url, study, 1, 2, fast_hyperparams, *HEARTBEAT, "--grace-period", "600"
    )
    assert "trials: 1 complete, 1 running" in output
    time.sleep(max(0.0, when + 3 - time.monotonic()))
    # Rerunning the command: the study has its trial, but the dead worker's is failed.
    output = tune(tmp_path, postgres_url, study, 1, 3, fast_hyperparams, *HEARTBEAT)
    assert f"failed 1 stale trial(s) of dead workers (no heartbeat for over 2 s): {killed}" in (
        output
    )
    assert "not re-queued" in output
    assert "trials: 1 complete, 1 fail" in output
    assert states(postgres_url, study)[killed] == TrialState.FAIL
    assert TrialState.RUNNING not in states(postgres_url, study).values()
    assert TrialState.WAITING not in states(postgres_url, study).values()


# Several worker processes and grace periods to wait out: a minute or more each on the
# 2-core machine, so in the slow suite (CI runs it).
@pytest.mark.slow
def test_cleanup_fails_a_dead_workers_trial_and_the_next_call_retries_it(
    tmp_path, postgres_url, fast_hyperparams
):
    study = f"cleanup-{uuid.uuid4().hex[:8]}"
    victim = start_worker(tmp_path, postgres_url, study, 1, 1, fast_hyperparams, *HEARTBEAT)
    killed, when = kill_in_its_trial(postgres_url, study, victim)
    time.sleep(max(0.0, when + 3 - time.monotonic()))
    output = tune(tmp_path, postgres_url, study, 1, 2, fast_hyperparams, *HEARTBEAT, "--cleanup")
    assert (
        f"failed 1 stale trial(s) of dead workers (no heartbeat for over 2 s): {killed}; "
        "re-queued" in output
    )
    assert "trials: 1 fail, 1 waiting" in output
    assert not (tmp_path / "runs" / study / "trials.csv").exists()  # it ran and wrote nothing
    # The next call runs the re-queued trial first, with the killed trial's parameters.
    tune(tmp_path, postgres_url, study, 1, 3, fast_hyperparams, *HEARTBEAT)
    trials = {trial.number: trial for trial in load(postgres_url, study).get_trials()}
    (retry,) = [t for t in trials.values() if t.system_attrs.get("failed_trial") == killed]
    assert retry.state == TrialState.COMPLETE
    assert retry.params == trials[killed].params
    assert {t.state for t in trials.values()} == {TrialState.FAIL, TrialState.COMPLETE}


@pytest.fixture(params=["sqlite", "postgresql"])
def storage_url(request, tmp_path):
    if request.param == "sqlite":
        return f"sqlite:///{tmp_path / 'studies.db'}"
    return request.getfixturevalue("postgres_url")


@pytest.mark.parametrize(
    ("objective", "names"),
    [("single", ["held-out return"]), ("pareto", ["mean AoI", "mean energy"])],
)
def test_the_objective_values_are_named_in_the_storage_and_the_plots(
    tmp_path, storage_url, objective, names
):
    config = UAVAoIConfig(num_uavs=2, num_sensors=3, episode_length=5)
    setup = TuningSetup("ddpg", objective=objective, config=config, timesteps=40)
    study_name = f"names-{uuid.uuid4().hex[:8]}"
    study = open_study(setup, study_name, make_storage(storage_url))
    # What optuna-dashboard and the plots read: the names stored with the study.
    assert load(storage_url, study_name).metric_names == names
    if objective == "single":
        for value in (1.0, 2.0):
            study.add_trial(optuna.trial.create_trial(value=value))
        write_plots(study, tmp_path / "plots")
        html = (tmp_path / "plots" / "optimization_history.html").read_text()
        assert "held-out return" in html and "Objective Value" not in html
