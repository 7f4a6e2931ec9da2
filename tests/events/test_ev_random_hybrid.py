"""Generated random hybrid models (property tests): a hysteresis controller (a Boolean switched by
when/elsewhen at two thresholds) on a random linear plant of one or two states, with a sampled
counter and a reinit of a second state at each switch, written as Modelica users write them.
Reference: solve_ivp piecewise, from switch to switch, with the thresholds as terminal events
and the counter's ticks counted by hand; nothing of the compiler is in it."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tests.compiler.helpers import module, scaled_error, seeds, write

T_END = 6.0
QUICK_SEEDS = range(3)
SLOW_SEEDS = range(3, 23)
TOLERANCE = 1e-6


def _num(v: float) -> str:
    return f"({v!r})" if v < 0 else repr(v)


@dataclass(frozen=True)
class Thermostat:
    """x' = -a (x - amb) + P on + k z; z' = -b z + c x, z reinit to r*z at each switch; the heater
    goes off where x rises through hi and on where it falls through lo; n counts sample(0, Ts)."""
    a: float
    amb: float
    P: float
    k: float
    b: float
    c: float
    r: float
    lo: float
    hi: float
    ts: float
    x0: float
    on0: bool

    def rhs(self, on: bool):
        def f(t, s):
            x, z = s
            return [-self.a * (x - self.amb) + (self.P if on else 0.0) + self.k * z, -self.b * z + self.c * x]
        return f

    def reference(self, t: np.ndarray) -> tuple[np.ndarray, list[float]]:
        """(x, z) on the grid and the switching times."""
        out = np.full((2, t.size), np.nan)
        s, on, t0, switches = np.array([self.x0, 0.0]), self.on0, 0.0, []
        while t0 < T_END:
            def surface(tt, y, on=on):
                return y[0] - (self.hi if on else self.lo)
            surface.terminal, surface.direction = True, (1 if on else -1)
            sol = solve_ivp(self.rhs(on), (t0, T_END), s, events=surface, dense_output=True, rtol=1e-12,
                            atol=1e-14, method="DOP853")
            t1 = sol.t_events[0][0] if sol.t_events[0].size else T_END
            inside = (t >= t0) & (t <= t1)
            out[:, inside] = sol.sol(t[inside])
            s, t0 = sol.sol(t1), t1
            if t1 < T_END:
                switches.append(t1)
                on = not on
                s = np.array([s[0], self.r * s[1]])
        return out, switches


def random_thermostat(seed: int) -> Thermostat:
    rng = np.random.default_rng(seed)

    def r(lo, hi):
        return float(np.round(rng.uniform(lo, hi), 3))

    amb, P, a = r(-1.0, 0.0), r(2.0, 4.0), r(0.5, 2.0)
    lo = r(amb + 0.2, amb + 0.5)
    hi = r(lo + 0.3, min(lo + 1.0, amb + 0.9 * P / a))
    return Thermostat(a=a, amb=amb, P=P, k=r(-0.3, 0.3), b=r(0.5, 2.0), c=r(-0.5, 0.5), r=r(-0.9, 0.9), lo=lo,
                      hi=hi, ts=r(0.2, 0.7), x0=r(lo, hi), on0=bool(rng.integers(2)))


def model_text(name: str, m: Thermostat) -> str:
    return f"""
model {name}
  parameter Real a = {m.a!r}, amb = {_num(m.amb)}, P = {m.P!r}, k = {_num(m.k)};
  parameter Real b = {m.b!r}, c = {_num(m.c)}, r = {_num(m.r)}, lo = {_num(m.lo)}, hi = {_num(m.hi)};
  Real x(start = {_num(m.x0)}, fixed = true);
  Real z(start = 0, fixed = true);
  Boolean on(start = {str(m.on0).lower()});
  Integer n(start = 0, fixed = true);
equation
  der(x) = -a*(x - amb) + (if on then P else 0) + k*z;
  der(z) + b*z = c*x;
  when x > hi then
    on = false;
    reinit(z, r*z);
  elsewhen x < lo then
    on = true;
    reinit(z, r*z);
  end when;
  when sample(0, {m.ts!r}) then
    n = pre(n) + 1;
  end when;
end {name};
"""


def _check(seed: int, tmp_path) -> None:
    m = random_thermostat(seed)
    text = model_text(f"Thermostat{seed}", m)
    fwd = module(write(tmp_path, f"Thermostat{seed}", text), "forward")
    t = np.concatenate([[0.0], np.linspace(0.0, T_END, 241)[1:-1] + 1.4142e-3])  # (never at a k * ts)
    (x, z), switches = m.reference(t)
    res = fwd.simulate(t, None, rtol=1e-10, atol=1e-12)
    fired = np.array([tk for tk, branch in res.stats["when_fired"] if branch in (0, 1)])
    assert fired.size == len(switches), f"{fired} vs {switches}\n{text}"
    np.testing.assert_allclose(fired, switches, rtol=1e-6, err_msg=text)
    for name, ref in (("x", x), ("z", z)):
        err = scaled_error(res[name], ref)
        assert err < TOLERANCE, f"{name}: {err:.2e}\n{text}"
    np.testing.assert_array_equal(res["n"][1:], np.floor(t[1:] / m.ts) + 1, err_msg=text)


@pytest.mark.parametrize("seed", seeds(QUICK_SEEDS, SLOW_SEEDS))
def test_random_thermostat_against_piecewise_solve_ivp(seed, tmp_path):
    _check(seed, tmp_path)
