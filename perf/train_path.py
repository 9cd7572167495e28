"""Count the moves on the path from ``train(run)`` to SB3's ``learn``: how many times the call
chain passes from one sb3_uav module to another before training starts (issue 32, point 9).

How it counts: ``sys.setprofile`` sees every Python call. Each call of a function defined in
an ``sb3_uav`` module (the envs and tuning included) is one step of the path, named by its
module; a **move** is a step whose module differs from the step before it. Calls into other
libraries (SB3, torch, yaml) are not steps: a move is a hand-off between our own modules,
which a reader follows file by file. Counting stops at the first call of a ``learn`` method
(SB3's, or a learner's own). Module-level code run at import is left out: the modules are
imported before the trace starts.

Two paths are counted, each on a small DDPG run of the paper setting in a temporary folder
(the run is built before the trace starts):

- ``fresh``: ``train(run)`` of a new run;
- ``resume``: ``train(run, resume=True)`` of the same run with twice the budget, from the
  checkpoint the first run left.

Each tree is counted in its own subprocess that imports ``sb3_uav`` from it: this one, and
with ``--base COMMIT`` a git worktree of that commit too (made in a temporary folder), side by
side. The modules of ``envs`` and ``tuning`` count as ours at commits where they sat beside
``sb3_uav``.

    OMP_NUM_THREADS=1 python perf/train_path.py                   # this tree's counts
    OMP_NUM_THREADS=1 python perf/train_path.py --base 0c91005    # and the commit's
    OMP_NUM_THREADS=1 python perf/train_path.py --modules         # each path's modules
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import subprocess
import sys
import tempfile
import types
from collections.abc import Callable
from pathlib import Path
from typing import Any

TREE = Path(__file__).resolve().parents[1]
OUR_PACKAGES = ("sb3_uav",)
# Where train, TrainingRun and the scenario's config live: this tree's modules first, then
# those of the commits before the package was grouped by role (issue 32, point 3).
LOCATIONS = {
    "train": ("sb3_uav.training.trainer", "sb3_uav.training"),
    "TrainingRun": ("sb3_uav.training.run", "sb3_uav.run"),
    "UAVAoIConfig": ("sb3_uav.envs.config", "envs.config"),
}


class PathTracer:
    """A ``sys.setprofile`` hook recording the sb3_uav module of each call until ``learn``."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, str]] = []
        """(module, function) of each sb3_uav call, in order."""
        self.reached_learn = False

    def __call__(self, frame: types.FrameType, event: str, arg: Any) -> None:
        if event != "call" or self.reached_learn:
            return
        if frame.f_code.co_name == "learn":
            self.reached_learn = True
            return
        module = frame.f_globals.get("__name__", "")
        if module.split(".")[0] in OUR_PACKAGES:
            self.calls.append((module, frame.f_code.co_name))

    def moves(self) -> list[str]:
        """The path as ``module: function function ...``, one entry per stay in a module
        (repeats in a row collapsed): each entry after the first is one move."""
        path: list[tuple[str, list[str]]] = []
        for module, function in self.calls:
            if not path or path[-1][0] != module:
                path.append((module, []))
            if function not in path[-1][1]:
                path[-1][1].append(function)
        return [f"{module}: {' '.join(functions)}" for module, functions in path]


def trace(call: Callable[[], object]) -> PathTracer:
    """Run ``call`` under a :class:`PathTracer`; the tracer stops recording at ``learn``."""
    tracer = PathTracer()
    sys.setprofile(tracer)
    try:
        call()
    finally:
        sys.setprofile(None)
    if not tracer.reached_learn:
        raise RuntimeError("the traced call never reached learn: nothing was trained")
    return tracer


def locate(name: str) -> Any:
    """``name`` from the first of its :data:`LOCATIONS` the imported tree has."""
    for module in LOCATIONS[name]:
        try:
            found = importlib.import_module(module)
        except ModuleNotFoundError:
            continue
        if hasattr(found, name):
            return getattr(found, name)
    raise ImportError(f"no {name} in {LOCATIONS[name]}")


def small_run(out: Path, env_steps: int) -> Any:
    """A DDPG run of a few rollouts with checkpoints and evaluations, so that a resume has a
    checkpoint and a best model to read."""
    return locate("TrainingRun")(
        algo="ddpg",
        config=locate("UAVAoIConfig")(),
        out=out,
        env_steps=env_steps,
        n_envs=4,
        seed=0,
        checkpoint_freq=100,
        eval_freq=100,
        eval_episodes=2,
        hyperparams={"learning_starts": 50},
    )


def count_this_tree() -> dict[str, list[str]]:
    """Each path (:meth:`PathTracer.moves`) in the imported tree."""
    train = locate("train")
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "ddpg"
        # The runs are built before the trace: the path starts at train(run).
        first, longer = small_run(out, 200), small_run(out, 400)
        fresh = trace(lambda: train(first, progress_bar=False))
        resumed = trace(lambda: train(longer, resume=True, progress_bar=False))
    return {"fresh": fresh.moves(), "resume": resumed.moves()}


def count_in(tree: Path) -> dict[str, list[str]]:
    """:func:`count_this_tree` in a subprocess that imports ``sb3_uav`` from ``tree``."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    done = subprocess.run(
        [sys.executable, str(Path(__file__).resolve()), "--child"],
        cwd=tree,
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode != 0:
        raise RuntimeError(f"counting in {tree} failed:\n{done.stderr[-2000:]}")
    return json.loads(done.stdout.splitlines()[-1])


def base_tree(commit: str, folder: Path) -> Path:
    """A worktree of ``commit`` in ``folder``, its ``envs/`` and ``tuning/`` linked in as
    ``sb3_uav/envs`` and ``sb3_uav/tuning``: what pyproject.toml's ``package-dir`` maps them
    to on install. Without the links ``sb3_uav.envs`` would come from the installed tree."""
    path = folder / commit
    subprocess.run(
        ["git", "-C", str(TREE), "worktree", "add", "--detach", str(path), commit],
        check=True,
        capture_output=True,
    )
    for package in ("envs", "tuning"):
        link = path / "sb3_uav" / package
        if (path / package).is_dir() and not link.exists():
            link.symlink_to(path / package, target_is_directory=True)
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--base", metavar="COMMIT", help="count this commit's tree too")
    parser.add_argument("--modules", action="store_true", help="print each path's modules")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        print(json.dumps(count_this_tree()))
        return 0
    trees = {"this tree": count_in(TREE)}
    if args.base:
        with tempfile.TemporaryDirectory() as folder:
            worktree = base_tree(args.base, Path(folder))
            try:
                trees[args.base] = count_in(worktree)
            finally:
                subprocess.run(
                    ["git", "-C", str(TREE), "worktree", "remove", "--force", str(worktree)],
                    check=False,
                    capture_output=True,
                )
    print("| tree | path | moves | modules |")
    print("|---|---|---:|---:|")
    for label, paths in trees.items():
        for kind, path in paths.items():
            modules = {entry.split(":")[0] for entry in path}
            print(f"| {label} | {kind} | {len(path) - 1} | {len(modules)} |")
    if args.base:
        for kind in ("fresh", "resume"):
            before, after = len(trees[args.base][kind]) - 1, len(trees["this tree"][kind]) - 1
            print(f"{kind}: {after} moves against {before}, {after / before:.2f}x")
    if args.modules:
        for label, paths in trees.items():
            for kind, path in paths.items():
                print(f"\n{label}, {kind}:")
                for entry in path:
                    print(f"  {entry}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
