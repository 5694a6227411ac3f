"""``aeroarm run`` shows a progress line on stderr for long runs: on a terminal or with ``--progress``,
never with ``--no-progress``, never on stdout or in the run's files, and without changing the run."""

import io
import re
import sys

import pytest

from aeroarm.cli import main
from aeroarm.simulation.progress import ProgressLine, rows_every_for
from aeroarm.simulation.result import SimResult

LINE = re.compile(r"aeroarm: run t = (\d+\.\d\d) / 0\.50 s \((\d+) %\), real-time factor (--|[0-9.e+-]+), "
                  r"ETA (--|\d+ s|\d+:\d\d(:\d\d)?)")
RUN = ["run", "hover_open_loop", "--set", "sim.duration=0.5"]


class FakeTTY(io.StringIO):
    def isatty(self):
        return True


class Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def test_the_line_says_simulated_time_real_time_factor_and_eta_at_most_every_interval():
    clock, out = Clock(), io.StringIO()
    p = ProgressLine(30.0, out, interval=0.25, clock=clock)
    p.start()
    clock.now += 2.0  # 3 s simulated in the first 2 s (kernels loaded: slower than the rest)
    p.update(3.0)
    clock.now += 0.1
    p.update(3.5)  # 0.1 s after the last: not shown
    clock.now += 0.9  # 1 s after the first update, 3 s more simulated: 3 x real time
    p.update(6.0)
    p.close()
    assert out.getvalue().splitlines() == [
        "aeroarm: run t = 3.00 / 30.00 s (10 %), real-time factor 1.5, ETA 18 s",
        "aeroarm: run t = 6.00 / 30.00 s (20 %), real-time factor 3, ETA 8 s",
    ]
    assert ProgressLine(3600.0, io.StringIO()).text(60.0, 60.0, 120.0) == (
        "aeroarm: run t = 60.00 / 3600.00 s (2 %), real-time factor 0.5, ETA 1:58:00")
    assert ProgressLine(30.0, io.StringIO()).text(0.0, 0.0, 0.0).endswith("real-time factor --, ETA --")


def test_on_a_terminal_the_line_is_rewritten_in_place_and_erased_at_the_end():
    clock, tty = Clock(), FakeTTY()
    p = ProgressLine(10.0, tty, clock=clock)
    p.start()
    for t in (1.0, 2.0):
        clock.now += 1.0
        p.update(t)
    p.close()
    text = tty.getvalue()
    assert text.count("\r") == 3 and "\n" not in text and text.endswith("\r\033[K")
    assert p.interval == 0.25 and ProgressLine(10.0, io.StringIO()).interval == 1.0  # a file: fewer lines


def test_rows_between_hook_calls_follow_the_log_rate():
    assert rows_every_for(1000.0) == 100 and rows_every_for(100.0) == 10 and rows_every_for(1.0) == 1
    assert rows_every_for(1e5) == 256


def _masked(stdout: str) -> str:  # the wall time and real-time factor differ from one run to the next
    return re.sub(r"wall [0-9.]+ s, real-time factor [0-9.]+", "wall W", stdout)


def test_progress_on_stderr_only_with_progress_and_the_run_unchanged(tmp_path, capsys):
    a, b = tmp_path / "plain", tmp_path / "shown"
    assert main([*RUN, "--out", str(a)]) == 0
    plain = capsys.readouterr()
    assert plain.err == ""  # stderr is not a terminal here: no line
    assert main([*RUN, "--out", str(b), "--progress"]) == 0
    shown = capsys.readouterr()
    lines = shown.err.splitlines()
    assert lines and all(LINE.fullmatch(line) for line in lines), shown.err
    assert _masked(shown.out.replace(str(b), str(a))) == _masked(plain.out)  # stdout as without it
    assert "aeroarm: run t" not in shown.out
    for name in ("summary.json", "scenario.yaml"):
        assert "aeroarm: run t" not in (b / name).read_text() and "ETA" not in (b / name).read_text()
    ra, rb = SimResult.load_parquet(a / "log.parquet"), SimResult.load_parquet(b / "log.parquet")
    assert ra.columns.keys() == rb.columns.keys()
    assert all(ra[k].tobytes() == rb[k].tobytes() for k in ra.columns)  # the same log, bit for bit


@pytest.mark.parametrize("flag,shown", [(None, True), ("--no-progress", False), ("--progress", True)])
def test_a_terminal_shows_the_line_unless_no_progress(flag, shown, tmp_path, capsys, monkeypatch):
    tty = FakeTTY()
    monkeypatch.setattr(sys, "stderr", tty)
    code = main([*RUN, "--out", str(tmp_path / "o"), *([flag] if flag else [])])
    out = capsys.readouterr().out
    assert code == 0
    text = tty.getvalue()
    if shown:
        assert text.startswith("\raeroarm: run t = ") and text.endswith("\r\033[K"), repr(text)
        assert LINE.search(text), repr(text)
    else:
        assert text == ""
    assert "aeroarm: run t" not in out
