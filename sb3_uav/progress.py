"""Progress bars that do not flood a log: a tqdm bar on a terminal, a few plain lines elsewhere.

A tqdm bar redraws itself with carriage returns, many times a second; written to a file or a
pipe (a batch job's log, a captured run) each redraw is kept, and a 1,000-step run printed 137
of them. :func:`progress` gives the usual bar when stderr is a terminal and a
:class:`LineProgress` otherwise: one plain line at the start and at each quarter of the total.
"""

from __future__ import annotations

import sys
from typing import Any

from tqdm import tqdm

LINES_PER_BAR = 4
"""Lines a :class:`LineProgress` prints after its first one: at each quarter of the total."""


PLAIN_FORMAT = "{desc}: {percentage:3.0f}% {n_fmt}/{total_fmt} [{elapsed}<{remaining}, {rate_fmt}]"
"""A :class:`LineProgress` line: ``evaluate:  50% 12/25 [00:01<00:01, 9.5slot/s]``."""


class LineProgress(tqdm):
    """A tqdm bar that prints whole lines: its first state, one line each time another quarter
    of the total is done, and its last state at close (and no carriage return ever)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self._quarter = -1
        self._printed_n: float | None = None
        # leave=False: tqdm then writes no empty line of its own at close.
        kwargs["leave"] = False
        # A plain line: no bar drawn in block characters.
        kwargs.setdefault("bar_format", PLAIN_FORMAT)
        kwargs["unit_scale"] = False
        super().__init__(*args, **kwargs)

    def display(self, msg: str | None = None, pos: int | None = None) -> bool:
        if msg == "":
            # tqdm clearing the bar at close: close has printed the last line.
            return False
        quarter = int(LINES_PER_BAR * self.n / self.total) if self.total else 0
        if quarter > self._quarter:
            self._quarter = quarter
            self._print_line()
        return True

    def _print_line(self) -> None:
        self._printed_n = self.n
        self.fp.write(self.format_meter(**self.format_dict) + "\n")
        self.fp.flush()

    def clear(self, nolock: bool = False) -> None:
        """Nothing to clear: a line, once printed, stays (``tqdm.write`` clears bars first)."""

    def close(self) -> None:
        if not self.disable and self._printed_n != self.n:
            self._print_line()
        super().close()


def stderr_is_terminal() -> bool:
    """Whether stderr (where the bars go) is a terminal."""
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False


def progress(*args: Any, **kwargs: Any) -> tqdm:
    """A tqdm bar (the arguments of ``tqdm``) on a terminal; a :class:`LineProgress` when
    stderr is a file or a pipe."""
    return (tqdm if stderr_is_terminal() else LineProgress)(*args, **kwargs)
