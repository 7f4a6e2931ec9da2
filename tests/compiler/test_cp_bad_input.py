"""Bad input of issue 3: each a clear diagnostic (equations by file:line, variables by name), never a
traceback; a Newton solve that fails during a run stops it with the time, the block and the residual."""
from __future__ import annotations

import re

import numpy as np
import pytest

from mdlsim.dsl.diagnostics import MdlError
from mdlsim.stdlib.runtime import SimulationError

from .helpers import analyse_file, module, write

HEAD = """
    model {name}
      parameter Real a = 1;
      input Real u(start=0);
      output Real x(start=1);
"""


def _model(tmp_path, name, body):
    return write(tmp_path, name, HEAD.format(name=name) + body.lstrip("\n") + f"    end {name};\n")


def _clean(err: str) -> None:
    assert "Traceback" not in err and "internal error" not in err


def test_over_determined(tmp_path, cli):
    path = _model(tmp_path, "Over", """
      Real z;
    equation
      der(x) = -a*x + u + z;
      z*z + sin(z) = x;
      exp(z) = x + u;
    """)
    for command in (["info", path], ["compile", path, "--mode", "forward", "-o", tmp_path / "out.py"]):
        rc, out, err = cli(*command)
        assert rc == 1
        _clean(err)
        assert err.startswith(f"{path}: error: the system is over-determined: 3 equations for 2 unknowns")
        # the equation left over, by line and text
        assert re.search(r"not matched to any unknown: line (8 'z\*z \+ sin\(z\) = x'|9 'exp\(z\) = x \+ u')", err)
    assert not (tmp_path / "out.py").exists()


def test_under_determined(tmp_path, cli):
    path = _model(tmp_path, "Under", """
      Real z;
      Real q;
    equation
      der(x) = -a*x + u + z*q;
      z + q = x;
    """)
    rc, out, err = cli("info", path)
    assert rc == 1
    _clean(err)
    assert f"{path}: error: the system is under-determined: 2 equations for 3 unknowns" in err
    assert re.search(r"variables not determined by any equation: (q|z)\b", err)


def test_structurally_singular_system_index_reduction_cannot_fix(tmp_path, cli):
    """z is over-determined by two equations while q and s share one: square, but singular for
    any differentiation (Pantelides would not terminate); both parts are named."""
    path = _model(tmp_path, "Singular", """
      Real z;
      Real q;
      Real s;
    equation
      der(x) = -a*x + u;
      z = sin(x) + u;
      z = cos(x)*u;
      q*s = 1 + u;
    """)
    rc, out, err = cli("info", path)
    assert rc == 1
    _clean(err)
    assert f"{path}: error: the system is structurally singular" in err
    assert re.search(r"line (10|11) 'z = (sin\(x\) \+ u|cos\(x\)\*u)'", err)
    assert "do not determine: q, s" in err or "do not determine: s, q" in err


def test_singular_algebraic_block(tmp_path, cli):
    path = _model(tmp_path, "SingularBlock", """
      Real z;
      Real q;
    equation
      der(x) = -a*x + u + z;
      z + q = x;
      2*z + 2*q = u;
    """)
    rc, out, err = cli("compile", path, "--mode", "forward", "-o", tmp_path / "out.py")
    assert rc == 1
    _clean(err)
    assert f"{path}: error: an algebraic block is singular: its equations do not determine z, q" in err
    assert "line 9 'z + q = x'; line 10 '2*z + 2*q = u'" in err


def test_input_that_no_equation_uses(tmp_path, cli):
    path = _model(tmp_path, "UnusedInput", """
      input Real v(start=0);
    equation
      der(x) = -a*x + u;
    """)
    rc, out, err = cli("info", path)
    assert rc == 1
    _clean(err)
    assert f"{path}:5:14: error: input 'v' is not used by any equation" in err


def test_output_that_no_equation_computes(tmp_path, cli):
    path = _model(tmp_path, "UnusedOutput", """
      output Real y;
    equation
      der(x) = -a*x + u;
    """)
    rc, out, err = cli("info", path)
    assert rc == 1
    _clean(err)
    assert f"{path}:5:15: error: output 'y' is not computed by any equation" in err


def test_der_of_an_input(tmp_path, cli):
    path = _model(tmp_path, "DerInput", """
    equation
      der(x) = -a*x + der(u);
    """)
    rc, out, err = cli("info", path)
    assert rc == 1
    _clean(err)
    assert "der(u) is used but 'u' is an input" in err


NEWTON_FAIL = """
      Real z(start=1);
    equation
      der(x) = 1 + u + 1e-3*z;
      z^2 + z = 2.25 + a - x;
"""


def test_newton_that_stops_converging_during_a_run(tmp_path):
    """z^2 + z = 3.25 - x has a real root while x <= 3.25; x grows like t from 1: the solve fails near
    t = 2.25 and the run stops there with the time, the block (its unknown) and the residual."""
    mod = module(_model(tmp_path, "NewtonFail", NEWTON_FAIL))
    t = np.linspace(0.0, 4.0, 41)
    with pytest.raises(SimulationError) as err:
        mod.simulate(t, np.zeros((1, t.size)), rtol=1e-8)
    message = str(err.value)
    when = re.search(r"does not converge at t = ([0-9.]+) s", message)
    assert when and 2.2 <= float(when.group(1)) <= 2.6, message
    assert "unknowns z" in message
    assert re.search(r"residual [0-9.e+-]+", message) and "nan" not in message


def test_newton_failure_through_the_command_line(tmp_path, cli, monkeypatch):
    path = _model(tmp_path, "NewtonFail", NEWTON_FAIL)
    rc, out, err = cli("simulate", path, "--mode", "forward", "--input", "u=0", "--t-end", "4")
    assert rc == 1
    _clean(err)
    assert "mdlc: error: the Newton solve of" in err and "unknowns z" in err and "t = 2." in err


def test_newton_without_a_solution_at_the_start(tmp_path):
    mod = module(_model(tmp_path, "NoRoot", """
      Real z(start=1);
    equation
      der(x) = -a*x + u + z;
      z^2 + sin(z) = x - 3 + u;
    """))
    with pytest.raises(SimulationError, match=r"unknowns z\) does not converge at t = 0 s \(residual"):
        mod.simulate(np.linspace(0.0, 1.0, 11), np.zeros((1, 11)))


def test_equation_counts_name_the_file_when_analysed(tmp_path):
    path = _model(tmp_path, "Over2", """
      Real z;
    equation
      der(x) = -a*x + u + z;
      z = 2*x + u;
      z = x - u;
    """)
    with pytest.raises(MdlError) as err:
        analyse_file(path)
    text = err.value.render()
    assert text.startswith(str(path)) and "over-determined" in text


def test_a_state_leaving_the_model_domain_is_reported_where_it_happens(tmp_path):
    """x' = -sqrt(x) - 1 from x = 1 reaches x = 0 at t* = 2 - 2 ln 2 = 0.6137 s, where sqrt is
    no longer defined: the error names the solver step there (not the end of the run)."""
    mod = module(write(tmp_path, "Drain", """
        model Drain
          input Real u(start=0);
          Real x(start=1);
        equation
          der(x) = -sqrt(x) - 1 + u;
        end Drain;
    """), "forward")
    t = np.linspace(0.0, 3.0, 31)
    with pytest.raises(SimulationError) as err:
        mod.simulate(t, np.zeros((1, t.size)), rtol=1e-8)
    message = str(err.value)
    assert "the state became NaN or infinite at t = " in message and "non-finite: x" in message
    assert "from the equation der(x) = -sqrt(x) - 1 + u (Drain.mdl:5)" in message, message
    when = float(re.search(r"at t = ([0-9.e+-]+) s", message).group(1))
    assert 2 - 2 * np.log(2) - 1e-3 < when < 2 - 2 * np.log(2) + 0.05
