"""Algorithm sections of models (Modelica 11.1): statements run in order (assignments, if, for,
several outputs), each assigned variable one equation; against scipy's solve_ivp on the
hand-written right-hand side, and the messages of what is refused."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from .helpers import RTOL, messages, model_path, relative_error, simulate


def test_blocks_with_algorithms_as_a_hand_written_right_hand_side():
    res = simulate(model_path("AlgorithmBlocks.mdl"), "AlgorithmBlocks", t_end=3.0, n=301)
    t = res.t
    lim = np.clip(2 * np.sin(3 * t), -0.5, 0.5)
    poly = 0.5 * lim**2 - lim + 2

    def rhs(s, x):
        u = min(max(2 * np.sin(3 * s), -0.5), 0.5)
        return [-x[0] + 0.5 * u**2 - u + 2]

    ref = solve_ivp(rhs, (0, 3), [1.0], t_eval=t, rtol=1e-12, atol=1e-12, max_step=0.01).y[0]
    assert relative_error(res["lim.y"], lim) < RTOL
    assert relative_error(res["poly.y"], poly) < RTOL
    assert relative_error(res["poly.acc[1]"], np.full_like(t, 0.5)) < RTOL
    assert relative_error(res["poly.acc[2]"], 0.5 * lim - 1) < RTOL
    assert relative_error(res["twice.y"], 2 * res["x"]) < RTOL
    assert relative_error(res["x"], ref) < 1e-6


def test_statements_run_in_order(tmp_path):
    path = tmp_path / "Order.mdl"
    path.write_text("""model Order
  Real x(start = 1, fixed = true);
  Real y, s, w[3], a, b;
algorithm
  y := 2*x;
  y := y + 1;          // the y of the line before
  s := 0;
  for i in 1:3 loop
    s := s + i*x;
    w[i] := s;
  end for;
  (a, b) := swap(y, s);
equation
  der(x) = -x;
end Order;

function swap
  input Real p, q;
  output Real r1, r2;
algorithm
  r1 := q;
  r2 := p;
end swap;
""")
    res = simulate(str(path), "Order", t_end=1.0)
    x = np.exp(-res.t)
    assert relative_error(res["y"], 2*x + 1) < RTOL
    assert relative_error(res["s"], 6*x) < RTOL
    for i, partial in enumerate((1, 3, 6)):
        assert relative_error(res[f"w[{i + 1}]"], partial*x) < RTOL
    assert relative_error(res["a"], 6*x) < RTOL and relative_error(res["b"], 2*x + 1) < RTOL


@pytest.mark.parametrize("statements, expected", [
    ("  y := z + 1;\n  z := x;", (5, 3, "'z' is read in this algorithm section before the section assigns it "
                                     "(Modelica gives it its start value there): not supported; assign it first")),
    ("  z := 1;\n  if x > 0.5 then\n    y := 1;\n  end if;",
     (6, 3, "'y' is assigned on some paths of this if-statement only (and not before it): assign it on every "
            "path")),
])
def test_algorithms_outside_the_language_are_refused_with_their_place(tmp_path, statements, expected):
    path = tmp_path / "A.mdl"
    path.write_text("model A\n  Real x(start = 1, fixed = true);\n  Real y, z;\nalgorithm\n"
                    f"{statements}\nequation\n  der(x) = -x;\nend A;\n")
    assert expected in messages(str(path)), messages(str(path))
