"""Two `sb3-uav benchmark --storage` workers on one grid in a real PostgreSQL server, one of
them SIGKILLed in the middle of a run: the survivor redoes that run, every grid point is
complete exactly once and nothing is left running or waiting.

Needs SB3_UAV_TEST_POSTGRES_URL (the ``postgres_url`` fixture of conftest.py).
"""

from __future__ import annotations

import csv
import signal
import subprocess
import sys
import time
import uuid
from collections import Counter

import pytest
import yaml
from conftest import TINY_PRESET

WORKER = "import sys; from sb3_uav.cli.commands import main; sys.exit(main(sys.argv[1:]))"

# Two learners whose runs take a few seconds (long enough to be killed in one) and four
# heuristic runs, in the tiny scenario of tests/test_benchmark.py.
GRID = {
    **TINY_PRESET,
    "description": "two-worker grid",
    "learners": ["ddpg"],
    "env_steps": 400,
    "eval_episodes": 3,
    "curve_every_env_steps": 200,
}


def start_worker(tmp_path, url, study, name):
    preset = tmp_path / "grid.yaml"
    preset.write_text(yaml.safe_dump(GRID))
    argv = [
        "benchmark", "--preset", str(preset), "--storage", url, "--study-name", study,
        "--out", str(tmp_path / name), "--no-progress",
        # Heartbeat every second, a run without one for 3 s is dead.
        "--heartbeat-interval", "1", "--grace-period", "3",
    ]  # fmt: skip
    with open(tmp_path / f"{name}.log", "w") as log:
        return subprocess.Popen(
            [sys.executable, "-c", WORKER, *argv], cwd=tmp_path, stdout=log, stderr=log
        )


@pytest.mark.slow
def test_two_workers_one_killed_every_grid_point_done_once(tmp_path, postgres_url):
    import optuna
    from optuna.trial import TrialState
    from sb3_uav.tuning.storage import make_storage

    study_name = f"grid-{uuid.uuid4().hex[:8]}"

    def trials():
        storage = make_storage(postgres_url)
        return optuna.load_study(study_name=study_name, storage=storage).get_trials()

    victim = start_worker(tmp_path, postgres_url, study_name, "victim")
    survivor = start_worker(tmp_path, postgres_url, study_name, "survivor")
    killed = None
    deadline = time.monotonic() + 120
    while killed is None and time.monotonic() < deadline:
        try:
            running = [t for t in trials() if t.state == TrialState.RUNNING]
        except KeyError:  # the study does not exist yet
            running = []
        for trial in running:
            # A learner run of the victim, a moment after it started training.
            mine = trial.user_attrs.get("worker", "").endswith(f":{victim.pid}")
            if mine and trial.params["run"].startswith("ddpg"):
                time.sleep(0.5)
                victim.send_signal(signal.SIGKILL)
                killed = trial
                break
        time.sleep(0.05)
    if killed is None:
        victim.kill()
        survivor.kill()
        pytest.fail("the victim never ran a learner")
    assert victim.wait(timeout=10) == -signal.SIGKILL
    assert survivor.wait(timeout=300) == 0, (tmp_path / "survivor.log").read_text()[-3000:]
    log = (tmp_path / "survivor.log").read_text()
    assert "re-queued the runs of dead workers" in log

    final = {t.number: t for t in trials()}
    assert trials() and not [
        t for t in final.values() if t.state in (TrialState.RUNNING, TrialState.WAITING)
    ]
    complete = Counter(t.params["run"] for t in final.values() if t.state == TrialState.COMPLETE)
    names = {"ddpg_lam0_seed0", "ddpg_lam0.5_seed0"} | {
        f"{m}_lam{w}_seed0" for m in ("greedy", "random") for w in ("0", "0.5")
    }
    assert complete == Counter({name: 1 for name in names})
    assert final[killed.number].state == TrialState.FAIL
    (retry,) = [t for t in final.values() if t.system_attrs.get("failed_trial") == killed.number]
    assert retry.state == TrialState.COMPLETE and retry.params == killed.params
    assert retry.user_attrs["worker"].endswith(f":{survivor.pid}")
    assert retry.user_attrs["record"]["name"] == killed.params["run"]
    # The survivor's tables hold the whole grid, the victim's runs included.
    with open(tmp_path / "survivor" / "results.csv", newline="") as handle:
        assert {row["method"] for row in csv.DictReader(handle)} == {"ddpg", "greedy", "random"}
    with open(tmp_path / "survivor" / "results.csv", newline="") as handle:
        assert len(list(csv.DictReader(handle))) == len(names)
