"""Printing of marker functions inside products: k*noEvent(a + b) is k*(a + b).

A missing pair of parentheses made the basic powertrain's inverse inconsistent with its forward
model (the drag term -0.5*rho*c_d*A*noEvent(v*abs(v)) differentiated to k*noEvent(v*sign(v) + |v|),
printed as k*v*sign(v) + |v|).
"""
from __future__ import annotations

import numpy as np

from .helpers import module, write

MODEL = """
model Marker
  parameter Real k = 3;
  input Real u(start=0);
  Real x(start=2);
  Real z(start=-1);
equation
  der(x) = -k*noEvent(x + z) + u;
  der(z) = 2*noEvent(abs(z) + x)*smooth(1, z - x);
end Marker;
"""


def test_marker_in_a_product_keeps_its_operand_together(tmp_path):
    fwd = module(write(tmp_path, "Marker", MODEL), "forward")
    x, z, u = 2.0, -1.0, 0.5
    expected = [-3 * (x + z) + u, 2 * (abs(z) + x) * (z - x)]     # by hand
    assert np.allclose(fwd.rhs(0.0, np.array([x, z]), np.array([u])), expected, rtol=1e-14)
    # the plain-Python flavour the solver calls
    P = fwd.parameters()
    assert np.allclose(fwd._rhs_s(0.0, [x, z], [u], (), P), expected, rtol=1e-14)
    # and its Jacobian (by hand: d/dx, d/dz of both rows at z < 0)
    J = fwd.jacobian(0.0, np.array([x, z]), np.array([u]))
    jac = [[-3, -3], [2 * (z - x) - 2 * (abs(z) + x), 2 * (-1) * (z - x) + 2 * (abs(z) + x)]]
    assert np.allclose(J, jac, rtol=1e-12)
