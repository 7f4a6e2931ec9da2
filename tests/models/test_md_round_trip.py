"""Round trip on the whole NEDC: the inverse run's inputs, fed open loop into the forward model,
reproduce the prescribed speed (issue 6: speed error under 1e-3 m/s outside gear shifts).

The forward model is started from the inverse run's state on each stretch of constant gear (and,
for the basic powertrain, constant launch-clutch mode), half a second after the switch: at a
shift the gear ratio jumps, the inverse's states jump with it (the engine speed is tied to the
wheel speed) and its stiff zero dynamics (flexible powertrain) relax within one grid step, which
no open-loop forward run can follow. Standstill in neutral is left out (the models do not
describe it, docs/standstill.md). The throttle is interpolated between the samples by a cubic
spline; the forward runs use tight tolerances.
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from mdlsim.compiler.pipeline import load
from mdlsim.stdlib.cycles import load_cycle
from mdlsim.stdlib.drivers import SmoothDriver

SETTLE = 0.5          # s after a switch before the comparison starts


@pytest.fixture(autouse=True)
def _cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("MDLSIM_CACHE", str(tmp_path_factory.getbasetemp() / "mdlsim-cache"))


@pytest.mark.slow      # the compiled integrator (numba's first compile) over the whole NEDC
@pytest.mark.parametrize("name, dt", [("BasicPowertrain", 0.1), ("FlexPowertrain", 0.05)])
def test_nedc_round_trip(name, dt):
    inv = load(f"models/{name}.mdl", "inverse")
    fwd = load(f"models/{name}.mdl", "forward")
    cyc = load_cycle("NEDC")
    t = np.arange(0.0, 1180.0 + dt / 2, dt)
    Y = SmoothDriver(2).reference(cyc, t, inv.RELATIVE_DEGREE[0])
    gear = cyc.gear_at(t)
    res = inv.simulate(t, {"v": Y}, w={"gear": gear})
    mode = np.zeros(t.shape, dtype=int)         # launch clutch: 1 engaged, 0 slipping at idle
    idle = inv.PARAMETERS.get("omega_idle")
    if idle is not None and "omega_e" in res.algebraic:
        mode = (res.algebraic["omega_e"] > idle * (1 + 1e-12)).astype(int)
    key = 2 * gear + mode
    edges = [0] + list(np.nonzero(np.diff(key))[0] + 1) + [len(t) - 1]
    worst, compared = 0.0, 0.0
    for a, b in zip(edges[:-1], edges[1:]):
        a += int(round(SETTLE / dt))
        if gear[a if a < len(t) else -1] == 0 or b - a < 4:
            continue
        ts = t[a:b]                         # sample b is already after the next switch
        fine = np.linspace(ts[0], ts[-1], 4 * (len(ts) - 1) + 1)
        u = CubicSpline(ts, res.u[0, a:b])(fine)[None]
        f = fwd.simulate(fine, u, x0=res.x[:, a], w={"gear": np.full(fine.shape, gear[a])},
                         rtol=1e-10, atol=1e-10, method="compiled")
        err = np.max(np.abs(np.interp(ts, fine, f["v"]) - Y[0, a:b]))
        worst = max(worst, err)
        compared += ts[-1] - ts[0]
    assert compared > 0.7 * 1180.0          # the stretches compared cover most of the cycle
    assert worst < 1e-3, f"speed error {worst:.3g} m/s"


def test_forward_rolls_back_at_standstill_without_failing():
    """Closed throttle at standstill: rolling resistance pushes the (brake-less) vehicle backwards;
    the analytic Jacobian then has 0 * (negative)**0.8 in the slipping clutch's branch, which the
    solver must survive (it takes differences there) — no NaN state, no failure."""
    fwd = load("models/BasicPowertrain.mdl", "forward")
    t = np.arange(0.0, 40.0, 0.1)
    u = np.full((1, t.size), 1e-6)
    res = fwd.simulate(t, u, x0=[0.0, 5000.0], w={"gear": np.zeros(t.size)}, method="LSODA")
    assert np.all(np.isfinite(res.x))
    assert res["v"].min() < 0.0                 # it did roll back (no brake), and was integrated there
