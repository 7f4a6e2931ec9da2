"""The inverse annotation naming array elements (``outputs = {T[3]}``) and whole arrays
(``inputs = {u}``, ``outputs = {y}``): the inverse runs against the inputs derived by hand from
the model's equations (sympy differentiates the prescribed outputs)."""
from __future__ import annotations

import numpy as np
import sympy as sp

from mdlsim.compiler.pipeline import Options, generate, import_text

from .helpers import RTOL, messages, model_path, relative_error

PATH = model_path("InverseArrays.mdl")


def inverse(model: str):
    text, _ = generate(PATH, "inverse", Options(model=model))
    return import_text(text, "mdlsim_language_inverse_arrays_" + model)


def test_an_array_element_as_the_prescribed_output():
    mod = inverse("HeatedRod")
    assert mod.OUTPUTS == ("T[3]",) and mod.INPUTS == ("Q",) and mod.RELATIVE_DEGREE == (3,)
    s, g = sp.Symbol("t"), 2
    t3 = sp.sin(s)**2                                   # starts at rest: T3, T3', T3'' are 0 at t = 0
    t2 = t3 + sp.diff(t3, s) / g                        # C T3' = G (T2 - T3)
    t1 = t2 + (sp.diff(t2, s) + g*(t2 - t3)) / g        # C T2' = G (T1 - T2) - G (T2 - T3)
    q = sp.diff(t1, s) + g*(t1 - t2)                    # C T1' = Q - G (T1 - T2)
    t = np.linspace(0.0, 2.0, 41)
    ys = np.array([sp.lambdify(s, sp.diff(t3, s, k))(t) * np.ones_like(t) for k in range(4)])
    res = mod.simulate(t, {"T[3]": ys})
    assert relative_error(res["Q"], sp.lambdify(s, q)(t)) < RTOL
    assert relative_error(res["T[1]"], sp.lambdify(s, t1)(t)) < RTOL
    assert relative_error(res["T[2]"], sp.lambdify(s, t2)(t)) < RTOL


def test_whole_arrays_as_inputs_and_outputs():
    mod = inverse("TwoLags")
    assert mod.INPUTS == ("u[1]", "u[2]") and mod.OUTPUTS == ("y[1]", "y[2]")
    t = np.linspace(0.0, 3.0, 31)
    y1, y2 = 1 - np.cos(t), t**2
    res = mod.simulate(t, {"y[1]": np.vstack([y1, np.sin(t)]), "y[2]": np.vstack([y2, 2*t])})
    assert relative_error(res["u[1]"], 0.5*np.sin(t) + y1) < RTOL
    assert relative_error(res["u[2]"], 2*2*t + y2) < RTOL


def test_a_non_constant_subscript_in_the_annotation_is_refused(tmp_path):
    path = tmp_path / "A.mdl"
    path.write_text("model A\n  parameter Integer k = 1;\n  input Real u;\n  output Real y[2];\nequation\n"
                    "  y = {u, u};\n  annotation(inverse(inputs = {u}, outputs = {y[k]}));\nend A;\n")
    assert (7, 47, "inverse annotation field 'outputs' must list variable names, not expressions") \
        in messages(str(path))
