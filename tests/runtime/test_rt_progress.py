"""Progress of long runs: a bar on a terminal, plain lines with the time left elsewhere, one
estimate of a long sweep's whole time; nothing for short runs. Time is a fake clock advanced by
the tests, so the expected estimates are exact (elapsed × (1 − f) / f)."""
import io

import pytest

import mdlsim.stdlib.progress as progress
from mdlsim.stdlib.progress import Progress, format_duration


class FakeTTY(io.StringIO):
    def isatty(self):
        return True


class Clock:
    """time.monotonic replaced by a clock the test sets."""

    def __init__(self):
        self.now = 1000.0

    def __call__(self):
        return self.now


@pytest.fixture
def clock(monkeypatch):
    c = Clock()
    monkeypatch.setattr(progress.time, "monotonic", c)
    return c


def _run(bar, clock, steps):
    """Updates at (elapsed seconds, value) pairs."""
    start = clock.now
    for elapsed, value in steps:
        clock.now = start + elapsed
        bar.update(value)


@pytest.mark.parametrize("seconds, text", [(8.4, "8 s"), (59.4, "59 s"), (250, "4 min 10 s"),
                                           (3599, "59 min 59 s"), (7500, "2 h 05 min"), (90000, "25 h 00 min")])
def test_durations_read_as_a_person_says_them(seconds, text):
    assert format_duration(seconds) == text


def test_a_short_run_prints_nothing_anywhere(clock):
    for stream, step in ((io.StringIO(), 0.45), (FakeTTY(), 0.09)):   # 4.5 s in a log, 0.9 s on a terminal
        with Progress(10.0, stream=stream) as bar:
            _run(bar, clock, [(step * k, k) for k in range(11)])
        assert stream.getvalue() == ""


def test_off_a_terminal_a_line_every_tenth_with_the_time_left(clock):
    s = io.StringIO()
    with Progress(100.0, label="forward M on NEDC", stream=s) as bar:
        _run(bar, clock, [(k, k) for k in range(0, 101)])        # 1 % a second, 100 s in all
    lines = s.getvalue().splitlines()
    # the first line after line_delay (5 s), then every 10 s (= every 10 %), the last at the end
    assert lines[0] == "forward M on NEDC: 5 % after 5 s, about 1 min 35 s left"
    assert lines[1] == "forward M on NEDC: 15 % after 15 s, about 1 min 25 s left"
    assert lines[-1] == "forward M on NEDC: 100 % after 1 min 40 s"
    assert len(lines) == 11
    assert "\r" not in s.getvalue()


def test_off_a_terminal_a_slow_run_gets_a_line_every_interval(clock):
    s = io.StringIO()
    with Progress(1000.0, stream=s, line_interval=10.0) as bar:
        _run(bar, clock, [(k, 0.1 * k) for k in range(0, 61)])   # 0.01 % a second: by time, not by tenths
    assert [line.split(" after ")[1].split(",")[0] for line in s.getvalue().splitlines()] == \
        ["5 s", "15 s", "25 s", "35 s", "45 s", "55 s"]


def test_on_a_terminal_a_bar_with_the_time_left_cleared_at_the_end(clock):
    s = FakeTTY()
    bar = Progress(200.0, label="NEDC", stream=s, delay=0.0, min_interval=0.0, width=10)
    _run(bar, clock, [(4.0, 100.0)])
    assert "NEDC [#####-----]  50.0 %     4.0 s, about 4 s left" in s.getvalue()
    _run(bar, clock, [(4.0, 500.0)])                            # clipped to 100 %
    assert "[##########] 100.0 %" in s.getvalue()
    bar.close()
    assert s.getvalue().endswith("\r")


def test_a_long_sweep_says_its_whole_time_once_after_the_first_sets(clock):
    s = io.StringIO()
    with Progress(1_000_000, label="sweep M", stream=s, announce="sets") as bar:
        _run(bar, clock, [(1.0, 200), (3.0, 1000), (6.0, 2000), (9.0, 3000)])
    text = s.getvalue()
    # after 3 s, 1,000 sets: 3 ms a set, 3,000 s for the million
    assert "sweep M: 1,000,000 sets at 3 ms each: about 50 min 00 s in all (estimated from the first 1,000)" in text
    assert text.count("in all") == 1


def test_a_short_sweep_announces_nothing(clock):
    s = FakeTTY()
    with Progress(100, stream=s, announce="sets", delay=3600.0) as bar:
        _run(bar, clock, [(3.0, 50), (6.0, 100)])               # 6 s in all: under announce_over
    assert s.getvalue() == ""


def test_a_sweep_reports_through_its_progress(clock, monkeypatch):
    """sweep() gives its Progress the sets as they complete and asks for the estimate: with a clock
    that runs 100 s per reading, a sweep of 3 sets is long enough to announce and to print lines."""
    from tests.sweep.conftest import BASIC
    from mdlsim.compiler.pipeline import load
    from mdlsim.stdlib.sweep import sweep

    module = load(BASIC, "inverse")
    readings = iter(range(10_000))
    monkeypatch.setattr(progress.time, "monotonic", lambda: 100.0 * next(readings))
    s = io.StringIO()
    monkeypatch.setattr(progress.sys, "stderr", s)
    sweep(module, "NEDC", ["m=1500:1700:3"], driver="smooth:a=2", chunk=1, workers=1, progress=True)
    text = s.getvalue()
    assert "sweep " in text and "3 sets at" in text and "in all" in text, text
    assert text.splitlines()[-1].startswith(f"sweep {module.MODEL}: 100 % after"), text
