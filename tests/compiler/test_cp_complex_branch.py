"""An if-condition whose branch not taken is complex at the operating point (issue 19's "The
argument 'nan' is not comparable"): abs(w)^1.8 under an inlined function's if-statement folds
into conditions that hold the negative branch (-w)^1.8 too, which sympy refused to build with
numbers substituted (a raw TypeError from the trim of the inverse). The inverse now evaluates such
conditions numerically; its input is checked against the closed form."""
from __future__ import annotations

import numpy as np

from .helpers import inverse_system, module, write

MODEL = """
model BranchPower
  function pos "max(x, 0) rounded over |x| < d"
    input Real x;
    input Real d;
    output Real y;
  algorithm
    if x <= -d then
      y := 0;
    elseif x < d then
      y := (x + d)^3*(3*d - x)/(16*d^3);
    else
      y := x;
    end if;
  end pos;
  parameter Real d = 1;
  parameter Real w0 = 0.5;
  input Real u(start = 3);
  output Real y;
  Real x(start = 1);
  Real w;
equation
  w = max(x, w0);
  der(x) = -x + pos(u - noEvent(abs(w))^1.8, d);
  y = x;
  annotation(inverse(inputs = {u}, outputs = {y}));
end BranchPower;
"""


def test_a_complex_branch_not_taken_does_not_stop_the_inverse(tmp_path):
    path = write(tmp_path, "BranchPower", MODEL)
    inv = inverse_system(path)
    assert inv.relative_degree == (1,)
    # the trim at y = 1: x = 1, pos(u - 1, 1) = 1, i.e. u = 2 (the band's upper end)
    assert abs(inv.operating_point.values["u"] - 2.0) < 1e-9
    # y = 1 + t/2 (y' + y >= d: the linear branch): u = y' + y + max(y, w0)^1.8
    t = np.linspace(0.0, 2.0, 41)
    y = 1.0 + 0.5 * t
    res = module(path, "inverse").simulate(t, {"y": np.vstack([y, np.full_like(t, 0.5)])})
    assert np.max(np.abs(res["u"] - (0.5 + y + y ** 1.8))) < 1e-9
