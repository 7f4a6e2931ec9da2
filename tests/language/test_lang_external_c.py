"""External "C" functions (Modelica 12.9): their C file (models/c/polynomial.c) compiled with the
system C compiler and called through ctypes, against the same formulas in NumPy and scipy; a
missing file, a compile error, a missing compiler refused by name (external objects:
test_lang_external_objects.py)."""
from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from .helpers import RTOL, messages, model_path, relative_error, simulate

PATH = model_path("ExternalC.mdl")


def test_external_c_functions_against_numpy():
    res = simulate(PATH, "ExternalC.Decay", t_end=2.0)
    sol = solve_ivp(lambda t, x: [-np.polyval([0.5, 0, 1], x[0])], (0.0, 2.0), [1.0], t_eval=res.t,
                    method="DOP853", rtol=1e-12, atol=1e-12)
    assert relative_error(res["x"], sol.y[0]) < RTOL
    x = res["x"]
    assert x[-1] < 0 < x[0]                  # both signs: the least and largest swap places
    assert relative_error(res["s"], 3 * x) < RTOL
    assert relative_error(res["lo"], np.minimum.reduce([x, -x, 2 * x])) < RTOL
    assert relative_error(res["hi"], np.maximum.reduce([x, -x, 2 * x])) < RTOL


FUNCTION = """function twice
  input Real x;
  output Real y;
external "C" y = twice(x) annotation(Include = "#include \\"{file}\\"");
end twice;

model M
  Real z;
equation
  z = twice(time);
end M;
"""


def test_a_missing_c_file_is_an_error_naming_it(tmp_path):
    path = tmp_path / "M.mdl"
    path.write_text(FUNCTION.format(file="twice.c"))
    assert messages(str(path), "M") == [
        (4, 1, f"the file 'twice.c' of the Include annotation of 'twice' is not found (looked in {tmp_path})")]


def test_a_compile_error_names_the_file_and_the_error(tmp_path):
    (tmp_path / "twice.c").write_text("double twice(double x) { return 2*x +; }\n")
    path = tmp_path / "M.mdl"
    path.write_text(FUNCTION.format(file="twice.c"))
    [(line, column, message)] = messages(str(path), "M")
    assert (line, column) == (4, 1)
    assert message.startswith("the external C code of 'twice' (twice.c) does not compile: ")
    assert "twice.c:1:" in message and "error" in message


def test_the_c_function_runs_and_a_missing_compiler_is_named(tmp_path, monkeypatch):
    (tmp_path / "twice.c").write_text("double twice(double x) { return 2*x; }\n")
    path = tmp_path / "M.mdl"
    path.write_text(FUNCTION.format(file="twice.c"))
    res = simulate(str(path), "M", t_end=1.0, n=11)
    assert relative_error(res["z"], 2 * res.t) < RTOL
    monkeypatch.setenv("CC", "no-such-cc")
    monkeypatch.setenv("MDLSIM_CACHE", str(tmp_path / "cache"))
    assert messages(str(path), "M") == [
        (4, 1, "the external function 'twice' needs a C compiler: 'no-such-cc' is not found (set CC)")]
