"""Every function of a generated inverse module returns arrays of the grid's shape, whatever its
expressions are (constants, parameters only, known inputs only), and the inverse run's inputs,
fed open loop into the forward model, reproduce the prescribed outputs (issue 16).

The random models are chains of integrators, one per output (relative degree 1 or 2), whose last
derivative has constant terms, terms of parameters only, known inputs, linear and nonlinear terms
in the states, and the inputs through a decoupling matrix that is diagonally dominant (so
non-singular everywhere); some have a stable zero-dynamics state fed back into the chains.
The reference is the prescribed trajectory itself (analytic sinusoids and their derivatives);
the forward run is scipy's LSODA at tight tolerances.
"""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from .helpers import module, spline_input, write

T_END, DT = 3.0, 0.005
#: what each random term of a chain's last derivative is (x: the chain's first state)
TERMS = {
    "constant": "(-{c})",
    "parameter": "k{i}*{c}",
    "known": "{c}*w{i}",
    "linear": "(-{c})*x{i}_1",
    "nonlinear": "{c}*sin(x{i}_1)",
}
#: the terms that are the same at every point of the grid (the known inputs are given as scalars)
CONSTANT_TERMS = ("constant", "parameter", "known")


def _chain(i: int, order: int, terms: list[tuple[str, float]], coupling: list[float], zd: bool) -> list[str]:
    """The equations of output i's chain: x_i_1' = x_i_2, ..., x_i_r' = terms + sum_j b_ij u_j."""
    eqs = [f"  der(x{i}_{k}) = x{i}_{k + 1};" for k in range(1, order)]
    rhs = [TERMS[kind].format(c=repr(c), i=i) for kind, c in terms]
    rhs += [f"({b!r})*u{j + 1}" for j, b in enumerate(coupling) if b]
    if zd:
        rhs.append("0.3*z")
    eqs.append(f"  der(x{i}_{order}) = {' + '.join(rhs)};")
    return eqs + [f"  y{i} = x{i}_1;"]


def model_text(name: str, orders: list[int], terms: list[list[tuple[str, float]]], couplings, zd: bool) -> str:
    q = len(orders)
    lines = [f"model {name}"]
    lines += [f"  parameter Real k{i + 1} = {1.5 + i!r};" for i in range(q)]
    lines += [f"  input Real u{i + 1}(start = 0);" for i in range(q)]
    lines += [f"  input Real w{i + 1}(start = {0.5 + 0.25 * i!r});" for i in range(q)
              if any(kind == "known" for kind, _ in terms[i])]
    lines += [f"  output Real y{i + 1};" for i in range(q)]
    for i, r in enumerate(orders):
        lines += [f"  Real x{i + 1}_{k}(start = 0);" for k in range(1, r + 1)]
    if zd:
        lines.append("  Real z(start = 0.2);")
    lines.append("equation")
    for i, r in enumerate(orders):
        lines += _chain(i + 1, r, terms[i], couplings[i], zd)
    if zd:
        lines.append("  der(z) = (-2.0)*z + 0.5 + x1_1;")
    inputs = ", ".join(f"u{i + 1}" for i in range(q))
    outputs = ", ".join(f"y{i + 1}" for i in range(q))
    lines.append(f"  annotation(inverse(inputs = {{{inputs}}}, outputs = {{{outputs}}}));")
    lines.append(f"end {name};")
    return "\n".join(lines) + "\n"


def prescribed(t: np.ndarray, i: int, order: int) -> np.ndarray:
    """y_i = a sin(w t + phi) + c and its derivatives up to ``order``: (order + 1, len(t))."""
    a, w, phi, c = 0.4 + 0.1 * i, 1.3 + 0.4 * i, 0.2 * i, 0.1 * i
    rows = [a * np.sin(w * t + phi) + c]
    for k in range(1, order + 1):
        rows.append(a * w ** k * np.sin(w * t + phi + k * np.pi / 2))
    return np.array(rows)


@st.composite
def random_models(draw):
    q = draw(st.integers(1, 3))
    orders = [draw(st.integers(1, 2)) for _ in range(q)]
    coeff = st.floats(0.2, 2.0).map(lambda c: round(c, 3))
    terms = []
    for _ in range(q):
        # half of the chains without state terms: their entry of alpha is the same at every point
        pool = sorted(TERMS) if draw(st.booleans()) else sorted(CONSTANT_TERMS)
        kinds = draw(st.lists(st.sampled_from(pool), min_size=1, max_size=4, unique=True))
        terms.append([(kind, draw(coeff)) for kind in kinds])
    couplings = []
    for i in range(q):
        row = [draw(st.sampled_from([0.0, 0.1, -0.2])) if j != i else draw(st.floats(1.0, 3.0).map(
            lambda b: round(b, 3))) for j in range(q)]
        couplings.append(row)
    zd = draw(st.booleans())
    return orders, terms, couplings, zd


def _check_shapes(inv, t: np.ndarray, Y: dict) -> None:
    """The public functions on the grid: each result (rows, len(t)), finite."""
    N = len(t)
    eta = None if not inv.ETA else np.full((len(inv.ETA), N), 0.2)
    x = inv.states(Y, eta)
    u = inv.inputs(Y, eta)
    assert x.shape == (len(inv.STATES), N) and np.all(np.isfinite(x))
    assert u.shape == (len(inv.INPUTS), N) and np.all(np.isfinite(u))
    if inv.ETA:
        s = inv.zero_dynamics(Y, eta)
        assert s.shape == (len(inv.ETA), N) and np.all(np.isfinite(s))
    w, P = tuple(inv.KNOWN_START), inv.parameters()
    Yt = tuple(Y[name] for name in inv.OUTPUTS)
    y = inv._outputs(t, x, u, w, P)
    assert y.shape == (len(inv.OUTPUTS) + len(inv.EXTRA_OUTPUTS), N)
    if inv.ETA:
        J = inv._zd_jacobian(t, Yt, x, u, w, P)
        assert J.shape == (len(inv.ETA), len(inv.ETA), N)


def round_trip(path, orders, method: str) -> float:
    """The largest error of the forward run's outputs against the prescribed ones (relative to
    their amplitude)."""
    inv = module(path, "inverse")
    fwd = module(path, "forward")
    t = np.arange(0.0, T_END + DT / 2, DT)
    Y = {f"y{i + 1}": prescribed(t, i, r) for i, r in enumerate(orders)}
    _check_shapes(inv, t, Y)
    eta0 = None if not inv.ETA else [0.2]
    res = inv.simulate(t, Y, eta0=eta0, method=method)
    assert res.x.shape == (len(inv.STATES), len(t)) and res.u.shape == (len(orders), len(t))
    f = fwd.simulate(t, spline_input(t, res.u), x0=res.x[:, 0], rtol=1e-10, atol=1e-10)
    return max(float(np.max(np.abs(f[f"y{i + 1}"] - Y[f"y{i + 1}"][0])) / np.max(np.abs(Y[f"y{i + 1}"][0])))
               for i in range(len(orders)))


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(random_models())
@example(([2, 1], [[("constant", 1.0)], [("parameter", 0.5), ("known", 1.0)]], [[1.5, 0.1], [0.0, 2.0]], False))
@example(([1, 1, 2], [[("known", 0.7)], [("constant", 0.3)], [("linear", 1.0)]],
          [[2.0, 0.1, 0.0], [0.0, 1.5, -0.2], [0.1, 0.0, 1.0]], True))
def test_random_models_round_trip(tmp_path_factory, drawn):
    orders, terms, couplings, zd = drawn
    path = write(tmp_path_factory.mktemp("prop"), "Random", model_text("Random", orders, terms, couplings, zd))
    error = round_trip(path, orders, "numpy")
    # BDF2 on the zero dynamics is second order in the grid step; without them the inverse is exact
    assert error < (2e-3 if zd else 1e-5), path.read_text()


GRAVITY = """
model Hover2
  "A vehicle in a vertical plane: thrust in x and z, gravity on z."
  parameter Real m = 2.0;
  parameter Real g = 9.81;
  input Real Fx(start = 0);
  input Real Fz(start = 0);
  output Real px;
  output Real pz;
  Real vx(start = 0);
  Real vz(start = 0);
equation
  der(px) = vx;
  der(pz) = vz;
  m*der(vx) = Fx;
  m*der(vz) = Fz - m*g;
  annotation(inverse(inputs = {Fx, Fz}, outputs = {px, pz}));
end Hover2;
"""


@pytest.mark.parametrize("method", ["numpy", "compiled"])
def test_mimo_gravity_in_alpha(tmp_path, method):
    """alpha = (0, -g): both entries constant. The inverse gives the thrusts of Newton's law
    (Fx = m px'', Fz = m (pz'' + g)), on the NumPy passes and the compiled loop."""
    pytest.importorskip("numba") if method == "compiled" else None
    path = write(tmp_path, "Hover2", GRAVITY)
    inv = module(path, "inverse")
    t = np.arange(0.0, 5.0 + DT / 2, DT)
    Y = {"px": prescribed(t, 0, 2), "pz": prescribed(t, 1, 2)}
    res = inv.simulate(t, Y, method=method)
    m, g = 2.0, 9.81
    np.testing.assert_allclose(res["Fx"], m * Y["px"][2], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(res["Fz"], m * (Y["pz"][2] + g), rtol=1e-12, atol=1e-12)
    # hovering: pz constant, the thrust carries the weight at every point of the grid
    still = {"px": np.zeros((3, t.size)), "pz": np.vstack([np.ones(t.size), np.zeros((2, t.size))])}
    u = inv.inputs(still)
    assert u.shape == (2, t.size)
    np.testing.assert_allclose(u[1], m * g, rtol=1e-14)
    np.testing.assert_allclose(u[0], 0.0, atol=1e-14)
