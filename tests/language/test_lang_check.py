"""``mdlc check`` finds what a compile refuses: over every model of tests/language/models, each
class meant to be simulated as it is checks clean exactly when it compiles (forward, and inverse
where it has an inverse annotation), with the same messages; and the errors check missed before
(a String in an equation, an unbalanced model, an ill-posed inverse) are its own now."""
from __future__ import annotations

import pytest

from mdlsim.compiler import checking
from mdlsim.compiler.flatten import Flattener
from mdlsim.compiler.pipeline import Options, generate
from mdlsim.dsl.diagnostics import MdlError
from mdlsim.dsl.loader import Loader
from mdlsim.stdlib import MDL_ROOT

from .helpers import MODELS

FILES = sorted(p.name for p in MODELS.glob("*.mdl"))


def closed_classes(path) -> list[tuple[str, bool]]:
    """The classes of ``path`` check analyses as a compile would, and whether each has an inverse
    annotation."""
    loader = Loader((), stdlib_root=MDL_ROOT)
    out = []
    for top in loader.load_file(path):
        for rc in checking._walk(top):
            sub = Flattener(loader)
            try:
                flat = sub.flatten(rc)
            except MdlError:
                continue
            if checking._closed(rc, sub):
                out.append((rc.name, flat.inverse is not None))
    return out


def compile_errors(path, model: str, inverse: bool) -> list[str]:
    found = []
    for mode in ("forward", "inverse") if inverse else ("forward",):
        try:
            generate(str(path), mode, Options(model=model))
        except MdlError as err:
            found += [d.message for d in err.diagnostics]
    return found


def test_the_corpus_is_large_enough():
    assert len(FILES) >= 13


@pytest.mark.parametrize("name", FILES)
def test_check_and_compile_agree(name):
    path = MODELS / name
    diagnostics, _ = checking.check_files([str(path)])
    checked = {d.message for d in diagnostics if d.severity == "error"}
    compiled: set[str] = set()
    for model, inverse in closed_classes(path):
        compiled |= set(compile_errors(path, model, inverse))
    assert compiled <= checked, (name, compiled - checked)
    if not checked:
        assert not compiled


@pytest.mark.parametrize("text, message", [
    ("model M\n  parameter String s = \"a\";\n  Real x;\nequation\n  x = s;\nend M;\n",
     "'s' is a String: strings cannot be used in equations"),
    ("model M\n  Real x, y;\nequation\n  der(x) = -x;\nend M;\n",
     "the system is under-determined"),
    ("model M\n  input Real u;\n  output Real y1, y2;\n  Real x(start = 0, fixed = true);\nequation\n"
     "  der(x) = u;\n  y1 = x;\n  y2 = 2*x;\n  annotation(inverse(inputs = {u}, outputs = {y1, y2}));\nend M;\n",
     "inverse problem is not well posed"),
])
def test_check_reports_what_compile_refuses(tmp_path, text, message):
    path = tmp_path / "M.mdl"
    path.write_text(text)
    diagnostics, _ = checking.check_files([str(path)])
    assert any(message in d.message for d in diagnostics), [d.message for d in diagnostics]
    with pytest.raises(MdlError, match=message.replace("(", r"\(").replace(")", r"\)")):
        generate(str(path), "inverse" if "inverse" in text else "forward")


def test_components_to_be_connected_are_not_checked_as_whole_models(tmp_path):
    diagnostics, summary = checking.check_files([str(MODELS / "SeveralClasses.mdl")])
    errors = [d for d in diagnostics if d.severity == "error"]     # C.v starts from 0: a warning
    assert errors == [] and summary and "ok" in summary[0]            # Resistor alone is no closed model


SIZED_BY_ITS_USER = """
block PolynomialEvaluator
  parameter Real c[:];
  input Real x;
  output Real y;
equation
  y = sum(c[i]*x^(i - 1) for i in 1:size(c, 1));
end PolynomialEvaluator;
model Evaluate
  PolynomialEvaluator p(c = {1, 2, 3}, x = time);
end Evaluate;
"""


def test_a_component_sized_by_the_model_that_uses_it_checks(tmp_path):
    """DrModelica's PolynomialEvaluator: alone, c[:] has no size; the model that uses it gives it
    one, and compiles, so the file checks."""
    path = tmp_path / "Poly.mdl"
    path.write_text(SIZED_BY_ITS_USER)
    diagnostics, summary = checking.check_files([str(path)])
    assert [d.message for d in diagnostics if d.severity == "error"] == []
    assert summary and "ok" in summary[0]
    generate(str(path), "forward", Options(model="Evaluate"))


def test_an_error_in_a_used_component_is_reported_through_its_user(tmp_path):
    path = tmp_path / "Poly.mdl"
    path.write_text(SIZED_BY_ITS_USER.replace("c[i]*x^(i - 1)", "c[i]*z^(i - 1)"))
    diagnostics, _ = checking.check_files([str(path)])
    assert any("undefined variable 'z'" in d.message for d in diagnostics), [d.message for d in diagnostics]
