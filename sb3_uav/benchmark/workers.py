"""Worker processes of ``sb3-uav benchmark --jobs K`` that stop with their parent.

A scheduler's SIGTERM reaches the parent only. :func:`workers_stop_with_this_process` passes
it on to the pool's workers and waits for them: a worker training a learner writes a checkpoint
first (:func:`sb3_uav.training.trainer.train`'s handler), as ``sb3-uav train`` does, then ends; any
other worker ends at once (a run's file is written atomically, so none is left half written).
Without it the parent exited alone and its workers wrote run files after it, breaking the
one-writer rule of a rerun (issue 30.16).

In a worker (:func:`init_worker`), SIGTERM outside :func:`run_in_worker` ends the process at
once; inside it, it raises :class:`Interrupted`, which lets the run give itself back (a grid
trial is re-queued) before the process ends by the signal, as an unhandled one would.
"""

from __future__ import annotations

import multiprocessing.connection
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from typing import Any

__all__ = ["Interrupted", "init_worker", "run_in_worker", "workers_stop_with_this_process"]

STOP_GRACE_SECONDS = 60.0
"""How long the parent waits for its workers to checkpoint and end before it kills them."""

_running = False
"""Whether this worker process is inside :func:`run_in_worker` (a run to give back)."""


class Interrupted(KeyboardInterrupt):
    """A signal stopped a benchmark (Ctrl-C: SIGINT, or SIGTERM).

    :param signum: the signal.
    """

    def __init__(self, signum: int) -> None:
        self.signum = int(signum)
        super().__init__(signal.Signals(self.signum).name)


def _end_by(signum: int) -> None:
    """End this process by ``signum`` with its default action (what an unhandled one does)."""
    sys.stdout.flush()
    sys.stderr.flush()
    signal.signal(signum, signal.SIG_DFL)
    os.kill(os.getpid(), signum)


def _on_sigterm_in_worker(signum: int, frame: Any) -> None:
    if not _running:
        _end_by(signum)
    raise Interrupted(signum)


def init_worker() -> None:
    """Install a worker's SIGTERM handler (a pool's initializer calls it)."""
    signal.signal(signal.SIGTERM, _on_sigterm_in_worker)


def run_in_worker(function: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
    """``function(*args, **kwargs)`` in a pool's worker; a signal that interrupts it (a
    :class:`KeyboardInterrupt` with a ``signum``: train's after its checkpoint, or
    :class:`Interrupted`) ends this process by that signal, so that it takes no other run."""
    global _running
    _running = True
    try:
        return function(*args, **kwargs)
    except KeyboardInterrupt as interrupt:
        _end_by(getattr(interrupt, "signum", signal.SIGINT))
        raise
    finally:
        _running = False


@contextmanager
def workers_stop_with_this_process(
    pool: ProcessPoolExecutor, grace: float = STOP_GRACE_SECONDS
) -> Iterator[None]:
    """SIGTERM to this process, inside: raise :class:`Interrupted` here; a KeyboardInterrupt
    (Ctrl-C, or that) cancels the queued runs, sends the workers the signal (Ctrl-C reached
    them already) and waits up to ``grace`` seconds for them to end, then kills the rest,
    before it goes on. The previous SIGTERM handler is restored after.

    :param pool: the workers (a spawned ``ProcessPoolExecutor``).
    :param grace: the seconds the workers have to checkpoint and end.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def request(signum: int, frame: Any) -> None:
        raise Interrupted(signum)

    previous = signal.signal(signal.SIGTERM, request)
    try:
        yield
    except KeyboardInterrupt as interrupt:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)  # a second one: still stop cleanly
        stop_workers(pool, getattr(interrupt, "signum", signal.SIGINT), grace)
        raise
    finally:
        signal.signal(signal.SIGTERM, previous if previous is not None else signal.SIG_DFL)


def stop_workers(pool: ProcessPoolExecutor, signum: int, grace: float) -> None:
    """Cancel ``pool``'s queued runs, pass ``signum`` on to its live workers (not SIGINT: a
    terminal's Ctrl-C reached them too), wait up to ``grace`` seconds for them to end, kill
    those left and wait for them."""
    # The worker processes: ProcessPoolExecutor keeps them in _processes ({pid: process}).
    processes = [p for p in (getattr(pool, "_processes", None) or {}).values() if p.is_alive()]
    pool.shutdown(wait=False, cancel_futures=True)
    if signum != signal.SIGINT:
        for process in processes:
            try:
                os.kill(process.pid, signum)
            except ProcessLookupError:
                pass  # it has ended already
    # A process's sentinel is ready once it has ended (the pool's thread may have reaped it).
    left = _wait_for_all(processes, grace)
    for process in left:
        process.kill()
    _wait_for_all(left, 10.0)


def _wait_for_all(processes: list[Any], timeout: float) -> list[Any]:
    """Wait up to ``timeout`` seconds for every process of ``processes`` to end; return those
    still running."""
    deadline = time.monotonic() + timeout
    running = list(processes)
    while running and (remaining := deadline - time.monotonic()) > 0:
        ended = multiprocessing.connection.wait([p.sentinel for p in running], remaining)
        running = [p for p in running if p.sentinel not in ended]
    return running
