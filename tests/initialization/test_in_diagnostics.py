"""An initial system that is not balanced is refused with a located message naming the surplus or
missing conditions; a state started from its start value because nothing else fixes it gets a
warning; ``mdlc info`` says how every state gets its initial value."""
from __future__ import annotations

import json

import pytest

from mdlsim.dsl.diagnostics import MdlError
from tests.compiler.helpers import analyse_file, write


def _clean(err: str) -> None:
    assert "Traceback" not in err and "internal error" not in err


UNDER = """
    model UnderInit "two states, one initial equation, both start values only guesses"
      Real x(start = 1, fixed = false);
      Real y(start = 2, fixed = false);
    initial equation
      x + y = 3;
    equation
      der(x) = -x;
      der(y) = x - y;
    end UnderInit;
"""


def test_under_determined_initial_system(tmp_path, cli):
    path = write(tmp_path, "UnderInit", UNDER)
    for command in (["info", path], ["compile", path, "-o", tmp_path / "out.py"]):
        rc, out, err = cli(*command)
        assert rc == 1
        _clean(err)
        # located at the declaration of a variable it does not determine
        assert f"{path}:2:" in err or f"{path}:3:" in err
        assert "the initial system is under-determined: 1 condition for 2 states" in err
        assert "x" in err and "y" in err and "fixed = false" in err
    assert not (tmp_path / "out.py").exists()


def test_under_determined_names_the_variables(tmp_path):
    with pytest.raises(MdlError) as info:
        analyse_file(write(tmp_path, "UnderInit", UNDER))
    diag = info.value.diagnostics[0]
    assert diag.span is not None and diag.span.line in (2, 3)
    text = diag.message + "\n".join(diag.notes)
    assert "not determined" in text and "x" in text and "y" in text


OVER = """
    model OverInit "x is fixed by its start value and by an initial equation"
      parameter Real a = 1;
      Real x(start = 1, fixed = true);
    initial equation
      x = 2;
    equation
      der(x) = -a*x;
    end OverInit;
"""


def test_over_determined_initial_system(tmp_path, cli):
    path = write(tmp_path, "OverInit", OVER)
    rc, out, err = cli("info", path)
    assert rc == 1
    _clean(err)
    assert "the initial system is over-determined: 2 conditions for 1 state" in err
    # the initial equation, by place and text, and the fixed start value it competes with
    assert f"{path}:5:" in err and "'x = 2'" in err
    assert "the start value of 'x' (fixed = true, line 3)" in err


def test_over_determined_by_two_initial_equations(tmp_path, cli):
    path = write(tmp_path, "TwoConditions", """
        model TwoConditions
          Real x;
        initial equation
          der(x) = 0;
          x = 1;
        equation
          der(x) = 1 - x;
        end TwoConditions;
    """)
    rc, out, err = cli("info", path)
    assert rc == 1
    _clean(err)
    assert "the initial system is over-determined: 2 conditions for 1 state" in err
    assert "'der(x) = 0'" in err and "'x = 1'" in err


def test_an_initial_equation_on_a_parameter_only_is_refused(tmp_path, cli):
    path = write(tmp_path, "ParameterCondition", """
        model ParameterCondition
          parameter Real a = 1;
          Real x(start = 1);
        initial equation
          a = 2;
        equation
          der(x) = -a*x;
        end ParameterCondition;
    """)
    rc, out, err = cli("info", path)
    assert rc == 1
    _clean(err)
    assert f"{path}:5:" in err and "'a = 2'" in err and "no variable" in err


INFO = """
    model InfoInit
      parameter Real k = 2;
      Real x(start = 1);
      Real y(start = 3, fixed = true);
      Real z(start = 0.5);
      Real w;
    initial equation
      der(x) = 0;
    equation
      der(x) = k - x;
      der(y) = -y;
      der(z) = -z;
      w = 2*z;
    end InfoInit;
"""


def test_info_says_how_each_state_gets_its_initial_value(tmp_path, cli):
    path = write(tmp_path, "InfoInit", INFO)
    rc, out, err = cli("info", path)
    assert rc == 0, err
    assert "initial values:" in out
    lines = {ln.split(":")[0].strip(): ln for ln in out.splitlines() if ln.startswith("    ")}
    assert "initial equation" in lines["x"] and "der(x) = 0" in lines["x"]
    assert "start value 3 (fixed = true)" in lines["y"]
    assert "start value 0.5" in lines["z"] and "nothing else fixes it" in lines["z"]
    # the warning for z, on stderr, located at its declaration
    assert f"{path}:5:" in err and "warning" in err and "'z'" in err
    rc, out, err = cli("info", path, "--json")
    assert rc == 0
    info = json.loads(out)
    init = info["initialization"]
    assert init["x"]["by"] == "initial equation"
    assert init["y"]["by"] == "fixed start value"
    assert init["z"]["by"] == "start value (not fixed)"


def test_a_model_without_initial_equations_warns_once_per_state(tmp_path):
    compiled = analyse_file(write(tmp_path, "NoInit", """
        model NoInit
          Real x(start = 1);
          Real v;
        equation
          der(x) = v;
          der(v) = -x;
        end NoInit;
    """))
    warnings = compiled.initialization.warnings
    assert sorted(w.message.split("'")[1] for w in warnings) == ["v", "x"]
    assert all(w.severity == "warning" for w in warnings)


def test_check_and_compile_warn_where_a_start_value_is_used(tmp_path, cli):
    """The warning is not only in ``mdlc info``: ``check`` and ``compile`` print it too (a model
    whose state silently starts from its start value was found among published models), and a
    warning alone does not fail the check."""
    path = write(tmp_path, "Half", """
        model Half
          Real x(start = 2);
          Real v(start = 0, fixed = true);
        equation
          der(x) = v;
          der(v) = -x;
        end Half;
    """)
    rc, out, err = cli("check", path)
    _clean(err)
    assert rc == 0 and "ok (model Half)" in out
    assert f"{path}:2:" in err and "warning: the initial value of 'x' is its start value 2" in err
    assert "'v'" not in err and "1 warning in 1 file" in err
    rc, out, err = cli("compile", path, "-o", str(tmp_path / "half.py"))
    _clean(err)
    assert rc == 0 and "warning: the initial value of 'x' is its start value 2" in err
