"""assert(condition, message, level) among the equations and terminate(message) in a when-clause
(Modelica 8.3.7, 8.3.8): an error that stops the run with the message and the time, a warning
that lets it go on, a termination that ends it there; each at the analytic time."""
from __future__ import annotations

import numpy as np
import pytest

from mdlsim.compiler.pipeline import load
from mdlsim.stdlib.runtime import SimulationError
from tests.compiler.helpers import write

TANK = """
    model Tank "h = h0 - 0.5 t"
      parameter Real h0 = 1;
      Real h(start = h0, fixed = true);
    equation
      der(h) = -0.5;
      assert(h > 0.2, "the tank runs dry");
    end Tank;
"""


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("asserts")


def _time_in(text: str) -> float:
    return float(text.split("t = ")[1].split(" ")[0])


def test_failed_assert_stops_the_run_with_its_message_time_and_place(folder):
    """h = 0.2 at t = 1.6: the error names the message, the time (to the solver's tolerance)
    and the line of the assert."""
    mod = load(write(folder, "Tank", TANK))
    with pytest.raises(SimulationError) as err:
        mod.simulate(np.linspace(0.0, 3.0, 31), None)
    text = str(err.value)
    assert "the tank runs dry" in text and "Tank.mdl:6" in text, text
    assert _time_in(text) == pytest.approx(1.6, rel=1e-8)


def test_assert_that_fails_at_the_start_stops_there(folder):
    mod = load(write(folder, "Tank", TANK))
    with pytest.raises(SimulationError, match=r"assertion failed at t = 0 s \(Tank.mdl:6\): the tank runs dry"):
        mod.simulate(np.linspace(0.0, 1.0, 11), None, p={"h0": 0.1})


def test_assert_that_holds_changes_nothing(folder):
    mod = load(write(folder, "Tank", TANK))
    t = np.linspace(0.0, 1.0, 11)
    res = mod.simulate(t, None)
    assert np.max(np.abs(res["h"] - (1 - 0.5 * t))) < 1e-12
    assert res.stats["warnings"] == [] and "terminated" not in res.stats


def test_warning_level_warns_and_the_run_goes_on(folder):
    mod = load(write(folder, "TankWarning", """
        model TankWarning
          Real h(start = 1, fixed = true);
        equation
          der(h) = -0.5;
          assert(h > 0.5, "the level is low", AssertionLevel.warning);
        end TankWarning;
    """))
    t = np.linspace(0.0, 1.8, 19)
    with pytest.warns(RuntimeWarning, match="the level is low"):
        res = mod.simulate(t, None)
    assert len(res.stats["warnings"]) == 1
    assert _time_in(res.stats["warnings"][0]) == pytest.approx(1.0, rel=1e-8)
    assert np.max(np.abs(res["h"] - (1 - 0.5 * t))) < 1e-12


def test_terminate_ends_the_run_at_its_time_saying_so(folder):
    """terminate() when h < 0.4, i.e. at t = 1.2: the result ends there, stats say why."""
    mod = load(write(folder, "TankStop", """
        model TankStop
          Real h(start = 1, fixed = true);
        equation
          der(h) = -0.5;
          when h < 0.4 then
            terminate("empty enough");
          end when;
        end TankStop;
    """))
    t = np.linspace(0.0, 2.0, 21)
    with pytest.warns(RuntimeWarning, match="empty enough"):
        res = mod.simulate(t, None)
    assert res.stats["terminated"]["time"] == pytest.approx(1.2, rel=1e-8)
    assert "TankStop.mdl:6" in res.stats["terminated"]["message"]
    assert res.t[-1] == pytest.approx(1.2, rel=1e-12)        # the grid up to the termination
    assert np.max(np.abs(res["h"] - (1 - 0.5 * res.t))) < 1e-12


def test_terminate_at_different_times_in_a_batch_is_a_clear_error(folder):
    """Two parameter sets whose runs terminate() at 1.2 s and 1.6 s cannot share one grid: an
    error that says so, not a traceback."""
    mod = load(write(folder, "TankBatch", """
        model TankBatch
          parameter Real h0 = 1;
          Real h(start = h0, fixed = true);
        equation
          der(h) = -0.5;
          when h < 0.4 then
            terminate("empty enough");
          end when;
        end TankBatch;
    """))
    with pytest.warns(RuntimeWarning, match="empty enough"), \
            pytest.raises(SimulationError, match=r"terminate\(\) ended the run of parameter set 0 at t = 1\.2 s"):
        mod.simulate(np.linspace(0.0, 3.0, 31), None, p={"h0": np.array([1.0, 1.2])})
