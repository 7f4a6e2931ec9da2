"""while-loops, break and return in the algorithm sections of models (Modelica 11.1): the section
runs as a function of what it reads; against closed forms, the bound on an endless loop, and the
messages of what is refused."""
from __future__ import annotations

import math

import numpy as np
import pytest

from mdlsim.stdlib.common import SimulationError

from .helpers import RTOL, messages, model_path, relative_error, simulate

PATH = model_path("WhileLoops.mdl")


def _series(eps: float) -> tuple[int, float]:
    """The first i with exp(-0.01 i) < eps, and the sum of the terms before it (geometric)."""
    n = math.ceil(math.log(eps) / -0.01)
    q = math.exp(-0.01)
    return n, q * (1 - q ** (n - 1)) / (1 - q)


@pytest.mark.parametrize("eps", [1e-6, 0.5])
def test_sum_series_against_the_geometric_sum(eps):
    res = simulate(PATH, "WhileLoops.SumSeries", t_end=1.0, n=3, p={"eps": eps})
    n, total = _series(eps)
    assert np.all(res["i"] == n)
    assert relative_error(res["sum"], np.full(3, total)) < 1e-12
    assert relative_error(res["delta"], np.full(3, math.exp(-0.01 * n))) < 1e-12


def test_newton_iteration_on_a_state_is_its_square_root():
    res = simulate(PATH, "WhileLoops.NewtonRoot", t_end=2.0, n=21)
    x = 4 * np.exp(-res.t)
    assert relative_error(res["x"], x) < RTOL
    assert relative_error(res["y"], np.sqrt(x)) < RTOL


@pytest.mark.parametrize("limit, n, r", [(20.0, 6, 5), (50.0, 10, 8), (200.0, 20, -1)])
def test_break_and_return(limit, n, r):
    res = simulate(PATH, "WhileLoops.BreakReturn", t_end=1.0, n=3, p={"limit": limit})
    assert np.all(res["n"] == n) and np.all(res["s"] == n * (n + 1) / 2)
    assert np.all(res["r"] == r)


def test_an_endless_loop_is_a_run_time_error_naming_the_loop():
    with pytest.raises(SimulationError, match=r"the while-loop at WhileLoops\.mdl:59, in the algorithm section of "
                                              r"'WhileLoops\.Endless' has run 1000000 times without ending"):
        simulate(PATH, "WhileLoops.Endless", t_end=0.1, n=2)["y"]     # (y is computed where it is read)


@pytest.mark.parametrize("statements, expected", [
    ("  y := 0;\n  while x > y loop\n    y := y + 0.5;\n  end while;",
     (6, 9, "a relation on 'x', which changes continuously, outside noEvent() in an algorithm section with a "
            "while-loop, break or return: the section runs as one function, whose relations generate no events "
            "(one would be missed here); write noEvent(...) around the relation")),
    ("  z := 1;\n  while noEvent(z < 3) loop\n    y := z;\n    z := z + 1;\n  end while;",
     (5, 3, "'y' is not assigned on every path to the end of the section (a while-loop may run no time, a "
            "break or return skip the rest): assign it before")),
    ("  z := 1;\n  while noEvent(z < 3) loop\n    z := z + y;\n    y := 1;\n  end while;",
     (7, 5, "'y' is read in this algorithm section before the section assigns it on every path to here "
            "(Modelica gives it its start value there): not supported; assign it first (a while-loop may run "
            "no time)")),
])
def test_while_sections_outside_the_language_are_refused_with_their_place(tmp_path, statements, expected):
    path = tmp_path / "A.mdl"
    path.write_text("model A\n  Real x(start = 1, fixed = true);\n  Real y, z;\nalgorithm\n"
                    f"{statements}\nequation\n  der(x) = -x;\nend A;\n")
    assert expected in messages(str(path)), messages(str(path))


@pytest.mark.parametrize("statement, expected", [
    ("      while noEvent(n < 3) loop\n        n := 1;\n      end while;",
     "a while-loop in a when-statement is not supported: compute the value in a function (or in a while-loop "
     "outside the when-statements) and assign it in the branch"),
    ("      n := 1;\n      return;", "'return' in a when-statement is not supported: use if-statements in its branch"),
])
def test_loops_in_when_statements_are_refused_with_their_place(tmp_path, statement, expected):
    path = tmp_path / "W.mdl"
    path.write_text("model W\n  discrete Integer n(start = 0, fixed = true);\nalgorithm\n  when time > 0.5 then\n"
                    f"{statement}\n  end when;\nend W;\n")
    line = 5 if "while" in statement else 6
    assert (line, 7, expected) in messages(str(path)), messages(str(path))
