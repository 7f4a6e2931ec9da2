"""assert(condition, message, level) as a statement of a function (Modelica 11.2.2), as Modelica by
Example's InterpolateVector writes it: inlined with the function, checked at the start and where
the condition becomes false, the run stopping (or warning) with the message, the analytic time
and the place (the statement, the function, its call); under an if-statement only where the
branch is taken; a message not known when the function is inlined is refused at the statement."""
from __future__ import annotations

import numpy as np
import pytest

from mdlsim.compiler.pipeline import Options, load
from mdlsim.dsl.diagnostics import MdlError
from mdlsim.stdlib.runtime import SimulationError
from tests.compiler.helpers import write

LINEAR = """
    package Lin
      function interp "Linear interpolation between the first and last rows of a table"
        input Real x;
        input Real tab[:, 2];
        output Real y;
      protected
        Integer n = size(tab, 1);
      algorithm
        assert(x >= tab[1, 1], "Independent variable must be greater than or equal to " + String(tab[1, 1]));
        assert(x <= tab[n, 1], "Independent variable must be less than or equal to " + String(tab[n, 1]));
        if x < 0 then
          assert(x > -1.5, "x is below -1.5", AssertionLevel.warning);
        end if;
        y := tab[1, 2] + (x - tab[1, 1])*(tab[n, 2] - tab[1, 2])/(tab[n, 1] - tab[1, 1]);
      end interp;
      model M
        parameter Real t0 = 1;
        Real x = time - t0;
        Real y;
        Real z(start = 0, fixed = true);
      equation
        y = interp(x, [-2, 0; 2.5, 3]);
        der(z) = y;
      end M;
    end Lin;
"""


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    return load(write(tmp_path_factory.mktemp("fassert"), "Lin", LINEAR), "forward", Options(model="Lin.M"))


def _time_in(text: str) -> float:
    return float(text.split("t = ")[1].split(" ")[0])


def test_asserts_that_hold_change_nothing(model):
    """x = t - 1 in [-1, 2]: y = (x + 2)*3/4.5, z its integral."""
    t = np.linspace(0.0, 3.0, 31)
    res = model.simulate(t, None, rtol=1e-10, atol=1e-10)
    x = t - 1
    assert np.max(np.abs(res["y"] - (x + 2)/1.5)) < 1e-12
    assert np.max(np.abs(res["z"] - ((x + 2)**2 - 1)/3)) < 1e-8
    assert res.stats["warnings"] == []


def test_a_failing_assert_stops_the_run_with_its_message_time_and_place(model):
    """x = t - 1 passes 2.5 at t = 3.5."""
    with pytest.raises(SimulationError) as err:
        model.simulate(np.linspace(0.0, 5.0, 51), None, rtol=1e-10, atol=1e-10)
    text = str(err.value)
    assert text.endswith("(Lin.mdl:10, in function 'Lin.interp' called at Lin.mdl:22): Independent variable "
                         "must be less than or equal to 2.5"), text
    assert _time_in(text) == pytest.approx(3.5, rel=1e-8)


def test_an_assert_that_fails_at_the_start_stops_there(model):
    with pytest.raises(SimulationError, match=r"assertion failed at t = 0 s \(Lin.mdl:9, in function "
                                              r"'Lin.interp' called at Lin.mdl:22\): Independent variable must "
                                              r"be greater than or equal to -2"):
        model.simulate(np.linspace(0.0, 1.0, 11), None, p={"t0": 3})


def test_a_warning_under_an_if_branch_warns_where_the_branch_is_taken(model):
    """t0 = 1.8: x = t - 1.8 starts at -1.8 < -1.5 (warned at the start), and the run goes on."""
    t = np.linspace(0.0, 1.0, 11)
    with pytest.warns(RuntimeWarning, match="x is below -1.5"):
        res = model.simulate(t, None, p={"t0": 1.8})
    assert len(res.stats["warnings"]) == 1 and _time_in(res.stats["warnings"][0]) == 0
    assert np.max(np.abs(res["y"] - (t - 1.8 + 2)/1.5)) < 1e-12


def test_a_message_not_known_when_inlined_is_refused_at_the_statement(tmp_path):
    path = write(tmp_path, "Bad", """
        package Bad
          function f
            input Real x;
            output Real y;
          algorithm
            assert(x > 0, "x must be positive, not " + String(x));
            y := x;
          end f;
          model M
            Real y = f(time + 1);
          end M;
        end Bad;
    """)
    with pytest.raises(MdlError) as err:
        load(path, "forward", Options(model="Bad.M"))
    (d,) = err.value.diagnostics
    assert (d.span.line, d.span.column) == (6, 5)
    assert d.message == ("the message of assert() in a function must be text known when the function is "
                         "inlined: string literals joined by '+' and String() of numbers")


def test_other_calls_as_statements_of_a_function_are_refused(tmp_path):
    path = write(tmp_path, "Term", """
        package Term
          function f
            input Real x;
            output Real y;
          algorithm
            y := x;
            if x > 1 then
              terminate("done");
            end if;
          end f;
          model M
            Real y = f(time);
          end M;
        end Term;
    """)
    with pytest.raises(MdlError) as err:
        load(path, "forward", Options(model="Term.M"))
    assert [d.message for d in err.value.diagnostics] == [
        "'terminate(...)' as a statement is not supported in functions (assert(...) is)"]
