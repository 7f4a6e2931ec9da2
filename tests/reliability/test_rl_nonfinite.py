"""Non-finite values and user mistakes in a run: said where and when, exit 1 or 2, never an
internal error; a bound a component declares holds in every model composed from it (issue 17)."""
from __future__ import annotations

import pytest

from mdlsim.compiler.pipeline import load

from .conftest import MODEL, ROOT, write_model

SQRT = """
model Sq
  input Real u(start=0);
  output Real y(start=1);
  output Real z;
equation
  der(y) = -y + u;
  z = sqrt(y - 2);
end Sq;
"""


def test_output_turning_nan_fails_with_time_and_variable(tmp_path, cli):
    path = write_model(tmp_path, "Sq", SQRT)
    rc, out, err = cli("simulate", path, "--mode", "forward", "--input", "u=0", "--t-end", "1",
                       "--csv", tmp_path / "o.csv")
    assert rc == 1 and out == ""
    assert "mdlc: error: forward run of Sq: output z is nan at t = 0 s" in err
    line = SQRT.splitlines().index("  z = sqrt(y - 2);") + 1
    assert f"; from the equation z = sqrt(y - 2) (Sq.mdl:{line})" in err     # the equation, where written
    assert not (tmp_path / "o.csv").exists()


def test_keep_going_writes_the_results_with_a_warning(tmp_path, cli):
    path = write_model(tmp_path, "Sq", SQRT)
    rc, out, err = cli("simulate", path, "--mode", "forward", "--input", "u=0", "--t-end", "1",
                       "--csv", tmp_path / "o.csv", "--keep-going")
    assert rc == 0 and "mdlc: warning: forward run of Sq: output z is nan at t = 0 s" in err
    assert (tmp_path / "o.csv").read_text().splitlines()[1].endswith(",nan")


def test_log_of_zero_names_the_time_and_the_variable(tmp_path, cli):
    """z = log(y - 1) with y(0) = 1: -inf at t = 0, not "ComplexInfinity" or "math domain error"."""
    path = write_model(tmp_path, "Lg", SQRT.replace("Sq", "Lg").replace("sqrt(y - 2)", "log(y - 1)"))
    rc, _, err = cli("simulate", path, "--mode", "forward", "--input", "u=0", "--t-end", "1")
    assert rc == 1 and "output z is -inf at t = 0 s" in err


def test_division_by_a_zero_parameter(tmp_path, cli):
    path = write_model(tmp_path, "Div", MODEL.replace("-a*x", "-x/a"))
    rc, _, err = cli("simulate", path, "--mode", "forward", "--input", "u=0", "--t-end", "1", "--set", "a=0")
    assert rc == 1
    assert "the model cannot be evaluated at t = 0 s (a division by zero) with x = 2" in err


def test_finite_time_blow_up(tmp_path, cli):
    path = write_model(tmp_path, "Blow", MODEL.replace("-a*x + u", "x^2 + u").replace("start=2", "start=1"))
    rc, _, err = cli("simulate", path, "--mode", "forward", "--input", "u=0", "--t-end", "2")
    assert rc == 1 and "(a result too large for a number)" in err and "internal error" not in err


def test_zero_parameter_in_an_inverse_run(tmp_path, cli):
    """--set r=0 for a wheel radius the inverse divides by: a located error, not ZeroDivisionError."""
    path = write_model(tmp_path, "Div", MODEL.replace("-a*x + u", "-x + u/a"))
    y = tmp_path / "y.csv"
    y.write_text("t,x,der(x)\n0,1,0\n1,1,0\n2,1,0\n")
    rc, _, err = cli("simulate", path, "--Y", y, "--set", "a=0")
    assert rc == 1
    assert "Decay cannot be evaluated (a division by zero) with the parameters given (a = 0)" in err


@pytest.mark.parametrize("argv, message", [
    (("--dt", "0"), "--dt 0: must be a positive number of seconds"),
    (("--dt", "-1"), "--dt -1: must be a positive number of seconds"),
    (("--t-end", "1e300"), "--t-end 1e+300 with --dt 0.1: 1e+301 points, more than the 1e+08 a run may have"),
])
def test_grid_mistakes(tmp_path, cli, argv, message):
    path = write_model(tmp_path, "Decay", MODEL)
    rc, _, err = cli("simulate", path, "--mode", "forward", "--input", "u=0", *argv)
    assert rc == 2 and f"mdlc: error: {message}" in err


def test_a_cycle_time_of_1e300(tmp_path):
    from mdlsim.stdlib.cycles import Cycle
    from mdlsim.stdlib.simulation import time_grid
    with pytest.raises(ValueError, match="1e\\+301 points of 0.1 s from t = 0 s to 1e\\+300 s, more than the 1e\\+08"):
        time_grid(Cycle("long", [0.0, 1e300], [0.0, 1.0]), 0.1)


COMPONENT = """
package Parts
  model Tank
    Real p(min=0, start=1) "absolute pressure";
    input Real w;
  equation
    der(p) = w;
  end Tank;
end Parts;
"""
COMPOSED = """
model Composed
  input Real w(start=0);
  output Real q "the tank's pressure, named at the top";
  Parts.Tank tank;
equation
  tank.w = w;
  q = tank.p;
end Composed;
"""


def test_bound_declared_in_a_component_holds_in_the_composed_model(tmp_path):
    (tmp_path / "Parts.mdl").write_text(COMPONENT)
    path = write_model(tmp_path, "Composed", COMPOSED)
    mod = load(path, "forward")
    assert mod.STATES == ("q",) and mod.STATE_LIMITS == {"q": (0.0, None)}


def test_composed_basic_powertrain_bounds_the_manifold_pressure():
    """p_i is the state, named at the top without a bound; the manifold's p_i (min = 0) is its
    alias: the bound holds, as in the flat model."""
    models = ROOT / "models"
    flat, composed = (load(models / f"{m}.mdl", "inverse") for m in ("BasicPowertrainFlat", "BasicPowertrain"))
    assert composed.STATE_LIMITS["p_i"] == flat.STATE_LIMITS["p_i"] == (0.0, None)
