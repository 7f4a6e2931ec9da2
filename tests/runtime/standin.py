"""Hand-written stand-ins for generated forward modules (the generated-code contract, docs/architecture.md).

``first_order(tau, K, u_min, u_max)``: the plant tau·v′ = −v + K·u, state and output ``v``,
input ``u``. ``two_channel()``: two decoupled first-order plants (outputs ``y1``, ``y2``, inputs
``u1``, ``u2``), the shape of the diesel case's two outputs. Both return a module-like namespace
with MODEL, MODE, STATES, INPUTS, OUTPUTS, KNOWN, PARAMETERS, INPUT_LIMITS, rhs, outputs, simulate.
"""
from __future__ import annotations

import time
from types import SimpleNamespace

import numpy as np
from scipy.integrate import solve_ivp

from mdlsim.stdlib.runtime import Result, as_params


def _module(name, states, inputs, outputs, params, limits, f, h):
    mod = SimpleNamespace(MODEL=name, MODE="forward", STATES=states, INPUTS=inputs,
                          OUTPUTS=outputs, KNOWN=(), PARAMETERS=params, INPUT_LIMITS=limits)

    def rhs(t, x, u, p=None):
        return f(t, np.asarray(x, float), np.asarray(u, float), as_params(params, p))

    def outputs_fn(t, x, u, p=None):
        return h(t, np.asarray(x, float), np.asarray(u, float), as_params(params, p))

    def simulate(t, u, p=None, x0=None, w=None, method="LSODA", rtol=1e-8, atol=1e-10):
        start = time.perf_counter()
        t = np.asarray(t, float)
        x0 = np.zeros(len(states)) if x0 is None else np.asarray(x0, float)
        nx = len(states)
        if hasattr(u, "bind"):
            bound = u.bind(mod)
            z0 = bound.initial_state()

            def aug(tt, s):
                x, z = s[:nx], s[nx:]
                y = outputs_fn(tt, x, np.zeros(len(inputs)), p)
                uu = bound.control(tt, z, y)
                return np.concatenate([rhs(tt, x, uu, p), bound.state_derivative(tt, z, y)])

            stops = np.unique(np.concatenate([[t[0]], bound.breakpoints(), [t[-1]]]))
            stops = stops[(stops >= t[0]) & (stops <= t[-1])]
            s0 = np.concatenate([x0, z0])
            pieces, nfev = [], 0
            for a, b in zip(stops[:-1], stops[1:]):
                sel = (t >= a) & ((t < b) if b < t[-1] else (t <= b))
                sol = solve_ivp(aug, (a, b), s0, method=method, rtol=rtol, atol=atol,
                                dense_output=True)
                nfev += sol.nfev
                pieces.append(sol.sol(t[sel]))
                s0 = sol.sol(b)
            S = np.hstack(pieces)
            X, Z = S[:nx], S[nx:]
            Y = outputs_fn(t, X, np.zeros((len(inputs), t.size)), p)
            U = bound.control(t, Z, Y)
            steps = nfev
        else:
            U = np.asarray(u, float).reshape(len(inputs), t.size)

            def plain(tt, x):
                uu = np.array([np.interp(tt, t, row) for row in U])
                return rhs(tt, x, uu, p)

            sol = solve_ivp(plain, (t[0], t[-1]), x0, method=method, rtol=rtol, atol=atol, t_eval=t)
            X, steps = sol.y, sol.nfev
            Y = outputs_fn(t, X, U, p)
        return Result(t=t, x=X, u=U, y=Y, states=states, inputs=inputs, outputs=outputs,
                      stats={"steps": int(steps), "wall_time": time.perf_counter() - start},
                      mode="forward", model=name)

    mod.rhs, mod.outputs, mod.simulate = rhs, outputs_fn, simulate
    return mod


def first_order(tau: float = 5.0, K: float = 2.0, u_min=None, u_max=None):
    """tau·v′ = −v + K·u (a stand-in for a compiled forward module)."""
    params = {"tau": tau, "K": K}

    def f(t, x, u, p):
        return np.stack([(-x[0] + p["K"] * u[0]) / p["tau"]])

    def h(t, x, u, p):
        return np.asarray(x)[:1].copy()

    return _module("FirstOrder", ("v",), ("u",), ("v",), params, {"u": (u_min, u_max)}, f, h)


def two_channel(tau1: float = 1.0, K1: float = 1.0, tau2: float = 2.0, K2: float = 3.0):
    """Two decoupled first-order plants: y1 from u2 (!), y2 from u1 (a non-trivial pairing)."""
    params = {"tau1": tau1, "K1": K1, "tau2": tau2, "K2": K2}

    def f(t, x, u, p):
        return np.stack([(-x[0] + p["K1"] * u[1]) / p["tau1"], (-x[1] + p["K2"] * u[0]) / p["tau2"]])

    def h(t, x, u, p):
        return np.asarray(x)[:2].copy()

    return _module("TwoChannel", ("y1", "y2"), ("u1", "u2"), ("y1", "y2"), params,
                   {"u1": (None, None), "u2": (None, None)}, f, h)
