"""Scoping as Modelica's chapter 5 has it: several classes in a file, classes nested in packages
and models, a package file naming itself by its full name, inherited nested classes, imports,
encapsulated classes and ``--model A.B``; each model simulated against its analytic solution."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .helpers import RTOL, messages, model_path, relative_error, simulate


def test_several_classes_in_one_file():
    res = simulate(model_path("SeveralClasses.mdl"), "RCCircuit", t_end=0.5)
    assert relative_error(res["C.v"], 10*(1 - np.exp(-res.t/0.1))) < RTOL
    assert relative_error(res["R.v"], 10*np.exp(-res.t/0.1)) < RTOL


def test_the_model_of_a_file_that_starts_with_its_connector_is_its_top_model():
    """Without --model, the classic circuit file (connector Pin first) runs RCCircuit, the one model
    no other class of the file uses."""
    res = simulate(model_path("SeveralClasses.mdl"), None, t_end=0.5)
    assert relative_error(res["C.v"], 10*(1 - np.exp(-res.t/0.1))) < RTOL


def test_a_file_of_several_unused_models_after_its_connector_asks_for_one(tmp_path):
    text = Path(model_path("SeveralClasses.mdl")).read_text() + "\nmodel Other\n  Real x(start = 1, fixed = true);\n" \
        "equation\n  der(x) = -x;\nend Other;\n"
    (tmp_path / "Two.mdl").write_text(text)
    assert messages(str(tmp_path / "Two.mdl")) == [(0, 0, (
        "this file defines several models that no other of its classes uses (RCCircuit, Other): name the one to "
        "run with --model"))]


def test_a_class_nested_in_packages_is_the_model():
    res = simulate(model_path("NestedPackages.mdl"), "Circuits.Examples.RL", t_end=1.0)
    assert relative_error(res["L.i"], 1.5*(1 - np.exp(-4*res.t))) < RTOL


def test_a_package_file_names_itself_by_its_full_name():
    res = simulate(model_path("Thermal/package.mdl"), "Thermal.Cooling", t_end=4.0)
    assert relative_error(res["T"], 293.15 + 70*np.exp(-0.5*res.t)) < RTOL


def test_a_file_of_a_package_sees_the_package_file_classes_and_constants():
    res = simulate(model_path("Thermal/TwoBodies.mdl"), t_end=2.0)
    energy, d0, rate = 400 + 3*293.15, 400 - 293.15, 2*(1 + 1/3)
    d = d0*np.exp(-rate*res.t)
    assert relative_error(res["T1"], (energy + 3*d)/4) < RTOL
    assert relative_error(res["T2"], (energy - d)/4) < RTOL


def test_a_class_nested_in_a_base_class_is_inherited():
    res = simulate(model_path("InheritedClasses.mdl"), "Lib.Derived", t_end=1.0)
    assert relative_error(res["x"], np.exp(-3*res.t)) < RTOL


def test_the_innermost_class_of_a_name_is_found_first():
    res = simulate(model_path("InheritedClasses.mdl"), "Lib.Shadowing", t_end=1.0)
    assert relative_error(res["x"], np.exp(-4*res.t)) < RTOL


def test_imports_in_every_form():
    res = simulate(model_path("Imports.mdl"), "UsesImports", t_end=1.0)
    assert relative_error(res["v1"], np.exp(-2*res.t)) < RTOL
    assert relative_error(res["v2"], 2*np.exp(-3*res.t)) < RTOL
    assert relative_error(res["v3"], 3*np.exp(-5*res.t)) < RTOL


def test_an_encapsulated_class_does_not_see_its_enclosing_classes():
    assert messages(model_path("Encapsulated.mdl"), "P.M") == [(5, 5, "unknown class 'Length'")]


def test_a_class_the_file_does_not_have_is_named_with_the_nested_names():
    assert messages(model_path("NestedPackages.mdl"), "Circuits.Examples.LR") == [
        (0, 0, "no class 'Circuits.Examples.LR' in this file (did you mean 'Circuits.Examples.RL'?)")]


def test_short_connector_classes_connect_like_connectors():
    res = simulate(model_path("ShortClasses.mdl"), "Blocks.Loop", t_end=1.0)
    assert relative_error(res["i.y"], np.exp(-2*res.t)) < RTOL


def test_a_short_connector_class_gives_its_causality():
    from .helpers import forward
    mod = forward(model_path("ShortClasses.mdl"), "Blocks.Open")
    assert mod.INPUTS == ("u",) and mod.OUTPUTS == ("y",)
    t = np.linspace(0, 1, 11)
    res = mod.simulate(t, np.sin(t)[None, :])
    assert relative_error(res["y"], 3*np.sin(t)) < RTOL


def test_a_class_named_like_a_section_keyword_is_a_type(tmp_path):
    """DrModelica's classes IfEquation, Equations, Algorithms are types of components there, not
    misspelt section keywords (the misspelling is still reported where no such class exists)."""
    path = tmp_path / "Sections.mdl"
    path.write_text("model Equations\n  Real x(start = 2, fixed = true);\nequation\n  der(x) = -x;\nend Equations;\n"
                    "model Top\n  Equations a;\nend Top;\n")
    res = simulate(str(path), "Top", t_end=1.0)
    assert relative_error(res["a.x"], 2*np.exp(-res.t)) < RTOL
