"""Generated random nonlinear models with zero dynamics (property tests of stable inversion):
a chain of relative degree 1 or 2 from the input u to the output y, written the acausal way
(implicit equations, an algebraic variable, random order), with a stable zero-dynamics state
eta driven by the chain. For a smooth prescribed y the inverse is known by hand (chapter 3's
construction done on paper): x1 = y, x2 = y' - f1(y), u from the last equation solved for it,
and eta by solve_ivp of its own equation along the known x. The inverse run of the compiled
model must agree with it; nothing of the reference goes through the compiler."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from .helpers import module, scaled_error, seeds, write

T_END = 4.0
N_POINTS = 3201
#: the default solver's grids (the step halved)
BDF2_POINTS = (801, 1601)
TOLERANCE = 1e-6
QUICK_SEEDS = range(4)
SLOW_SEEDS = range(4, 28)
#: f(v), f'(v), Modelica text
FUNCTIONS = (
    (np.tanh, lambda v: 1 - np.tanh(v) ** 2, "tanh({})"),
    (np.sin, np.cos, "sin({})"),
    (lambda v: v / (1 + v * v), lambda v: (1 - v * v) / (1 + v * v) ** 2, "({0})/(1 + ({0})^2)"),
)


def _num(v: float) -> str:
    return f"({v!r})" if v < 0 else repr(v)


@dataclass(frozen=True)
class Chain:
    """degree 2: x1' = x2 + c1 F1(x1); m x2' = c2 F2(x2) + c3 F3(x1) + g(x1) u; degree 1:
    m x1' = c2 F2(eta) + c3 F3(x1) + g(x1) u. Both: g = g0 + g1 tanh(x1) > 0 (through the algebraic
    z = g u), eta' = -a eta + d F4(x1). y = x1, y = y0 + A sin(w t) + B cos(v t)."""
    degree: int
    c: tuple
    f: tuple
    m: float
    g0: float
    g1: float
    a: float
    d: float
    y: tuple            # (y0, A, w, B, v)
    eta0: float

    def output(self, t) -> np.ndarray:
        y0, A, w, B, v = self.y
        return np.array([y0 + A * np.sin(w * t) + B * np.cos(v * t),
                         A * w * np.cos(w * t) - B * v * np.sin(v * t),
                         -A * w * w * np.sin(w * t) - B * v * v * np.cos(v * t)])

    def F(self, k: int, v):
        return FUNCTIONS[self.f[k]][0](v)

    def dF(self, k: int, v):
        return FUNCTIONS[self.f[k]][1](v)

    def inverse(self, t) -> dict:
        """x, eta and u on the grid, by hand."""
        y, dy, ddy = self.output(t)
        x1 = y
        eta = solve_ivp(lambda s, e: -self.a * e + self.d * self.F(3, self.output(s)[0]), (t[0], t[-1]),
                        [self.eta0], t_eval=t, rtol=1e-12, atol=1e-14, method="DOP853").y[0]
        g = self.g0 + self.g1 * np.tanh(x1)
        if self.degree == 2:
            x2 = dy - self.c[0] * self.F(0, x1)
            dx2 = ddy - self.c[0] * self.dF(0, x1) * dy
            u = (self.m * dx2 - self.c[1] * self.F(1, x2) - self.c[2] * self.F(2, x1)) / g
            return {"x1": x1, "x2": x2, "eta": eta, "u": u}
        u = (self.m * dy - self.c[1] * self.F(1, eta) - self.c[2] * self.F(2, x1)) / g
        return {"x1": x1, "eta": eta, "u": u}


def random_chain(seed: int) -> Chain:
    rng = np.random.default_rng(seed)

    def r(lo, hi):
        return float(np.round(rng.uniform(lo, hi), 3))

    return Chain(degree=int(rng.integers(1, 3)), c=(r(-0.8, 0.8), r(-0.8, 0.8), r(-0.8, 0.8)),
                 f=tuple(int(k) for k in rng.integers(len(FUNCTIONS), size=4)), m=r(0.5, 2.0),
                 g0=r(1.0, 2.0), g1=r(-0.5, 0.5), a=r(0.5, 3.0), d=r(-1.0, 1.0),
                 y=(r(-0.5, 0.5), r(0.2, 1.0), r(0.5, 2.0), r(-0.5, 0.5), r(0.5, 2.0)), eta0=r(-1.0, 1.0))


def model_text(name: str, ch: Chain, rng) -> str:
    F = [FUNCTIONS[k][2] for k in ch.f]
    x_last = "x2" if ch.degree == 2 else "x1"
    forcing = F[1].format("x2" if ch.degree == 2 else "eta")
    equations = [
        f"{_num(ch.m)}*der({x_last}) = {_num(ch.c[1])}*{forcing} + {_num(ch.c[2])}*{F[2].format('x1')} + z;",
        f"z = ({_num(ch.g0)} + {_num(ch.g1)}*tanh(x1))*u;",
        f"der(eta) + {_num(ch.a)}*eta = {_num(ch.d)}*{F[3].format('x1')};",
        "y = x1;",
    ]
    if ch.degree == 2:
        equations.append(f"x2 = der(x1) - {_num(ch.c[0])}*{F[0].format('x1')};")
    lines = [f"model {name}", "  input Real u;", "  output Real y;", "  Real x1;"]
    lines += ["  Real x2;"] if ch.degree == 2 else []
    lines += [f"  Real eta(start = {_num(ch.eta0)}, fixed = true);", "  Real z;", "equation"]
    lines += [f"  {equations[j]}" for j in rng.permutation(len(equations))]
    lines.append(f"end {name};")
    return "\n".join(lines) + "\n"


def _errors(inv, ch: Chain, n: int, **options) -> dict:
    t = np.linspace(0.0, T_END, n)
    res = inv.simulate(t, {"y": ch.output(t)[: ch.degree + 1]}, eta0=[ch.eta0], **options)
    return {name: scaled_error(res[name], ref) for name, ref in ch.inverse(t).items()}


def _check(seed: int, tmp_path) -> None:
    """On a scipy solver at tight tolerances, every signal to 1e-6; on the default (BDF2 on the
    grid), eta's error falls by 4 when the step is halved (second order)."""
    ch = random_chain(seed)
    text = model_text(f"Chain{seed}", ch, np.random.default_rng(seed + 5000))
    inv = module(write(tmp_path, f"Chain{seed}", text), "inverse")
    assert inv.RELATIVE_DEGREE == (ch.degree,), text
    assert inv.ETA == ("eta",), text
    for name, err in _errors(inv, ch, N_POINTS, method="DOP853", tol=1e-12).items():
        assert err < TOLERANCE, f"{name}: {err:.2e}\n{text}"
    coarse, fine = (_errors(inv, ch, n)["eta"] for n in BDF2_POINTS)
    assert 3.0 < coarse / fine < 5.0, f"eta: {coarse:.2e} -> {fine:.2e}\n{text}"


@pytest.mark.parametrize("seed", seeds(QUICK_SEEDS, SLOW_SEEDS))
def test_random_inverse_against_the_inverse_by_hand(seed, tmp_path):
    _check(seed, tmp_path)
