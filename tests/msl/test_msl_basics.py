"""Modelica.Constants, Modelica.Math and the unit types of Modelica.Units.SI / Modelica.SIunits,
as MSL users write them (the three import forms): the constants against scipy.constants and the
math module (independent sources of the same CODATA 2018 values), the functions against math,
the unit strings, and the located messages for what the subset does not have."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import scipy.constants as sc

from mdlsim.compiler import checking
from mdlsim.compiler.pipeline import Options, generate, import_text
from mdlsim.dsl.diagnostics import MdlError
from mdlsim.stdlib.runtime import SimulationError

HERE = Path(__file__).resolve().parent
RTOL = 1e-6
#: the integrator's tolerances for the runs compared with references
SOLVER_TOL = 1e-11


def module_of(text: str, tmp_path: Path, name: str = "M"):
    path = tmp_path / f"{name}.mdl"
    path.write_text(text)
    source, _ = generate(str(path), "forward", Options())
    return import_text(source, f"mdlsim_msl_{tmp_path.name}_{name}")


def run(module, t_end: float = 1.0, n: int = 11):
    t = np.linspace(0.0, t_end, n)
    return module.simulate(t, np.zeros((len(module.INPUTS), n)), rtol=SOLVER_TOL, atol=SOLVER_TOL)


def errors(text: str, tmp_path: Path) -> list[tuple[int, int, str]]:
    path = tmp_path / "M.mdl"
    path.write_text(text)
    with pytest.raises(MdlError) as info:
        generate(str(path), "forward", Options())
    return [(d.span.line, d.span.column, d.message) for d in info.value.diagnostics]


#: each constant of Modelica.Constants and its value from an independent source
CONSTANTS = {
    "pi": math.pi, "e": math.e, "D2R": math.pi/180, "R2D": 180/math.pi, "gamma": 0.5772156649015329,
    "eps": 1e-15, "small": 1e-60, "inf": 1e60, "Integer_inf": 2**31 - 1,
    "c": sc.c, "g_n": sc.g, "G": sc.G, "q": sc.e, "F": sc.physical_constants["Faraday constant"][0],
    "h": sc.h, "k": sc.k, "R": sc.R, "sigma": sc.sigma, "N_A": sc.N_A, "mu_0": sc.mu_0,
    "epsilon_0": sc.epsilon_0, "T_zero": -273.15,
}


def test_the_constants_have_their_codata_values(tmp_path):
    lines = "\n".join(f"  Real c_{n} = Modelica.Constants.{n};" for n in CONSTANTS)
    mod = module_of(f"model M\n  Real x(start = 1, fixed = true);\n{lines}\nequation\n  der(x) = -x;\nend M;\n",
                    tmp_path)
    res = run(mod)
    for name, reference in CONSTANTS.items():
        assert abs(res[f"c_{name}"][0] - reference) <= 1e-9*abs(reference), name


def test_the_three_import_forms_and_the_math_functions():
    path = HERE / "models" / "ImportForms.mdl"
    source, _ = generate(str(path), "forward", Options())
    mod = import_text(source, "mdlsim_msl_import_forms")
    res = run(mod, t_end=2.0, n=21)
    assert np.max(np.abs(res["v"] - 2*np.exp(-res.t/math.pi))) < RTOL*2
    assert np.max(np.abs(res["T"] - (293.15 + 6.85*np.exp(-res.t)))) < RTOL*300
    assert res["w"][0] == pytest.approx(2*math.pi, rel=1e-12)
    assert res["s"][0] == pytest.approx(0.5, rel=1e-12)
    assert res["c"][0] == pytest.approx(0.5, rel=1e-12)
    assert res["a2"][0] == pytest.approx(-3*math.pi/4, rel=1e-12)
    assert res["g"][0] == pytest.approx(9.80665, rel=1e-12)
    assert mod.UNITS["v"] == "V" and mod.UNITS["T"] == "K" and mod.UNITS["w"] == "rad/s"
    assert mod.UNITS["tau"] == "N.m"


FUNCTIONS = {"sin": math.sin, "cos": math.cos, "tan": math.tan, "asin": math.asin, "acos": math.acos,
             "atan": math.atan, "sinh": math.sinh, "cosh": math.cosh, "tanh": math.tanh, "exp": math.exp,
             "log": math.log, "log10": math.log10}


def test_each_math_function_is_the_function_of_its_name(tmp_path):
    """Each of Modelica.Math's functions on a time-varying argument in (0.1, 0.6), against math."""
    lines = "\n".join(f"  Real y_{n} = Modelica.Math.{n}(0.1 + 0.5*time);" for n in FUNCTIONS)
    mod = module_of(f"model M\n  Real x(start = 1, fixed = true);\n{lines}\n"
                    "  Real y_atan2 = Modelica.Math.atan2(0.1 + 0.5*time, -0.3);\n"
                    "equation\n  der(x) = -x;\nend M;\n", tmp_path)
    res = run(mod)
    for name, fn in FUNCTIONS.items():
        reference = np.array([fn(0.1 + 0.5*t) for t in res.t])
        assert np.max(np.abs(res[f"y_{name}"] - reference)) <= 1e-12*np.max(np.abs(reference)), name
    reference = np.array([math.atan2(0.1 + 0.5*t, -0.3) for t in res.t])
    assert np.max(np.abs(res["y_atan2"] - reference)) <= 1e-12*np.max(np.abs(reference))


def test_a_function_of_modelica_math_in_a_state_equation(tmp_path):
    """der(x) = exp(-x), x(0) = 0: x = log(1 + t)."""
    mod = module_of("model M\n  Real x(start = 0, fixed = true);\nequation\n"
                    "  der(x) = Modelica.Math.exp(-x);\nend M;\n", tmp_path)
    res = run(mod, t_end=3.0)
    assert np.max(np.abs(res["x"] - np.log1p(res.t))) < RTOL*np.log(4)


SUBSET = "is not in mdlsim's Modelica subset (see docs/language.md, 'The Modelica subset')"


def test_what_the_subset_does_not_have_is_refused_by_name(tmp_path):
    text = ("model M\n  import SI = Modelica.Units.SI;\n  SI.Volts v;\n"
            "  Modelica.Blocks.Tables.CombiTable1Ds tab;\n  Real a = Modelica.Constants.pie;\n"
            "  Real b = Modelica.Math.Vectors.norm({1, 2});\nequation\n  der(v) = -v;\nend M;\n")
    found = errors(text, tmp_path)
    assert (3, 3, f"'Modelica.Units.SI.Volts' {SUBSET} (did you mean 'Voltage'?)") in found
    assert (4, 3, f"'Modelica.Blocks.Tables.CombiTable1Ds' {SUBSET}") in found
    assert (5, 12, f"'Modelica.Constants.pie' {SUBSET} (did you mean 'pi'?)") in found
    assert (6, 12, f"'Modelica.Math.Vectors.norm' {SUBSET}") in found


def test_an_import_of_a_class_the_subset_does_not_have(tmp_path):
    path = tmp_path / "M.mdl"
    path.write_text("model M\n  import Modelica.Fluid;\n  Real x;\nequation\n  x = 1;\nend M;\n")
    diagnostics, _ = checking.check_files([str(path)])
    found = [(d.span.line, d.span.column, d.message) for d in diagnostics]
    assert found == [(2, 3, f"cannot import 'Modelica.Fluid': 'Modelica.Fluid' {SUBSET}")]


def test_a_constant_defined_by_itself_is_an_error(tmp_path):
    (tmp_path / "P.mdl").write_text("package P\n  constant Real a = 2*b;\n  constant Real b = a + 1;\nend P;\n")
    found = errors("model M\n  Real x = P.a;\nend M;\n", tmp_path)
    assert any("the constant 'P.a' is defined by itself" in m for _, _, m in found)


def test_what_the_subset_leaves_out_of_a_class_is_refused_by_name(tmp_path):
    text = ("model M\n"
            "  Modelica.Mechanics.Rotational.Components.Damper R(d = 1, useHeatPort = true);\n"
            "  Modelica.Blocks.Continuous.Integrator I(use_reset = true);\n"
            "  Modelica.Blocks.Sources.Sine s(f = 2);\n"
            "  Modelica.Blocks.Sources.Step st(hieght = 2);\n"
            "  Modelica.Electrical.Analog.Basic.Ground G;\n"
            "equation\n  I.u = s.y + st.y;\nend M;\n")
    found = errors(text, tmp_path)
    assert (2, 60, "'useHeatPort' of 'Modelica.Mechanics.Rotational.Components.Damper' " + SUBSET) in found
    assert (3, 43, "'use_reset' of 'Modelica.Blocks.Continuous.Integrator' " + SUBSET) in found
    assert (5, 35, "'hieght' of 'Modelica.Blocks.Sources.Step' " + SUBSET + " (did you mean 'height'?)") in found
    assert len(found) == 3


INIT = "Modelica.Blocks.Types.Init"


def test_the_init_types_of_the_continuous_blocks(tmp_path):
    """FirstOrder with each initType on u = 2 (k = 1.5, T = 0.5): y(0) = 3 at steady state, y_start
    for InitialState/InitialOutput; the Integrator's default (InitialState) starts at y_start."""
    blocks = "\n".join(f"  Modelica.Blocks.Continuous.FirstOrder f_{kind}(k = 1.5, T = 0.5, y_start = 0.4, "
                       f"initType = {INIT}.{kind}, u = 2);" for kind in ("SteadyState", "InitialState",
                                                                         "InitialOutput"))
    mod = module_of(f"model M\n{blocks}\n  Modelica.Blocks.Continuous.Integrator i(y_start = -1, u = 3);\n"
                    "  Modelica.Blocks.Continuous.SecondOrder s(w = 2, D = 0.5, k = 2, "
                    f"initType = {INIT}.SteadyState, u = 1);\nend M;\n", tmp_path)
    res = run(mod)
    t = res.t
    assert np.max(np.abs(res["f_SteadyState.y"] - 3)) < RTOL*3
    for kind in ("InitialState", "InitialOutput"):
        assert np.max(np.abs(res[f"f_{kind}.y"] - (3 - 2.6*np.exp(-t/0.5)))) < RTOL*3, kind
    assert np.max(np.abs(res["i.y"] - (-1 + 3*t))) < RTOL*2
    assert np.max(np.abs(res["s.y"] - 2)) < RTOL*2 and np.max(np.abs(res["s.yd"])) < RTOL


def test_the_unit_conversions_under_both_names(tmp_path):
    mod = module_of("model M\n  import Modelica.Units.Conversions.*;\n"
                    "  Modelica.SIunits.Conversions.NonSIunits.Temperature_degC Tc = 25;\n"
                    "  Modelica.SIunits.Temperature T = Modelica.SIunits.Conversions.from_degC(Tc);\n"
                    "  Real back = to_degC(T), w = from_rpm(3000), d = to_deg(Modelica.Constants.pi);\n"
                    "  Real b = Modelica.Units.Conversions.to_bar(2e5), v = from_kmh(90), h = to_hour(5400);\n"
                    "  Real x(start = 1, fixed = true);\nequation\n  der(x) = -x;\nend M;\n", tmp_path)
    res = run(mod)
    expected = {"T": 298.15, "back": 25, "w": 3000*math.pi/30, "d": 180, "b": 2, "v": 25, "h": 1.5}
    for name, value in expected.items():
        assert res[name][0] == pytest.approx(value, rel=1e-12), name
    assert mod.UNITS["Tc"] == "degC" and mod.UNITS["T"] == "K"


def test_a_pulse_that_started_before_the_run_is_refused_when_it_runs(tmp_path):
    mod = module_of("model M\n  Modelica.Blocks.Sources.Pulse p(period = 1, startTime = -0.5);\n"
                    "  Real x(start = 0, fixed = true);\nequation\n  der(x) = p.y;\nend M;\n", tmp_path)
    with pytest.raises(SimulationError, match=r"assertion failed at t = 0 s \(Sources.mdl:\d+\): Pulse: mdlsim's "
                                              r"Pulse needs the run to start at or before startTime"):
        run(mod)


def test_an_if_equation_decided_by_the_size_of_an_array(tmp_path):
    """The branches differ in their number of equations: only the one the size picks is kept."""
    text = ("model M\n  parameter Real a[:] = {1, 2};\n  Real x[size(a, 1) - 1](each start = 1, each fixed = true);\n"
            "  Real y;\nequation\n  if size(a, 1) == 1 then\n    y = a[1];\n  else\n"
            "    der(x[1]) = -a[2]*x[1];\n    y = x[1];\n  end if;\nend M;\n")
    res = run(module_of(text, tmp_path))
    assert np.max(np.abs(res["y"] - np.exp(-2*res.t))) < RTOL


def test_the_msl_3_name_of_the_frequency_works_as_the_msl_4_one(tmp_path):
    mod = module_of("model M\n  Modelica.Blocks.Sources.Sine s3(freqHz = 2, amplitude = 3);\n"
                    "  Modelica.Blocks.Sources.Sine s4(f = 2, amplitude = 3);\n"
                    "  Modelica.Electrical.Analog.Sources.SineVoltage v3(V = 2, freqHz = 5);\n"
                    "  Modelica.Electrical.Analog.Basic.Resistor R(R = 1);\n"
                    "  Modelica.Electrical.Analog.Basic.Ground G;\n"
                    "  Real x(start = 0, fixed = true);\nequation\n  connect(v3.p, R.p);\n  connect(R.n, G.p);\n"
                    "  connect(v3.n, G.p);\n  der(x) = s3.y;\nend M;\n", tmp_path)
    res = run(mod, t_end=0.3, n=31)
    for name in ("s3", "s4"):
        assert np.max(np.abs(res[f"{name}.y"] - 3*np.sin(4*np.pi*res.t))) < 1e-12, name
    assert np.max(np.abs(res["v3.v"] - 2*np.sin(10*np.pi*res.t))) < 1e-12


MATH_BLOCKS = {"Sin": np.sin, "Cos": np.cos, "Tan": np.tan, "Asin": np.arcsin, "Acos": np.arccos, "Atan": np.arctan,
               "Sinh": np.sinh, "Cosh": np.cosh, "Tanh": np.tanh, "Exp": np.exp, "Log": np.log, "Log10": np.log10,
               "Sqrt": np.sqrt}


def test_the_math_blocks_on_a_ramp(tmp_path):
    """Each function block of Modelica.Blocks.Math on u = 0.1 + 0.5 t, against numpy; Abs, Sign,
    Max and Min on u - 0.3 (through zero at t = 0.4, with and without events)."""
    blocks = "\n".join(f"  Modelica.Blocks.Math.{b} b{b}(u = 0.1 + 0.5*time);" for b in MATH_BLOCKS)
    mod = module_of(f"model M\n{blocks}\n  Modelica.Blocks.Math.Abs a(u = time - 0.4);\n"
                    "  Modelica.Blocks.Math.Abs ae(u = time - 0.4, generateEvent = true);\n"
                    "  Modelica.Blocks.Math.Sign s(u = time - 0.4);\n"
                    "  Modelica.Blocks.Math.Max mx(u1 = time - 0.4, u2 = 0.2);\n"
                    "  Modelica.Blocks.Math.Min mn(u1 = time - 0.4, u2 = 0.2);\n"
                    "  Real x(start = 0, fixed = true);\nequation\n  der(x) = a.y;\nend M;\n", tmp_path)
    res = run(mod, n=21)
    t = res.t
    for name, fn in MATH_BLOCKS.items():
        assert np.max(np.abs(res[f"b{name}.y"] - fn(0.1 + 0.5*t))) < 1e-12, name
    assert np.max(np.abs(res["a.y"] - np.abs(t - 0.4))) < 1e-12
    assert np.max(np.abs(res["ae.y"] - np.abs(t - 0.4))) < 1e-12
    assert np.max(np.abs(res["s.y"] - np.sign(t - 0.4))) < 1e-12
    assert np.max(np.abs(res["mx.y"] - np.maximum(t - 0.4, 0.2))) < 1e-12
    assert np.max(np.abs(res["mn.y"] - np.minimum(t - 0.4, 0.2))) < 1e-12
    x = np.where(t < 0.4, 0.4*t - t**2/2, 0.08 + (t - 0.4)**2/2)      # the integral of |t - 0.4|
    assert np.max(np.abs(res["x"] - x)) < RTOL
