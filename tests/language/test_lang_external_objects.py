"""External objects (Modelica 12.9.7): a vector table made by its C constructor (models/c/vectortable.c)
from parameters at the start of the run, passed to the C interpolation, destroyed at the end of the
run (also one that fails), against numpy's interpolation and its integral; what is refused."""
from __future__ import annotations

import ctypes

import numpy as np
import pytest

from mdlsim.stdlib.runtime import external_objects, functions

from mdlsim.compiler.pipeline import Options, generate, import_text

from .helpers import RTOL, forward, messages, model_path, relative_error

PATH = model_path("ExternalObjects.mdl")
MODEL = "ExternalObjects.IntegrateInterpolated"
NODES, VALUES = [0.0, 2.0, 4.0, 6.0, 8.0], [0.0, 0.0, 2.0, 0.0, 0.0]


def _run(t, p=None, **options):
    mod = forward(PATH, MODEL)
    return mod.simulate(t, np.zeros((0, t.size)), p=p, rtol=1e-10, atol=1e-12, max_step=0.05, **options)


def _library():
    """The C library's counters (the same library the run loaded, by its path)."""
    path = next(lib for lib, name in functions._C_FUNCTIONS if name == "createVectorTable")
    lib = ctypes.CDLL(path)
    return lib.vectorTablesMade, lib.vectorTablesAlive


def test_the_table_interpolates_in_c_against_numpy():
    t = np.linspace(0.0, 6.0, 121)
    res = _run(t)
    assert relative_error(res["y"], np.interp(t, NODES, VALUES)) < RTOL
    assert relative_error(res["r"], np.interp(2 * t, [0.0, 1.0, 3.0], [-1.0, 1.0, 3.0])) < RTOL
    # the integral of the triangle up to t, in closed form: 4 at t = 6
    expected = np.where(t < 2, 0.0, np.where(t < 4, (t - 2) ** 2 / 2, 4 - (6 - t) ** 2 / 2))
    assert relative_error(res["z"], expected) < RTOL
    assert res["z"][-1] == pytest.approx(4.0, rel=1e-8)


def test_the_objects_are_made_from_the_parameters_and_destroyed_at_the_end():
    t = np.linspace(0.0, 6.0, 61)
    _run(t[:3])
    made, alive = _library()
    # (objects made outside a run, by another test's module functions, live on: counted before)
    before, alive_before, live_before = made(), alive(), external_objects.live()
    res = _run(t, p={"scale": 3.0})
    assert relative_error(res["y"], np.interp(t, NODES, [3 * v for v in VALUES])) < RTOL
    assert res.stats["external_objects"] >= 2           # the two tables (each parameters() call makes them)
    assert made() >= before + 2
    assert alive() == alive_before and external_objects.live() == live_before


def test_the_objects_are_destroyed_when_the_run_fails():
    t = np.linspace(0.0, 6.0, 61)
    _run(t[:3])
    made, alive = _library()
    before, alive_before, live_before = made(), alive(), external_objects.live()
    with pytest.raises(ValueError, match="must be finite"):       # scipy refuses the start state
        _run(t, x0=[np.nan])
    assert made() > before and alive() == alive_before and external_objects.live() == live_before


def test_an_inverse_run_with_an_external_object():
    text, _ = generate(PATH, "inverse", Options(model="ExternalObjects.InverseInterpolated"))
    mod = import_text(text, "mdlsim_language_external_objects_inverse")
    t = np.linspace(0.0, 6.0, 61)
    live_before = external_objects.live()
    res = mod.simulate(t, {"z": np.vstack([np.sin(t), np.cos(t)])})
    # u = z' + z - table(t)
    assert relative_error(res["u"], np.cos(t) + np.sin(t) - np.interp(t, NODES, VALUES)) < RTOL
    assert res.stats["external_objects"] >= 1 and external_objects.live() == live_before


CORPUS_LIKE = {
    "P/package.mdl": "package P\nend P;\n",
    "P/Table.mdl": """within P;
type Table
  extends ExternalObject;
  function constructor
    input Real ybar[:, 2];
    output Table table;
    external "C" table = createVectorTable(ybar, size(ybar, 1))
      annotation(IncludeDirectory = "modelica://P/source", Include = "#include \\"VectorTable.c\\"");
  end constructor;
  function destructor
    input Table table;
    external "C" destroyVectorTable(table)
      annotation(IncludeDirectory = "modelica://P/source", Include = "#include \\"VectorTable.c\\"");
  end destructor;
end Table;
""",
    "P/M.mdl": """within P;
model M
  parameter Table t = Table(ybar = [0, 0; 1, 1]);
  Real y;
equation
  y = time;
end M;
""",
}


def test_a_missing_c_source_is_refused_naming_the_file(tmp_path):
    for name, text in CORPUS_LIKE.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    found = messages(str(tmp_path / "P" / "M.mdl"), "P.M")
    assert (7, 5, "the file 'VectorTable.c' of the Include annotation of 'P.Table.constructor' is not found "
                  f"(looked in {tmp_path / 'P' / 'source'})") in found


@pytest.mark.parametrize("declaration, message", [
    ("Table t = Table(ybar = [0, 0; 1, 1]);", "the external object 't' (Q.Table) must be a parameter bound to its "
                                              "constructor, parameter Table t = Table(...) (Modelica 12.9.7)"),
    ("parameter Table t;", "the external object 't' (Q.Table) must be a parameter bound to its constructor, "
                           "parameter Table t = Table(...) (Modelica 12.9.7)"),
])
def test_an_external_object_that_is_not_a_bound_parameter_is_refused(tmp_path, declaration, message):
    path = tmp_path / "Q.mdl"
    path.write_text(CORPUS_LIKE["P/Table.mdl"].replace("within P;\n", "package Q\n").replace("//P/", "//Q/")
                    + "model M\n  "
                    + declaration + "\n  Real y = time;\nend M;\nend Q;\n")
    assert [m for _, _, m in messages(str(path), "Q.M")] == [message]


def test_an_external_object_without_a_constructor_is_refused(tmp_path):
    path = tmp_path / "B.mdl"
    path.write_text("package B\n  type Bare\n    extends ExternalObject;\n  end Bare;\n  model M\n"
                    "    parameter Bare b = Bare(1);\n    Real y = time;\n  end M;\nend B;\n")
    assert messages(str(path), "B.M") == [(6, 24, "the external object 'B.Bare' has no function 'constructor' "
                                                  "(Modelica 12.9.7)")]
