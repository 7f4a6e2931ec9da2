"""Progress bar: silent off a terminal and for short runs."""
import io

from mdlsim.stdlib.progress import Progress


class FakeTTY(io.StringIO):
    def isatty(self):
        return True


def test_silent_when_not_a_terminal():
    s = io.StringIO()
    with Progress(10.0, stream=s, delay=0.0, min_interval=0.0) as p:
        for k in range(11):
            p.update(k)
    assert s.getvalue() == ""


def test_silent_for_runs_under_the_delay():
    s = FakeTTY()
    with Progress(10.0, stream=s, delay=3600.0) as p:
        p.update(5.0)
    assert s.getvalue() == ""


def test_shown_on_a_terminal_after_the_delay_and_cleared():
    s = FakeTTY()
    p = Progress(200.0, label="NEDC", stream=s, delay=0.0, min_interval=0.0, width=10)
    p.update(100.0)
    assert "NEDC [#####-----]  50.0 %" in s.getvalue()
    p.update(500.0)  # clipped to 100 %
    assert "[##########] 100.0 %" in s.getvalue()
    p.close()
    assert s.getvalue().endswith("\r")
