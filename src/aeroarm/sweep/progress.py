"""The progress of a sweep on stderr: runs done, runs per second, time left.

On a terminal one line rewritten in place (at most four times a second) and erased at the end; on any
other stream a plain line every :data:`PLAIN_INTERVAL_S` seconds and one at the end. It reads the wall
clock only: the results do not depend on it.
"""

from __future__ import annotations

import math
import time
from typing import Callable, TextIO

from ..simulation.progress import PROGRESS_INTERVAL_S, StatusLine, _clock_text, is_terminal

#: Seconds between two plain lines (stderr not a terminal).
PLAIN_INTERVAL_S = 10.0


class SweepProgress(StatusLine):
    """``aeroarm: sweep 1200 / 6000 runs (20 %), 18.2 runs/s, ETA 4:24``.

    ``total`` runs, ``done`` of them already recorded (a resume); the rate counts this process's runs.
    """

    def __init__(self, total: int, done: int, stream: TextIO | None, *, interval: float | None = None,
                 clock: Callable[[], float] = time.monotonic):
        self.total, self.done, self.start_done = int(total), int(done), int(done)
        self.stream = stream
        self.clock = clock
        self.tty = is_terminal(stream)
        self.interval = interval if interval is not None else (PROGRESS_INTERVAL_S if self.tty else PLAIN_INTERVAL_S)
        self.t0 = clock()
        self._last = -math.inf
        self._shown = False
        self._written = -1  # runs done at the last line written

    def text(self, now: float) -> str:
        frac = self.done / self.total if self.total else 1.0
        head = f"aeroarm: sweep {self.done} / {self.total} runs ({100 * frac:.0f} %)"
        ran, dt = self.done - self.start_done, now - self.t0
        if ran <= 0 or dt <= 0:
            return f"{head}, -- runs/s, ETA --"
        rate = ran / dt
        return f"{head}, {rate:.3g} runs/s, ETA {_clock_text((self.total - self.done) / rate)}"

    def update(self, n: int = 1) -> None:
        self.done += int(n)
        now = self.clock()
        if self.stream is None or (now - self._last < self.interval and self.done < self.total):
            return
        self._last = now
        self._written = self.done
        self._write(self.text(now))

    def close(self) -> None:
        """Erase the line from a terminal; on another stream, a last line if runs finished since the last one."""
        if not self.tty and self.stream is not None and self._written not in (-1, self.done):
            self._write(self.text(self.clock()))
        self._erase()
