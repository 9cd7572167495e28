"""Fixtures shared by the test files.

Collection imports every test module, so none imports torch, Stable-Baselines3, Optuna,
matplotlib or nbclient at module level where a test can import it itself: ``pytest -q
--collect-only`` and ``pytest -m slow`` pay for what they run, not for every module.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import pytest

# Tiny networks on a shared 2-core machine: one torch thread is several times faster than
# two. Set before anything imports torch (it reads the variable once), and inherited by the
# subprocesses the tests start; an explicit setting of the caller wins.
os.environ.setdefault("OMP_NUM_THREADS", "1")

TINY_PRESET = {
    "base": "quick",
    "description": "tiny test preset",
    "learners": ["ddpg", "maddpg"],
    "heuristics": ["greedy", "random"],
    "aoi_weights": [0, 0.5],
    "seeds": [0],
    "env_steps": 60,
    "n_envs": 1,
    "learning_starts_env_steps": 20,
    "eval_episodes": 4,
    "curve_every_env_steps": 30,
    "curve_episodes": 2,
    "tensorboard": False,
    "scenario": {"num_uavs": 2, "num_sensors": 3, "episode_length": 10},
    "hyperparams": {
        "common": {
            "batch_size": 16,
            "buffer_size": 1000,
            "gradient_steps": 1,
            "policy_kwargs": {"net_arch": [16]},
        }
    },
}
"""A benchmark preset of seconds (2 UAVs, 3 SNs, 10 slots), for the benchmark tests to vary
(``from conftest import TINY_PRESET``)."""


def usage_error(capsys, argv: list[str]) -> str:
    """Run ``sb3-uav argv``, expecting a usage error (exit 2) of one line and no traceback;
    return that line (the tests of one-line errors share it)."""
    from sb3_uav.cli import commands as cli

    with pytest.raises(SystemExit) as exit_info:
        cli.main(argv)
    assert exit_info.value.code == 2
    error = capsys.readouterr().err
    assert "Traceback" not in error
    (line,) = [line for line in error.splitlines() if "error:" in line]
    return line


def _scalar_tags(log_dir: Path) -> set[str]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    tags: set[str] = set()
    for events in Path(log_dir).rglob("events.out.tfevents.*"):
        accumulator = EventAccumulator(str(events))
        accumulator.Reload()
        tags.update(accumulator.Tags()["scalars"])
    return tags


@pytest.fixture
def scalar_tags() -> Callable[[Path], set[str]]:
    """``scalar_tags(log_dir)``: every TensorBoard scalar tag written under ``log_dir``."""
    return _scalar_tags


@pytest.fixture
def postgres_url() -> str:
    """SB3_UAV_TEST_POSTGRES_URL, a PostgreSQL database the tests may write to (``.ci/run``
    starts a throw-away server with ``.ci/postgres.sh``): the test skips without it, except
    under CI, where it fails (CI must run it)."""
    url = os.environ.get("SB3_UAV_TEST_POSTGRES_URL")
    if url:
        return url
    if os.environ.get("CI"):
        pytest.fail("CI must set SB3_UAV_TEST_POSTGRES_URL (.ci/run starts .ci/postgres.sh)")
    pytest.skip('SB3_UAV_TEST_POSTGRES_URL is unset: eval "$(bash .ci/postgres.sh start)"')
