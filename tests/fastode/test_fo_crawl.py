"""The compiled integrator stops a run that crawls (a right-hand side that jumps without an event:
a switch under noEvent at a sliding point) with the scipy integrators' message, instead of
taking millions of tiny steps; a run that needs many steps but advances is not stopped.
(slow: numba's first compile of the kernel)"""
from __future__ import annotations

import numpy as np
import pytest

from mdlsim.compiler.pipeline import load
from mdlsim.stdlib.common import SimulationError
from tests.compiler.helpers import write

pytestmark = pytest.mark.slow

SLIDING = """
    model Sliding "Modelica by Example's Decay5: x slides on x = 1 from t = 1 s"
      Real x;
    initial equation
      x = 2;
    equation
      der(x) = if noEvent(x >= 1) then -1 else 1;
    end Sliding;
"""


@pytest.mark.parametrize("method", ["compiled", "LSODA"])
def test_a_run_that_crawls_at_a_sliding_point_stops_with_the_place(tmp_path, method):
    mod = load(write(tmp_path, "Sliding", SLIDING), "forward")
    with pytest.raises(SimulationError, match=r"^the solver crawls at t = 1(\.0+\d*)? s .*20000 steps advanced"):
        mod.simulate(np.linspace(0.0, 2.0, 201), None, rtol=1e-9, atol=1e-9, method=method)


def test_a_long_run_of_small_steps_that_advances_is_not_a_crawl(tmp_path):
    """x' = -1000 (x - cos t) over 200 s on DOPRI5: stiff-stable steps of ~2.5e-3 s, some 80,000
    steps, every window of 20,000 advancing far more than 2 % of the run."""
    mod = load(write(tmp_path, "Fast", """
        model Fast
          Real x(start = 1, fixed = true);
        equation
          der(x) = -1000*(x - cos(time));
        end Fast;
    """), "forward")
    t = np.linspace(0.0, 200.0, 2001)
    res = mod.simulate(t, None, rtol=1e-8, atol=1e-10, method="compiled:dopri5")
    assert res.stats["steps"] > 2 * 20000
    exact = (1000**2 * np.cos(t) + 1000 * np.sin(t)) / (1000**2 + 1)      # after the fast transient
    assert np.max(np.abs(res["x"][t > 1] - exact[t > 1])) < 1e-6
