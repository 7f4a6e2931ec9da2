"""Functions that cannot be inlined (a while-loop on their inputs, break, return, whole-array
expressions and slices) run as Python functions compiled from their algorithms: each model
against scipy's solve_ivp on a hand-written right-hand side or a closed form; their derivative
annotations in algebraic loops and inverses, and the refusals without one."""
from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from mdlsim.compiler.pipeline import Options, generate, import_text

from .helpers import RTOL, forward, messages, model_path, relative_error, simulate

PATH = model_path("NumericFunctions.mdl")
LOOPS = model_path("FunctionDerivatives.mdl")
#: scipy's tolerances for the hand-written references
REFERENCE_TOL = 1e-12


def reference(rhs, x0, t):
    sol = solve_ivp(rhs, (t[0], t[-1]), x0, t_eval=t, method="DOP853", rtol=REFERENCE_TOL, atol=REFERENCE_TOL)
    assert sol.success
    return sol.y


def test_a_table_lookup_with_a_while_loop_on_the_state():
    res = simulate(PATH, "Tank", t_end=10.0)
    nodes, values = [0, 0.5, 1, 2, 4], [0, 0.4, 0.7, 1.1, 1.6]
    (h,) = reference(lambda t, h: [-np.interp(h[0], nodes, values) / 2], [3.0], res.t)
    assert relative_error(res["h"], h) < RTOL
    assert relative_error(res["q"], np.interp(h, nodes, values)) < RTOL


def test_return_and_break_in_functions():
    res = simulate(PATH, "Decay", t_end=4.0)
    (x,) = reference(lambda t, x: [-np.cbrt(x[0])], [8.0], res.t)
    assert relative_error(res["x"], x) < RTOL
    # the closed form too: x^(2/3) falls linearly, by 2/3 per second
    assert relative_error(res["x"], (4.0 - 2 * res.t / 3) ** 1.5) < RTOL
    nodes = np.array([1, 2, 4, 6])
    first_above = np.array([np.argmax(nodes > v) + 1 if np.any(nodes > v) else 5 for v in x])
    assert np.array_equal(res["k"], first_above)


def test_whole_arrays_and_slices_in_a_function():
    res = simulate(PATH, "Oscillator", t_end=3.0)
    x1, x2 = reference(lambda t, x: [2 * x[1], -2 * x[0]], [1.0, 0.0], res.t)
    assert relative_error(res["x[1]"], x1) < RTOL and relative_error(res["x[2]"], x2) < RTOL
    assert relative_error(res["x[1]"], np.cos(2 * res.t)) < RTOL


def test_the_generated_code_calls_the_function_and_runs_on_numpy():
    mod = forward(PATH, "Tank")
    text, _ = generate(PATH, "forward", Options(model="Tank"))
    assert "def _mf_lookup(u, table):" in text
    assert "# function lookup (NumericFunctions.mdl:" in text
    call = next(line for line in text.splitlines() if "_mf_lookup(" in line and "def " not in line)
    assert "q = " in call
    assert mod.NUMBA_READY is False
    t = np.linspace(0.0, 1.0, 11)
    res = mod.simulate(t, np.zeros((0, t.size)), method="compiled")       # asked for, it says why not
    assert "the compiled path is not used" in res.stats["method"]
    assert "function compiled from its algorithm" in res.stats["method"]


def test_an_algebraic_loop_through_a_function_with_its_derivative():
    res = simulate(LOOPS, "WithDerivative", t_end=2.0)
    assert relative_error(res["y"], (-1 + np.sqrt(1 + 4 * (res.t + 1))) / 2) < RTOL


CUBE = """function cube "x^3, with a return (not inlined) and no derivative"
  input Real x;
  output Real y;
algorithm
  y := x*x*x;
  return;
end cube;
"""
HINT = ("the function 'cube' is compiled from its algorithm (it cannot be inlined) and has no derivative: give it "
        "annotation(derivative = ...) (Modelica 12.7.1)")


def test_an_algebraic_loop_through_a_function_without_derivative_is_refused(tmp_path):
    path = tmp_path / "Loop.mdl"
    path.write_text(CUBE + "model Loop\n  Real y(start = 1);\nequation\n  y + cube(y) = time + 1;\nend Loop;\n")
    assert messages(str(path), "Loop") == [
        (11, 3, f"the algebraic loop of the unknowns y goes through a function: solving it needs its derivative, "
                f"and {HINT}")]


def _inverse(model: str):
    text, _ = generate(LOOPS, "inverse", Options(model=model))
    return import_text(text, "mdlsim_language_function_derivatives_" + model)


def test_an_inverse_through_a_function_with_its_derivative():
    mod = _inverse("InverseWithDerivative")
    t = np.linspace(0.0, 2.0, 41)
    x, dx = 1 + 0.5 * np.sin(t), 0.5 * np.cos(t)
    res = mod.simulate(t, {"v": np.vstack([x**2, 2 * x * dx])})
    assert relative_error(res["u"], dx + x) < RTOL
    assert relative_error(res["x"], x) < RTOL


def test_an_inverse_through_a_function_without_derivative_is_refused(tmp_path):
    from mdlsim.dsl.diagnostics import MdlError
    path = tmp_path / "Inv.mdl"
    path.write_text(CUBE + "model Inv\n  input Real u;\n  output Real v;\n  Real x(start = 0, fixed = true);\n"
                    "equation\n  der(x) = -x + u;\n  v = cube(x);\n"
                    "  annotation(inverse(inputs = {u}, outputs = {v}));\nend Inv;\n")
    try:
        generate(str(path), "inverse", Options(model="Inv"))
    except MdlError as err:
        found = [d.message for d in err.diagnostics]
    else:
        found = []
    assert found == ["the inverse differentiates the model through a function (the Lie derivatives and Jacobians "
                     f"of stable inversion): {HINT}"]


def test_index_reduction_through_a_function_without_derivative_is_refused(tmp_path):
    path = tmp_path / "Pendulum.mdl"
    path.write_text(CUBE + "model Pendulum\n  Real x(start = 1), y(start = 0), lambda;\nequation\n"
                    "  der(x) = lambda*x;\n  der(y) = lambda*y - 1;\n  cube(x) + y = 1;\nend Pendulum;\n")
    assert messages(str(path), "Pendulum") == [
        (13, 3, f"index reduction differentiates an equation that calls a function without a derivative: {HINT}")]


def test_an_inlined_function_does_not_need_its_derivative_function(tmp_path):
    # Modelica by Example's PolynomialWithDerivative: its derivative function sizes a protected
    # array by a protected Integer, which flattening refuses; inlined, the function never uses it
    path = tmp_path / "D.mdl"
    path.write_text("""function poly
  input Real x;
  input Real c[:];
  output Real y;
protected
  Integer n = size(c, 1);
algorithm
  y := c[1];
  for i in 2:n loop
    y := y*x + c[i];
  end for;
  annotation(derivative = polyDer);
end poly;

function polyDer
  input Real x;
  input Real c[:];
  input Real x_der;
  input Real c_der[size(c, 1)];
  output Real y_der;
protected
  Integer n = size(c, 1);
  Real c_diff[n - 1] = {(n - i)*c[i] for i in 1:n - 1};
algorithm
  y_der := poly(x, c_diff)*x_der + poly(x, c_der);
end polyDer;

model D
  Real y, dy;
equation
  y = poly(time, {1, -2, 2});
  dy = der(y);
end D;
""")
    res = simulate(str(path), "D", t_end=1.0, n=11)
    assert relative_error(res["y"], res.t**2 - 2 * res.t + 2) < RTOL
    assert relative_error(res["dy"], 2 * res.t - 2) < RTOL


def test_an_assert_of_a_compiled_function_stops_the_run_naming_its_place(tmp_path):
    import pytest

    from mdlsim.stdlib.runtime import SimulationError
    path = tmp_path / "A.mdl"
    path.write_text("""function capped
  input Real u;
  input Real nodes[:];
  output Real y;
protected
  Integer i = 1;
algorithm
  assert(u <= nodes[size(nodes, 1)], "u beyond the last node " + String(nodes[size(nodes, 1)]));
  while u > nodes[i] loop
    i := i + 1;
  end while;
  y := i;
end capped;

model A
  Real h(start = 3, fixed = true);
  Real k;
equation
  der(h) = 1;
  k = capped(h, {1, 2, 4});
end A;
""")
    with pytest.raises(SimulationError, match=r"assertion failed \(A.mdl:8, in function 'capped'\): u beyond the "
                                              r"last node 4"):
        simulate(str(path), "A", t_end=2.0, n=5)["k"]        # (the algebraic variables: when read)
