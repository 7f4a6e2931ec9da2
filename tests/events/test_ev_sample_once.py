"""A sample instant is served once: an event a few ulp after it (another time event's) or the
run's end iteration at the same instant used to fire the sample again, counting one tick twice
without a word. The first model is OpenModelica's testsuite model CvodeEventUlpApart (solver/
CvodeEventUlpApart.mos) as published; references: the closed forms (n counts the ticks k*0.5,
x = e^t up to tSwitch, e^(2 tSwitch - t) after)."""
from __future__ import annotations

import numpy as np
import pytest

from mdlsim.compiler.pipeline import load
from tests.compiler.helpers import write

ULP_APART = """
model CvodeEventUlpApart
  parameter Real tSwitch = 1 + 2.2e-16;
  Real x(start = 1, fixed = true);
  discrete Integer n(start = 0, fixed = true);
equation
  der(x) = if time >= tSwitch then -x else x;
  when sample(0, 0.5) then
    n = pre(n) + 1;
  end when;
end CvodeEventUlpApart;
"""

TICKS = """
model Ticks
  discrete Integer n(start = 0, fixed = true);
  Real x(start = 0, fixed = true);
equation
  der(x) = 1;
  when sample(0, 0.1) then
    n = pre(n) + 1;
  end when;
end Ticks;
"""


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("sample-once")


def test_a_sample_next_to_another_time_event_fires_once(folder):
    mod = load(write(folder, "CvodeEventUlpApart", ULP_APART))
    t = np.concatenate([[0.0], np.linspace(0.0, 2.0, 9)[:-1] + 0.125])     # (between the ticks)
    res = mod.simulate(t, None, rtol=1e-10, atol=1e-12)
    np.testing.assert_array_equal(res["n"][1:], np.floor(t[1:] / 0.5) + 1)
    fired = [tk for tk, _ in res.stats["when_fired"]]
    assert len(fired) == len(set(fired)) == 4
    x = np.where(t < 1.0, np.exp(t), np.exp(2.0 - t))
    assert np.max(np.abs(res["x"] - x) / x) < 1e-8


def test_a_sample_at_the_end_of_the_run_fires_once(folder):
    mod = load(write(folder, "Ticks", TICKS))
    res = mod.simulate(np.linspace(0.0, 1.0, 11), None)
    fired = [round(tk, 9) for tk, _ in res.stats["when_fired"]]
    assert fired == [round(0.1 * k, 9) for k in range(11)]
