"""The summary's cycle distance is that of the part of the cycle the run covers: a run stopped
early (``--t-end``) is compared with the cycle up to its end, not with the whole cycle."""
from __future__ import annotations

import numpy as np
import pytest

from mdlsim.stdlib.cycles import Cycle
from mdlsim.stdlib.metrics import on_grid, summarize
from mdlsim.stdlib.runtime import Result

#: 0 -> 10 m/s in 10 s, 10 m/s to 30 s, back to 0 at 40 s: 50 + 200 + 50 = 300 m in all
TRAPEZOID = Cycle("trapezoid", t=np.array([0.0, 10.0, 30.0, 40.0]), v=np.array([0.0, 10.0, 10.0, 0.0]))


def _run(t_end: float, dt: float = 0.5) -> Result:
    t = np.arange(0.0, t_end + dt / 2, dt)
    v = np.interp(t, TRAPEZOID.t, TRAPEZOID.v)
    return Result(t=t, x=v[None], u=np.zeros((1, t.size)), y=v[None], states=("v",), inputs=("u",),
                  outputs=("v",), stats={"steps": 1, "wall_time": 0.0}, mode="forward", model="m")


@pytest.mark.parametrize("t_end, metres", [(40.0, 300.0), (20.0, 150.0), (5.0, 12.5), (35.0, 287.5)])
def test_cycle_distance_is_over_the_runs_span(t_end, metres):
    res = _run(t_end)
    for cycle in (TRAPEZOID, on_grid(res.t, TRAPEZOID)):
        s = summarize(res, cycle)
        assert s.cycle_distance_m == pytest.approx(metres, rel=1e-12)
        assert s.distance_m == pytest.approx(metres, rel=1e-12)   # the run drives the cycle exactly


def test_a_span_ending_between_grid_knots_of_the_cycle():
    res = _run(17.3, dt=0.1)   # ends inside the cruise: 50 + 7.3 * 10 m
    assert summarize(res, TRAPEZOID).cycle_distance_m == pytest.approx(123.0, rel=1e-9)
