"""A run folder (``log.parquet``, ``scenario.yaml``, ``summary.json``) written as one unit.

The run is written into a sibling folder ``OUT.partial`` and renamed to ``OUT`` only when its three
files are final, so ``OUT`` always holds one whole run (an earlier one, or the new one), never the
new log beside an old summary. While the run goes, ``OUT.partial`` holds the resolved scenario, the
log up to the last flush and a summary with status ``incomplete``; a run killed outright (SIGKILL,
power loss) leaves it so, readable, until the next run into ``OUT`` replaces it.

A lock file ``.OUT.lock`` beside the folder, held (``flock``) by the process that writes the run,
refuses a second run into ``OUT`` while the first goes; the kernel releases it when that process ends,
however it ends.
"""

from __future__ import annotations

import errno
import math
import fcntl
import os
import shutil
import signal
import time
from pathlib import Path

import numpy as np

from ..config import atomic_write_text, check_output_dir
from ..errors import ConfigError
from .result import INCOMPLETE, SimResult, write_summary

RUN_FILES = ("log.parquet", "scenario.yaml", "summary.json")
PARTIAL_SUFFIX = ".partial"

#: The log is rewritten into ``OUT.partial`` at most every this many seconds of wall time ...
FLUSH_INTERVAL_S = 2.0
#: ... and no sooner than this many times its own last cost after the last one: flushing takes at
#: most ~2 % of the run's time (each flush rewrites the whole log so far; see :meth:`RunFolderWriter.streamer`).
FLUSH_COST_RATIO = 50.0


class FolderLock:
    """A lock file held with ``flock`` while a process writes a folder (released however the process ends):
    a second writer is refused with a ConfigError naming ``field`` and the holder's pid.

    The file is removed by its holder at the end; a process that opened it just before then locks a file
    no longer in place, so the lock counts only when the open file is still the one at the path."""

    def __init__(self, path: Path, field: str, shown: str, what: str = "a folder no other run is writing"):
        self.path, self.field, self.shown, self.what = Path(path), field, shown, what
        self._fd: int | None = None

    def acquire(self) -> None:
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                os.close(fd)
                if exc.errno not in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                    raise
                raise ConfigError(self.field, self.shown, f"{self.what} (in use by process {self._holder()}; "
                                                          f"lock {self.path.name})") from None
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                os.ftruncate(fd, 0)
                os.write(fd, f"{os.getpid()}\n".encode())
                self._fd = fd
                return
            os.close(fd)

    def _holder(self) -> str:
        try:
            return self.path.read_text().strip() or "unknown"
        except OSError:
            return "unknown"

    def release(self) -> None:
        if self._fd is None:
            return
        try:
            os.unlink(self.path)
        except FileNotFoundError:
            pass
        os.close(self._fd)  # releases the flock
        self._fd = None

    def __enter__(self) -> "FolderLock":
        self.acquire()
        return self

    def __exit__(self, *exc) -> None:
        self.release()


class RunFolderWriter:
    """Writes one run into ``out`` as a unit (see the module docstring). Use as a context manager:
    ``__enter__`` checks ``out``, takes the lock and creates ``OUT.partial``; :meth:`commit` writes
    the final files and renames the folder into place; leaving the ``with`` releases the lock (and,
    without a commit, leaves ``OUT.partial`` as it is: marked incomplete)."""

    def __init__(self, out: str | os.PathLike, *, field: str = "out"):
        self.shown = str(out)
        self.field = field
        self.out = Path(os.path.abspath(out))
        self.partial = self.out.with_name(self.out.name + PARTIAL_SUFFIX)
        self.lock_path = self.out.with_name(f".{self.out.name}.lock")
        self._folder_lock = FolderLock(self.lock_path, field, self.shown)
        self._last_flush = -math.inf  # the first rows are flushed at once
        self._flush_cost = 0.0

    # -- opening ------------------------------------------------------------------------------------
    def __enter__(self) -> "RunFolderWriter":
        check_output_dir(self.shown, self.field)
        if self.out.is_dir():
            foreign = sorted(p.name for p in self.out.iterdir() if p.name not in RUN_FILES)
            if foreign:
                shown = ", ".join(foreign[:5]) + (", ..." if len(foreign) > 5 else "")
                raise ConfigError(self.field, self.shown,
                                  f"a new folder or an earlier run folder (it holds other files: {shown})")
        self.out.parent.mkdir(parents=True, exist_ok=True)
        self._folder_lock.acquire()
        try:
            if self.partial.exists():  # left by a run that was killed (the lock says no run is writing it)
                _remove(self.partial)
            self.partial.mkdir()
        except BaseException:
            self._folder_lock.release()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self._folder_lock.release()

    # -- while the run goes -------------------------------------------------------------------------
    def start(self, scenario_text: str, summary: dict) -> None:
        """Write the resolved scenario and the first summary (status ``incomplete``) into ``OUT.partial``."""
        atomic_write_text(self.partial / "scenario.yaml", scenario_text)
        write_summary(self.partial / "summary.json", summary)

    def streamer(self, summary_of, meta: dict | None = None):
        """The ``on_rows`` hook of :func:`~aeroarm.simulation.loop.simulate`: at its first call, then
        every :data:`FLUSH_INTERVAL_S` of wall time or more (:data:`FLUSH_COST_RATIO` times the last
        flush's cost), it rewrites ``OUT.partial/log.parquet`` with the rows so far, then the summary,
        both with status ``incomplete``.

        Parquet writes its index (the footer) last, so a file still being appended to by row groups
        cannot be read after a kill; each flush therefore writes a whole file (temporary name, then
        rename): whatever moment the process dies, ``log.parquet`` is the complete log up to the last
        flush. The final log is written by :meth:`commit` as before, so its bytes do not depend on the
        flushes."""

        def on_rows(names: list[str], rows: np.ndarray) -> None:
            now = time.monotonic()
            if now - self._last_flush < max(FLUSH_INTERVAL_S, FLUSH_COST_RATIO * self._flush_cost):
                return
            res = partial_result(names, rows, meta)
            res.save_parquet(self.partial / "log.parquet")
            write_summary(self.partial / "summary.json", summary_of(res))
            self._flush_cost = time.monotonic() - now
            self._last_flush = time.monotonic()

        return on_rows

    # -- the end --------------------------------------------------------------------------------------
    def commit(self, res: SimResult, summary: dict) -> None:
        """Write the final log and summary into ``OUT.partial`` and put the folder in the place of ``OUT``.

        SIGINT and SIGTERM wait until this is done (they are blocked, then delivered). An earlier
        ``OUT`` is moved aside, the new folder renamed in, then the earlier one removed: a kill in
        between leaves whole runs only (``OUT.partial`` complete, the earlier run under
        ``.OUT.old-PID``)."""
        with _signals_deferred():
            res.save_parquet(self.partial / "log.parquet")
            write_summary(self.partial / "summary.json", summary)
            old = None
            if self.out.exists():
                old = self.out.with_name(f".{self.out.name}.old-{os.getpid()}")
                if old.exists():
                    _remove(old)
                os.rename(self.out, old)
            os.rename(self.partial, self.out)
            if old is not None:
                _remove(old)


def partial_result(names: list[str], rows: np.ndarray, meta: dict | None) -> SimResult:
    """The rows logged so far as a :class:`SimResult` with status ``incomplete``."""
    cols = {name: rows[:, i].copy() for i, name in enumerate(names)}
    t_last = float(rows[-1, 0]) if len(rows) else 0.0
    return SimResult(cols, INCOMPLETE, incomplete_message(t_last), t_last, dict(meta or {}))


def incomplete_message(t_last: float) -> str:
    return (f"the run had reached t = {t_last:.3f} s when this was written and had not finished "
            "(if no process is writing this folder, the run was killed: the log holds the samples up to then)")


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    else:
        path.unlink()


class _signals_deferred:
    """Blocks SIGINT and SIGTERM in this thread for the ``with`` body; they are delivered after it."""

    _SIGNALS = {signal.SIGINT, signal.SIGTERM}

    def __enter__(self):
        self._old = signal.pthread_sigmask(signal.SIG_BLOCK, self._SIGNALS)

    def __exit__(self, *exc):
        signal.pthread_sigmask(signal.SIG_SETMASK, self._old)
