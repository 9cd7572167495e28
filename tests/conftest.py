"""Fixtures shared by the test files."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator


def _scalar_tags(log_dir: Path) -> set[str]:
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
