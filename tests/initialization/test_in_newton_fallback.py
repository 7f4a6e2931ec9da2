"""An initial system whose Newton solve from the start values is singular on the way: scipy's
MINPACK solvers from the same start values, with a warning; a located error when they fail too.
Each against the closed-form steady state."""
from __future__ import annotations

import numpy as np
import pytest

from mdlsim.stdlib.common import SimulationError
from tests.compiler.helpers import module, write

QUIESCENT = """
    model QuiescentModified "Lotka-Volterra in steady state (Modelica by Example), gamma and delta modified"
      parameter Real alpha = 0.1;
      parameter Real beta = 0.02;
      parameter Real gamma = 0.3;
      parameter Real delta = 0.01;
      Real x(start = 10);
      Real y(start = 10);
    initial equation
      der(x) = 0;
      der(y) = 0;
    equation
      der(x) = x*(alpha - beta*y);
      der(y) = y*(delta*x - gamma);
    end QuiescentModified;
"""


@pytest.fixture(scope="module")
def quiescent(tmp_path_factory):
    return module(write(tmp_path_factory.mktemp("fallback"), "QuiescentModified", QUIESCENT))


def test_singular_newton_step_falls_back_to_the_steady_state_the_start_points_to(quiescent):
    """From (10, 10) Newton's first step lands on (15, 2.5), where the Jacobian is singular
    (det = (alpha - beta y)(delta x - gamma) + beta delta x y = 0). The non-trivial steady state
    is x = gamma/delta = 30, y = alpha/beta = 5, and the run stays there."""
    t = np.linspace(0.0, 5.0, 11)
    with pytest.warns(RuntimeWarning) as caught:
        res = quiescent.simulate(t, None, rtol=1e-10, atol=1e-12)
    messages = [str(w.message) for w in caught]
    assert any("the Newton solve of init0 (unknowns x, y) is singular at t = 0 s; solved instead by "
               "scipy.optimize.root ('hybr') from the start values: (30, 5)" in m for m in messages), messages
    assert np.max(np.abs(res["x"] / (0.3 / 0.01) - 1.0)) < 1e-12
    assert np.max(np.abs(res["y"] / (0.1 / 0.02) - 1.0)) < 1e-12


def test_fallback_point_by_point_for_a_batch_of_parameters(quiescent):
    gamma, delta = np.array([0.3, 0.4, 0.2]), np.array([0.01, 0.02, 0.04])
    with pytest.warns(RuntimeWarning, match="at each of 3 points"):
        x0 = quiescent.initial_state({"gamma": gamma, "delta": delta})
    np.testing.assert_allclose(x0[0], gamma / delta, rtol=1e-12)
    np.testing.assert_allclose(x0[1], 0.1 / 0.02, rtol=1e-12)


NO_ROOT = """
    model NoSteadyState "x' = x^2 + y^2 + 1 > 0 never vanishes; Newton's matrix is singular at the start (0, 0)"
      Real x(start = 0);
      Real y(start = 0);
    initial equation
      der(x) = 0;
      der(y) = 0;
    equation
      der(x) = x^2 + y^2 + 1;
      der(y) = x - y;
    end NoSteadyState;
"""


def test_no_root_keeps_the_singular_error(tmp_path):
    mod = module(write(tmp_path, "NoSteadyState", NO_ROOT))
    with pytest.raises(SimulationError) as err:
        mod.initial_state()
    message = str(err.value)
    assert message.startswith("the Newton solve of init0 (unknowns x, y) is singular at t = 0 s; "
                              "scipy.optimize.root ('hybr', then 'lm') from the start values does not "
                              "find a root either (residual "), message


def test_no_root_through_the_command_line(tmp_path, cli):
    rc, out, err = cli("simulate", write(tmp_path, "NoSteadyState", NO_ROOT), "--t-end", "1")
    assert rc == 1 and "Traceback" not in err
    assert "mdlc: error: the Newton solve of init0 (unknowns x, y) is singular at t = 0 s;" in err
    assert "does not find a root either" in err


def test_the_fallback_is_a_warning_of_the_command_line(tmp_path, cli):
    rc, out, err = cli("simulate", write(tmp_path, "QuiescentModified", QUIESCENT), "--t-end", "1")
    assert rc == 0, err
    assert ("mdlc: warning: the Newton solve of init0 (unknowns x, y) is singular at t = 0 s; solved instead "
            "by scipy.optimize.root ('hybr') from the start values: (30, 5)") in err
    assert "RuntimeWarning" not in err and "x: 30 .. 30" in out
