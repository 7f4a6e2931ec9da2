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


# ---------------------------------------------------------------- powers (share_powers, exp/log)

def _lines(exprs):
    from mdlsim.compiler.codegen.names import Names
    from mdlsim.compiler.codegen.printing import Printer, cse_lines
    names = Names()
    for sym in sorted(set().union(*(e.free_symbols for e in exprs)), key=str):
        names.add(sym.name)
    lines, out = cse_lines(Printer(names, fast_powers=True), exprs, "")
    return names, lines, out


def _evaluate(names, lines, out, values):
    from mdlsim.stdlib import runtime as _rt
    ns = {"np": np, "_rt": _rt, **{names[k]: v for k, v in values.items()}}
    with np.errstate(all="ignore"):
        for line in lines:
            exec(line, ns)
        return [eval(e, ns) for e in out]


def test_powers_of_one_base_share_one_power_and_keep_their_values():
    """b**1.8 and b**0.8 from one power; b**(2/g) and b**(1 + 1/g) from b**(1/g); the values
    against sympy's own NumPy printing (lambdify), NaN where a real power of a negative base is
    undefined, 0 and inf at b = 0 as pow gives them."""
    import sympy as sp
    b, g = sp.symbols("b g", real=True)
    exprs = [b**sp.Float(1.8) + 3 * b**sp.Float(0.8), b**(2 / g) - b**((g + 1) / g), b**sp.Float(-0.2)]
    names, lines, out = _lines(exprs)
    text = "\n".join(lines + out)
    # b**1.8 from b**0.8 (one exp/log for both); b**-0.2 apart (b**-1 * b**0.8 is NaN at b = 0)
    assert text.count("np.exp(0.8*np.log(b))") == 1 and "1.8" not in text
    assert text.count("np.log(") == 2
    assert text.count("_rt.power(") == 1         # the parameter exponents: one power of b
    bv = np.array([-2.0, 0.0, 1e-3, 0.5, 1.0, 2.0, 7.5, 1e3])
    got = _evaluate(names, lines, out, {"b": bv, "g": 1.4})
    ref = [sp.lambdify((b, g), e, "numpy") for e in exprs]
    with np.errstate(all="ignore"):
        for fn, val in zip(ref, got):
            want = fn(bv, 1.4)
            assert np.array_equal(np.isnan(val), np.isnan(want))
            ok = ~np.isnan(want)
            assert np.allclose(val[ok], want[ok], rtol=1e-13, atol=0), (val, want)
    # an integer-valued parameter or float exponent keeps pow's meaning for a negative base
    names, lines, out = _lines([b**g, b**sp.Float(2.0) + b**sp.Float(3.0)])
    got = _evaluate(names, lines, out, {"b": -np.ones(100) * 2.0, "g": 3.0})
    assert got[0][0] == -8.0 and got[1][0] == 4.0 - 8.0


def test_forward_printing_keeps_pow():
    """The forward module's printer (its solvers evaluate single points) prints powers as pow."""
    import sympy as sp
    from mdlsim.compiler.codegen.names import Names
    from mdlsim.compiler.codegen.printing import Printer, cse_lines
    b = sp.Symbol("b", real=True)
    names = Names()
    names.add("b")
    lines, out = cse_lines(Printer(names), [b**sp.Float(1.8) + b**sp.Float(0.8)], "")
    text = "\n".join(lines + out)
    assert "np.log" not in text and "b**1.8" in text and "b**0.8" in text
