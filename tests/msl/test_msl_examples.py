"""The MSL's own examples as published (tests/msl/examples: MSL 4.0's files without their graphical
annotations), each in a user's folder laid out as the MSL (Modelica/Mechanics/Rotational/Examples/
First.mdl, 'within Modelica.Mechanics.Rotational.Examples;'): names relative to the enclosing MSL
packages (Rotational.Components.Inertia, SI.Torque through the MSL's 'import Modelica.Units.SI;' of
Modelica.Mechanics) are looked up in the shipped subset, and 'extends Modelica.Icons.Example;' is
the empty class it is. Each against the closed form, or scipy's solve_ivp on the hand-flattened
equations, to 1e-6 relative to each variable's magnitude. Then the messages: a user's folder
'Modelica' that redefines a class of the subset, an unknown class of the user's inside it, and a
parameter with only a start value (the MSL's FirstOrder.T), which warns and keeps its start value."""
from __future__ import annotations

import functools
import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mdlsim.compiler import checking
from mdlsim.compiler.pipeline import Options, generate, import_text, load

EXAMPLES = Path(__file__).resolve().parent / "examples"
ROTATIONAL = EXAMPLES / "Modelica/Mechanics/Rotational/Examples"
TRANSLATIONAL = EXAMPLES / "Modelica/Mechanics/Translational/Examples"
RTOL = 1e-6
#: the integrator's tolerances for the runs compared with references
SOLVER_TOL = 1e-11
REFERENCE_TOL = 1e-12
T_END = 1.0                     # the examples' experiment(StopTime = 1)
N_POINTS = 201
INITIAL_CONDITIONS_END = 5.0    # its experiment(StopTime = 5)


@functools.lru_cache(maxsize=None)
def _run_for(path: Path, t_end: float):
    source, _ = generate(str(path), "forward", Options())
    mod = import_text(source, f"mdlsim_msl_example_{path.stem}")
    t = np.linspace(0.0, t_end, N_POINTS)
    return mod.simulate(t, np.zeros((len(mod.INPUTS), N_POINTS)), rtol=SOLVER_TOL, atol=SOLVER_TOL)


def _run(path: Path):
    return _run_for(path, T_END)


def relative_error(ours, reference) -> float:
    ours, reference = np.asarray(ours, dtype=float), np.asarray(reference, dtype=float)
    return float(np.max(np.abs(ours - reference)) / max(np.max(np.abs(reference)), 1e-12))


def reference(rhs, x0):
    t = np.linspace(0.0, T_END, N_POINTS)
    sol = solve_ivp(rhs, (0.0, T_END), x0, t_eval=t, method="DOP853", rtol=REFERENCE_TOL, atol=REFERENCE_TOL)
    assert sol.success
    return sol.y


def drive_train(t, x):
    """Rotational First and FirstGrounded, flattened by hand: inertia1 (Jmotor 0.1) turns through the
    ideal gear (ratio 10) with inertia2 (J 2) as one body, J = 2 + 0.1*10^2; the damper (d 10)
    holds inertia2 to the housing, the spring (c 1e4) joins it to inertia3 (Jload 2); the
    torque is 10*sin(2*pi*5*t)."""
    phi2, w2, phi3, w3 = x
    tau = 10*math.sin(2*math.pi*5*t)
    spring = 1e4*(phi3 - phi2)
    return [w2, (10*tau + spring - 10*w2)/(2 + 0.1*10**2), w3, -spring/2]


@pytest.mark.parametrize("name", ["First", "FirstGrounded"])
def test_rotational_first_as_published(name):
    res = _run(ROTATIONAL / f"{name}.mdl")
    phi2, w2, phi3, w3 = reference(drive_train, [0.0, 0.0, 0.0, 0.0])
    assert relative_error(res["inertia2.w"], w2) < RTOL
    assert relative_error(res["inertia3.w"], w3) < RTOL
    assert relative_error(res["inertia3.phi"], phi3) < RTOL
    assert relative_error(res["inertia1.w"], 10*w2) < RTOL          # through the gear
    # the torque the damper holds inertia2 with, and the spring's: the published plot's variables
    assert relative_error(res["damper.tau"], -10*w2) < RTOL
    assert relative_error(res["spring.tau"], 1e4*(phi3 - phi2)) < RTOL


def test_translational_sign_convention_as_published():
    """A force of 1 N on a mass of 1 kg, pushing at flange_a, pulling at flange_b, or through a
    source whose arrow points the other way: a = 1, v = t, s = t^2/2 in all three (the example's
    documentation: v = 1 m/s and s = 0.5 m after 1 s)."""
    res = _run(TRANSLATIONAL / "SignConvention.mdl")
    t = np.asarray(res.t)
    for k in (1, 2, 3):
        assert relative_error(res[f"mass{k}.v"], t) < RTOL
        assert relative_error(res[f"mass{k}.s"], t**2/2) < RTOL
    assert abs(res["mass1.s"][-1] - 0.5) < 1e-9


def test_translational_oscillator_as_published():
    """Masses of 1 kg on springs of 1e4 N/m to a housing at s0 = 1 (spring length 1, mass length 1:
    rest at s = -0.5), driven by sin(2*pi*15.9155*t) N (close to the resonance at 100 rad/s), the
    second with a damper of 10 N.s/m beside its spring: x = s + 0.5, x'' = F - 1e4*x - d*x'."""
    res = _run(TRANSLATIONAL / "Oscillator.mdl")
    for k, d in ((1, 0.0), (2, 10.0)):
        x, v = reference(lambda t, y, d=d: [y[1], math.sin(2*math.pi*15.9155*t) - 1e4*y[0] - d*y[1]], [0.0, 0.0])
        assert relative_error(res[f"mass{k}.s"], x - 0.5) < RTOL
        assert relative_error(res[f"mass{k}.v"], v) < RTOL


def test_translational_damper_as_published():
    """mass1 (3 m, 10 m/s) against a damper of 25 N.s/m: v = 10 exp(-25 t), s = 3 + 0.4 (1 -
    exp(-25 t)); mass2 with a spring (c 1, length 1, housing at 4.5) beside its damper, and mass3
    on a SpringDamper of the same values: x'' = (3 - s) - 25 v, the same motion."""
    res = _run(TRANSLATIONAL / "Damper.mdl")
    t = np.asarray(res.t)
    assert relative_error(res["mass1.v"], 10*np.exp(-25*t)) < RTOL
    assert relative_error(res["mass1.s"], 3 + 0.4*(1 - np.exp(-25*t))) < RTOL
    s, v = reference(lambda _t, y: [y[1], (3 - y[0]) - 25*y[1]], [3.0, 10.0])
    for k in (2, 3):
        assert relative_error(res[f"mass{k}.s"], s) < RTOL
        assert relative_error(res[f"mass{k}.v"], v) < RTOL


def test_translational_initial_conditions_as_published():
    """Two chains. m3 (length 3, at 4.5) and m4 (length 5, at 12.5) start where the spring s2 (c 1e3,
    length 2, housing at 1) and the spring-damper sd2 (length 4) are relaxed: they stay there. m1
    (length 1) and m2 (length 2) are placed by the springs' fixed relative positions: s1 (c 1e3,
    length 1, housing at -1) at 0.5 gives s1 = 0, sd1 (c 111, d 1, length 1) at 1 gives s2 = 2.5;
    then a1 = -1e3 (s1 - 0.5) + f, a2 = -f, f = 111 (s2 - s1 - 2.5) + (v2 - v1)."""
    res = _run_for(TRANSLATIONAL / "InitialConditions.mdl", INITIAL_CONDITIONS_END)

    def rhs(_t, x):
        s1, v1, s2, v2 = x
        f = 111*(s2 - s1 - 2.5) + (v2 - v1)
        return [v1, -1e3*(s1 - 0.5) + f, v2, -f]
    t = np.linspace(0.0, INITIAL_CONDITIONS_END, N_POINTS)
    ref = solve_ivp(rhs, (0.0, t[-1]), [0.0, 0.0, 2.5, 0.0], t_eval=t, method="DOP853", rtol=REFERENCE_TOL,
                    atol=REFERENCE_TOL).y
    for k, name in enumerate(("m1.s", "m1.v", "m2.s", "m2.v")):
        assert relative_error(res[name], ref[k]) < RTOL, name
    assert np.allclose(res["m3.s"], 4.5, rtol=1e-12) and np.allclose(res["m4.s"], 12.5, rtol=1e-12)


def _write(root: Path, relative: str, text: str) -> Path:
    path = root / relative
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


TINY = """within Modelica.Mechanics.Rotational.Examples;
model Tiny "an MSL-style example kept in the MSL's folder layout"
  extends Modelica.Icons.Example;
  Rotational.Components.Inertia inertia(J = 1, phi(start = 0, fixed = true), w(start = 1, fixed = true));
end Tiny;
"""


def test_a_users_modelica_folder_adds_its_examples_to_the_shipped_package(tmp_path):
    path = _write(tmp_path, "Modelica/Mechanics/Rotational/Examples/Tiny.mdl", TINY)
    ok = f"{path}: ok (model Modelica.Mechanics.Rotational.Examples.Tiny)"
    assert checking.check_files([str(path)]) == ([], [ok])
    source, _ = generate(str(path), "forward", Options())
    res = import_text(source, "mdlsim_msl_example_tiny").simulate(np.linspace(0, 1, 11), np.zeros((0, 11)))
    assert relative_error(res["inertia.phi"], np.linspace(0, 1, 11)) < RTOL        # phi = w t, w = 1


def test_a_users_modelica_folder_that_redefines_a_class_of_the_subset_is_refused(tmp_path):
    path = _write(tmp_path, "Modelica/Mechanics/Rotational/Examples/Tiny.mdl", TINY)
    mine = _write(tmp_path, "Modelica/Mechanics/Rotational/Components.mdl",
                  "within Modelica.Mechanics.Rotational;\npackage Components\n  model Inertia\n  end Inertia;\n"
                  "end Components;\n")
    diagnostics, _ = checking.check_files([str(path)])
    assert [(d.file, d.message) for d in diagnostics] == [(str(mine), (
        "this file defines 'Modelica.Mechanics.Rotational.Components', a class of mdlsim's Modelica subset: "
        "a folder 'Modelica' of your own may add classes to the shipped Modelica package (an Examples package, "
        "say), but not redefine its classes; rename your package, or remove this file (see docs/language.md, "
        "'The Modelica subset')"))]
    assert diagnostics[0].notes == (f"(while looking up 'Rotational.Components.Inertia' for {path}:4:3)",)


def test_unknown_names_inside_a_users_modelica_folder_are_told_apart_from_the_subsets(tmp_path):
    path = _write(tmp_path, "Modelica/Mechanics/Rotational/Examples/Tiny.mdl", TINY.replace(
        "end Tiny;", "  Rotational.Components.Inertiaa other(J = 1);\n  Examples.Nope nope;\nend Tiny;"))
    diagnostics, _ = checking.check_files([str(path)])
    assert [(d.span.line, d.message) for d in diagnostics] == [
        (5, "'Modelica.Mechanics.Rotational.Components.Inertiaa' is not in mdlsim's Modelica subset "
            "(see docs/language.md, 'The Modelica subset') (did you mean 'Inertia'?)"),
        (6, "unknown class 'Examples.Nope': 'Modelica.Mechanics.Rotational.Examples' has no class 'Nope'")]


def test_the_icons_of_the_msl_in_a_users_package(tmp_path):
    """Icons are empty: a package, function, record and block extending them, with the MSL 3 name
    Library too; y = 2 exp(-t) (der(x) = -f(x)/2 with f(x) = 2 x)."""
    path = _write(tmp_path, "Circuits.mdl", """package Circuits
  extends Modelica.Icons.Library;
  package Examples
    extends Modelica.Icons.ExamplesPackage;
    function twice "doubles"
      extends Modelica.Icons.Function;
      input Real x;
      output Real y;
    algorithm
      y := 2*x;
    end twice;
    record Data
      extends Modelica.Icons.Record;
      parameter Real L = 2;
    end Data;
    block Decay
      extends Modelica.Blocks.Icons.Block;
      Modelica.Blocks.Interfaces.RealOutput y;
      parameter Data data;
      Real x(start = 1, fixed = true);
    equation
      der(x) = -twice(x)/data.L;
      y = 2*x;
    end Decay;
    model Run
      extends Modelica.Icons.Example;
      Decay decay;
    end Run;
  end Examples;
end Circuits;
""")
    source, _ = generate(str(path), "forward", Options(model="Circuits.Examples.Run"))
    t = np.linspace(0, 1, 11)
    res = import_text(source, "mdlsim_msl_example_icons").simulate(t, np.zeros((0, 11)), rtol=SOLVER_TOL,
                                                                     atol=SOLVER_TOL)
    assert relative_error(res["decay.y"], 2*np.exp(-t)) < RTOL


def test_a_parameter_with_only_a_start_value_warns_and_keeps_it(tmp_path):
    """As the MSL's FirstOrder.T (start = 1, no value) in a published model that leaves it unset:
    the start value is the value, as in Dymola and OpenModelica, with a warning naming it."""
    path = _write(tmp_path, "FirstOrderNoT.mdl", """model FirstOrderNoT
  Modelica.Blocks.Sources.Constant c(k = 1);
  Modelica.Blocks.Continuous.FirstOrder firstOrder(initType = Modelica.Blocks.Types.Init.InitialOutput);
  parameter Real p(start = 2);
  Real x(start = 0, fixed = true);
equation
  connect(c.y, firstOrder.u);
  der(x) = p;
end FirstOrderNoT;
""")
    diagnostics, summary = checking.check_files([str(path)])
    assert summary == [f"{path}: ok (model FirstOrderNoT)"]
    found = {d.message: d for d in diagnostics}
    assert sorted(found) == [
        "parameter 'firstOrder.T' has no value: its start value 1 is used (give it a value: firstOrder(T = 1))",
        "parameter 'p' has no value: its start value 2 is used (give it a value: p = 2)"]
    assert {d.severity for d in diagnostics} == {"warning"}
    assert found["parameter 'p' has no value: its start value 2 is used (give it a value: p = 2)"].span.line == 4
    assert found[sorted(found)[0]].span.file.endswith("Modelica/Blocks/Continuous.mdl")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mod = load(path, use_cache=False)
    assert sorted(str(w.message).split(": ", 1)[1] for w in caught if w.category is UserWarning) == sorted(found)
    t = np.linspace(0, 1, 11)
    res = mod.simulate(t, np.zeros((0, 11)), rtol=SOLVER_TOL, atol=SOLVER_TOL)
    assert relative_error(res["firstOrder.y"], 1 - np.exp(-t)) < RTOL       # T = 1, y(0) = 0
    assert relative_error(res["x"], 2*t) < RTOL
