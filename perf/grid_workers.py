"""Two `sb3-uav benchmark --storage` workers on one grid, one SIGKILLed during a CADTC run.

Checks on a real storage (a PostgreSQL server, or a SQLite file) that the survivor redoes the
killed run and that every grid point ends complete once; prints the trials. Each worker writes
into its own folder, as on two machines::

    python perf/grid_workers.py --storage postgresql://USER:PASSWORD@HOST/DB
    python perf/grid_workers.py --storage sqlite:///grid.db --out grid-demo

The grid is the quick preset shrunk to lambda 0.5, seeds 0 and 1, CADTC and DDPG for
``--episodes`` episodes and the auction and greedy heuristics: 8 runs. Heartbeat every 5 s,
a run without one for 15 s is dead.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
import uuid
from collections import Counter
from pathlib import Path

WORKER = "import sys; from sb3_uav.cli.commands import main; sys.exit(main(sys.argv[1:]))"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--storage", required=True, help="sqlite:///FILE.db or postgresql://...")
    parser.add_argument("--out", type=Path, default=Path("grid-workers"), help="worker folders")
    parser.add_argument("--episodes", type=int, default=80, help="episodes per learner run")
    parser.add_argument("--kill-after", type=float, default=20.0, help="seconds into a CADTC run")
    args = parser.parse_args()

    import optuna
    from optuna.trial import TrialState
    from sb3_uav.tuning.storage import make_storage

    study_name = f"grid-workers-{uuid.uuid4().hex[:8]}"
    grid = [
        "benchmark", "--preset", "quick", "--episodes", str(args.episodes), "--aoi-weights",
        "0.5", "--seeds", "0", "1", "--learners", "cadtc", "ddpg", "--heuristics", "auction",
        "greedy", "--storage", args.storage, "--study-name", study_name,
        "--heartbeat-interval", "5", "--grace-period", "15", "--no-progress",
    ]  # fmt: skip
    args.out.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    workers = {}
    for name in ("A", "B"):
        log = open(args.out / f"worker{name}.log", "w")
        command = [sys.executable, "-c", WORKER, *grid, "--out", str(args.out / f"host{name}")]
        workers[name] = subprocess.Popen(command, stdout=log, stderr=log, env=env)
        time.sleep(1.0)
    victim, survivor = workers["A"], workers["B"]
    start = time.monotonic()

    def trials():
        return optuna.load_study(
            study_name=study_name, storage=make_storage(args.storage)
        ).get_trials()

    killed = None
    while killed is None:
        if victim.poll() is not None:
            survivor.kill()
            raise SystemExit("worker A ended before it ran a CADTC run")
        try:
            running = [t for t in trials() if t.state == TrialState.RUNNING]
        except KeyError:
            running = []
        for trial in running:
            mine = trial.user_attrs.get("worker", "").endswith(f":{victim.pid}")
            if mine and trial.params.get("run", "").startswith("cadtc"):
                time.sleep(args.kill_after)
                victim.send_signal(signal.SIGKILL)
                killed = trial
                print(f"{time.monotonic() - start:5.0f} s: SIGKILL worker A (pid {victim.pid}) "
                      f"in trial {trial.number} ({trial.params['run']})")  # fmt: skip
                break
        time.sleep(0.5)
    victim.wait()
    code = survivor.wait()
    print(f"{time.monotonic() - start:5.0f} s: worker B (pid {survivor.pid}) exited {code}")
    final = trials()
    print(f"{'trial':>5}  {'state':8}  {'run':22}  {'worker':14}  {'retry of':8}  return  wall s")
    for t in final:
        value = "" if t.value is None else f"{t.value:.1f}"
        wall = t.user_attrs.get("wall_seconds")
        retry_of = t.system_attrs.get("failed_trial", "")
        print(
            f"{t.number:5d}  {t.state.name:8}  {t.params.get('run', ''):22}  "
            f"{t.user_attrs.get('worker', ''):14}  {retry_of!s:8}  "
            f"{value:>6}  {'' if wall is None else f'{wall:.1f}':>6}"
        )
    complete = Counter(t.params["run"] for t in final if t.state == TrialState.COMPLETE)
    left = [t.number for t in final if t.state in (TrialState.RUNNING, TrialState.WAITING)]
    once = len(complete) == 8 and set(complete.values()) == {1}
    print(f"every grid point complete exactly once: {once}; left running or waiting: {left}")
    return 0 if code == 0 and once and not left else 1


if __name__ == "__main__":
    raise SystemExit(main())
