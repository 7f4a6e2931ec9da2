"""Functions (Modelica chapter 12) inlined by the compiler: for- and while-loops, protected
locals, default inputs, and their annotations; each against an analytic value."""
from __future__ import annotations

import math

import numpy as np

from .helpers import RTOL, messages, model_path, relative_error, simulate


def test_functions_with_for_and_while_loops():
    res = simulate(model_path("FunctionLoops.mdl"), "UsesLoops", t_end=2.0)
    rate = sum((-1.0)**k / math.factorial(k) for k in range(21))
    assert relative_error(res["a"], np.exp(-rate*res.t)) < RTOL
    assert relative_error(res["b"], (res.t + 1)**3) < RTOL


def test_a_while_loop_on_a_variable_runs_as_a_compiled_function(tmp_path):
    from scipy.integrate import solve_ivp
    path = tmp_path / "W.mdl"
    path.write_text("""function halve
  input Real x;
  output Real y;
algorithm
  y := x;
  while y > 1 loop
    y := y/2;
  end while;
end halve;

model W
  Real a(start = 5, fixed = true);
equation
  der(a) = -halve(a);
end W;
""")
    res = simulate(str(path), "W", t_end=2.0)

    def halve(x):
        while x > 1:
            x /= 2
        return x
    ref = solve_ivp(lambda t, a: [-halve(a[0])], (0.0, 2.0), [5.0], t_eval=res.t, method="DOP853",
                    rtol=1e-12, atol=1e-12)
    assert relative_error(res["a"], ref.y[0]) < RTOL


def test_several_outputs_as_rumoca_computes_them(tmp_path):
    from .helpers import rumoca_run
    path = model_path("FunctionOutputs.mdl")
    theirs = rumoca_run(path, "FunctionOutputs", t_end=3.0, dt=0.05, tmp_dir=tmp_path)
    res = simulate(path, "FunctionOutputs", t_end=3.0, n=theirs["time"].size)
    t = res.t
    assert relative_error(res["r"], np.exp(-0.1 * t)) < RTOL
    assert relative_error(res["phi"], np.arctan2(np.sin(t), np.cos(t))) < RTOL
    for name in ("r", "phi", "xb", "yb", "r2", "x", "y"):
        assert relative_error(res[name], theirs[name]) < RTOL, name


def test_array_arguments_as_rumoca_computes_them(tmp_path):
    from .helpers import rumoca_run
    path = model_path("Polynomials.mdl")
    theirs = rumoca_run(path, "Polynomials", t_end=2.0, dt=0.05, tmp_dir=tmp_path)
    res = simulate(path, "Polynomials", t_end=2.0, n=theirs["time"].size)
    t = res.t
    assert relative_error(res["p"], t**2 - 2*t + 0.5) < RTOL
    assert relative_error(res["q"], -4*t) < RTOL
    assert np.max(np.abs(res["tot"])) < 1e-12
    for name in ("p", "q"):
        assert relative_error(res[name], theirs[name]) < RTOL, name
    slow = simulate(path, "Polynomials", t_end=2.0, n=5, p={"c[1]": 2.0})     # the array is a parameter
    assert relative_error(slow["p"], 2*slow.t**2 - 2*slow.t + 0.5) < RTOL


FUNCTION_HEAD = "function f\n  input Real c[:];\n  output Real y;\nalgorithm\n"


def test_array_uses_outside_the_language_are_refused_by_name(tmp_path):
    cases = [
        (FUNCTION_HEAD + "  y := c[3];\nend f;\nmodel M\n  Real x;\nequation\n  x = f({1, 2});\nend M;\n",
         (5, 10, "index 3 of 'c' is out of its bounds 1..2")),
        ("function f\n  input Real c[3];\n  output Real y;\nalgorithm\n  y := c[1];\nend f;\n"
         "model M\n  Real x;\nequation\n  x = f({1, 2});\nend M;\n",
         (10, 7, "input 'c' of 'f' has the size 3, given 2")),
        ("function f\n  input Real x;\n  output Real y[2];\nalgorithm\n  y[1] := x;\nend f;\n"
         "model M\n  Real z[2];\nequation\n  z = f(time);\nend M;\n",
         (10, 7, "function 'f' does not assign its output 'y' (element [2]) on every path")),
        ("function g\n  input Real x;\n  output Real a;\n  output Real b;\nalgorithm\n  a := x;\n  b := -x;\n"
         "end g;\nmodel M\n  Real p, q, r;\nequation\n  (p, q, r) = g(time);\nend M;\n",
         (12, 3, "'g' has 2 output(s) (a, b), 3 are taken here")),
    ]
    for k, (text, expected) in enumerate(cases):
        path = tmp_path / f"F{k}.mdl"
        path.write_text(text)
        found = messages(str(path), "M")
        assert expected in found, (k, found)
