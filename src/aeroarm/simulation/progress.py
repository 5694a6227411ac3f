"""A progress line for a long run: simulated time over the duration, real-time factor and time left.

Written on a stream of its own (``aeroarm run``: stderr, never stdout or the run's files), from the
``on_rows`` hook of :func:`~aeroarm.simulation.loop.simulate`; it reads the wall clock only, so the
run's results do not depend on it. On a terminal the line is rewritten in place and erased at the
end; on any other stream (``aeroarm run --progress 2> file``) each update is a line of its own.
"""

from __future__ import annotations

import math
import time
from typing import Callable, TextIO

#: Fewest seconds of wall time between two updates of the line: on a terminal (at most four a second),
#: and on another stream, where each update is a line of its own.
PROGRESS_INTERVAL_S = 0.25
PROGRESS_INTERVAL_FILE_S = 1.0
#: Simulated time [s] between two calls of the hook that feeds the line (the loop's ``rows_every`` is
#: set from it and the log rate), so that a run with a slow log rate updates its line too.
PROGRESS_SIM_STEP_S = 0.1


def rows_every_for(log_rate: float, default: int = 256) -> int:
    """Logged rows between two calls of ``on_rows`` for a progress line: about every
    :data:`PROGRESS_SIM_STEP_S` of simulated time, never more rows than ``default``."""
    return max(1, min(default, int(round(PROGRESS_SIM_STEP_S * log_rate))))


def is_terminal(stream) -> bool:
    """``stream`` is a terminal (False for no stream, a closed one, or one without ``isatty``)."""
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


def _clock_text(seconds: float) -> str:
    """``42 s``, ``3:05`` (min:s) or ``1:02:05`` (h:min:s)."""
    s = int(round(seconds))
    if s < 60:
        return f"{s} s"
    h, rest = divmod(s, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


class StatusLine:
    """A status line on ``self.stream``: rewritten in place on a terminal (``self.tty``), a line of its own
    otherwise; a stream that closes ends it quietly (what is being done goes on without its line)."""

    stream: TextIO | None = None
    tty: bool = False
    _shown: bool = False

    def _write(self, line: str) -> None:
        try:
            if self.tty:
                self.stream.write(f"\r{line}\033[K")
                self._shown = True
            else:
                self.stream.write(line + "\n")
            self.stream.flush()
        except (OSError, ValueError):  # the stream closed or gone
            self.stream = None

    def _erase(self) -> None:
        """Take the line off a terminal."""
        if self._shown and self.stream is not None:
            try:
                self.stream.write("\r\033[K")
                self.stream.flush()
            except (OSError, ValueError):
                pass
        self._shown = False


class ProgressLine(StatusLine):
    """``aeroarm: run t = 12.30 / 30.00 s (41 %), real-time factor 1.52, ETA 12 s`` on ``stream``.

    :meth:`start` when the run starts (the wall clock starts then), :meth:`on_rows` as the loop's hook
    (or :meth:`update` with the simulated time [s]), :meth:`close` at the end however the run ends.
    """

    def __init__(self, duration: float, stream: TextIO, *, interval: float | None = None,
                 clock: Callable[[], float] = time.monotonic):
        self.duration = float(duration)  # s, simulated
        self.stream = stream
        self.clock = clock
        self.tty = is_terminal(stream)
        # s, wall
        self.interval = interval if interval is not None else (
            PROGRESS_INTERVAL_S if self.tty else PROGRESS_INTERVAL_FILE_S)
        self._t0: float | None = None
        self._first: tuple[float, float] | None = None  # (simulated, wall) time [s] of the first update
        self._last = -math.inf
        self._shown = False  # a line is on the terminal (to erase at the end)

    def start(self) -> None:
        self._t0 = self.clock()

    def text(self, t: float, dt_sim: float, dt_wall: float) -> str:
        """The line at simulated time ``t`` [s], the run having advanced ``dt_sim`` [s] of simulated time
        in ``dt_wall`` [s] of wall time (the real-time factor and the ETA are measured over those)."""
        frac = t / self.duration if self.duration > 0 else 1.0
        head = f"aeroarm: run t = {t:.2f} / {self.duration:.2f} s ({100 * frac:.0f} %)"
        if dt_sim <= 0 or dt_wall <= 0:
            return f"{head}, real-time factor --, ETA --"
        rtf = dt_sim / dt_wall  # simulated seconds per wall second
        return f"{head}, real-time factor {rtf:.3g}, ETA {_clock_text(max(0.0, self.duration - t) / rtf)}"

    def update(self, t: float) -> None:
        if self.stream is None:
            return
        now = self.clock()
        if self._t0 is None:
            self._t0 = now
        if now - self._last < self.interval:
            return
        self._last = now
        # Measured from the first update once there is one: the steps before it include one-time work
        # (kernels compiled or loaded at the first step) that the rest of the run does not repeat.
        if self._first is None or t <= self._first[0] or now <= self._first[1]:
            line = self.text(t, t, now - self._t0)
            if self._first is None:
                self._first = (t, now)
        else:
            line = self.text(t, t - self._first[0], now - self._first[1])
        self._write(line)

    def on_rows(self, names: list[str], rows) -> None:
        """The ``on_rows`` hook of :func:`~aeroarm.simulation.loop.simulate` (column ``t`` first)."""
        if len(rows):
            self.update(float(rows[-1, 0]))

    def close(self) -> None:
        """Erase the line from a terminal (the run's own report follows on stdout)."""
        self._erase()
