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

from tuning.storage import make_storage

URL = os.environ.get("SB3_UAV_TEST_POSTGRES_URL")

WORKER = "import sys, tuning.cli; from sb3_uav.cli import main; sys.exit(main(sys.argv[1:]))"
"""A worker: `sb3-uav tune` with the tune subcommand registered by importing tuning.cli."""

BUDGET = [
    "--algo", "ddpg", "--timesteps", "240", "--n-envs", "2", "--eval-freq", "80",
    "--eval-episodes", "3", "--sampler", "random", "--pruner", "none", "--no-plots",
    "--set", "num_uavs=2", "--set", "num_sensors=3", "--set", "episode_length=5",
]  # fmt: skip


@pytest.fixture
def postgres_url() -> str:
    if URL:
        return URL
    if os.environ.get("CI"):
        pytest.fail("CI must set SB3_UAV_TEST_POSTGRES_URL (.ci/run starts .ci/postgres.sh)")
    pytest.skip('SB3_UAV_TEST_POSTGRES_URL is unset: eval "$(bash .ci/postgres.sh start)"')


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


def test_a_killed_workers_trial_is_failed_and_retried_by_the_survivor(
    tmp_path, postgres_url, fast_hyperparams
):
    study = f"killed-{uuid.uuid4().hex[:8]}"
    # Heartbeat every second, stale after 2 s; trials of about a second (600 timesteps),
    # enough of them that the survivor starts several after the killed one turned stale.
    heartbeat = ["--heartbeat-interval", "1", "--grace-period", "2", "--timesteps", "600"]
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
            if trial.user_attrs.get("worker", "").endswith(f":{victim.pid}"):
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
