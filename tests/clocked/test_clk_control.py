"""A continuous plant under a sampled PI controller (a clocked partition closing the loop through
sample() and hold()), against scipy's solve_ivp integrating the plant piecewise between the
ticks with the held input, the controller's recursion computed here."""
from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from tests.language.helpers import SOLVER_TOL, forward, relative_error

TAU, KP, KI, T, R = 0.5, 2.0, 3.0, 0.1, 1.0
T_END = 2.0
#: the start, then points between the ticks
GRID = np.concatenate([[0.0], np.linspace(0.0137, 1.9963, 211)])

MODEL = f"""model SampledPI
  parameter Real tau = {TAU}, Kp = {KP}, Ki = {KI}, T = {T}, r = {R};
  Real xp(start = 0, fixed = true);
  Real e, I(start = 0), u(start = 0);
equation
  der(xp) = (-xp + hold(u))/tau;
  e = r - sample(xp, Clock(T));
  I = previous(I) + T*e;
  u = Kp*e + Ki*I;
end SampledPI;
"""


def _reference(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(xp, u) on ``t``: at each tick the controller reads xp, then the plant is integrated to
    the next tick with u held."""
    xp, integral = 0.0, 0.0
    out_x, out_u = np.empty_like(t), np.empty_like(t)
    n_ticks = int(round(T_END / T))
    for k in range(n_ticks):
        e = R - xp
        integral += T * e
        u = KP * e + KI * integral
        a, b = k * T, (k + 1) * T
        inside = (t >= a) & (t < b)
        sol = solve_ivp(lambda _t, x: [(-x[0] + u) / TAU], (a, b), [xp], t_eval=np.append(t[inside], b),
                        method="DOP853", rtol=1e-13, atol=1e-13)
        out_x[inside], out_u[inside] = sol.y[0][:-1], u
        xp = sol.y[0][-1]
    return out_x, out_u


def test_a_sampled_pi_controller_against_the_piecewise_integration(tmp_path):
    path = tmp_path / "SampledPI.mdl"
    path.write_text(MODEL, encoding="utf-8")
    mod = forward(str(path))
    res = mod.simulate(GRID, np.zeros((0, len(GRID))), rtol=SOLVER_TOL, atol=SOLVER_TOL)
    xp, u = _reference(GRID)
    assert relative_error(res["xp"], xp) < 1e-7
    assert relative_error(res["u"], u) < 1e-7
    assert len(res.stats["when_fired"]) == int(round(T_END / T))
