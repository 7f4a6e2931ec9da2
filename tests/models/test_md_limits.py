"""The machine's and the battery's limits are enforced in an inverse run (issue 19): where the
prescribed speed asks for more torque or power than the machine has, more current than the
battery may give, or takes the SOC out of its window, the points are infeasible (reason
BEYOND_COMPONENT), with the limit named in words in the run's summary. A machine on a battery
drives a body of 800 kg through a wheel of 0.5 m without road load, at a constant acceleration:
every quantity has a closed form."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid

from mdlsim.compiler.pipeline import load
from mdlsim.stdlib.cycles import Cycle
from mdlsim.stdlib.runtime.feasibility import BEYOND_COMPONENT, FEASIBLE, REASONS
from mdlsim.stdlib.simulation import run_cycle
from .helpers import mdl_file

#: the model compiles in 10-20 s on a shared machine: a slow test
pytestmark = pytest.mark.slow

M, R_WHEEL, A = 800.0, 0.5, 0.4                  # body, wheel, acceleration (m/s^2)
TAU_MAX, P_MAX, I_MAX, R_B, V_OC, Q = 200.0, 8000.0, 25.0, 0.1, 300.0, 36000.0
T = np.linspace(0.0, 100.0, 1001)
V = 5.0 + A * T                                  # 5 -> 45 m/s


def _closed_form(soc0: float):
    tau = M * A * R_WHEEL                         # 160 N.m, below the peak torque
    w = V / R_WHEEL
    avail = P_MAX / np.maximum(w, P_MAX / TAU_MAX)
    p = tau * w
    current = (V_OC - np.sqrt(V_OC**2 - 4 * R_B * p)) / (2 * R_B)
    soc = soc0 - cumulative_trapezoid(current, T, initial=0.0) / Q
    return tau, avail - tau, I_MAX - current, soc


@pytest.fixture(scope="module")
def inverse():
    return load(mdl_file("MachineLimit"), "inverse")


def test_points_beyond_the_machine_and_the_battery_are_infeasible(inverse):
    soc0 = 0.068
    tau, margin, margin_i, soc = _closed_form(soc0)
    r = inverse.simulate(T, {"v": np.vstack([V, np.full_like(T, A)])}, eta0=[soc0])
    assert np.asarray(r["tau"]) == pytest.approx(np.full_like(T, tau), rel=1e-9)
    assert np.asarray(r["machine.margin"]) == pytest.approx(margin, rel=1e-9, abs=1e-9)
    assert np.asarray(r["battery.margin_I"]) == pytest.approx(margin_i, rel=1e-9, abs=1e-9)
    assert np.asarray(r["battery.SOC"]) == pytest.approx(soc, abs=1e-5)
    beyond = (margin < 0) | (margin_i < 0) | (soc < 0.05)
    # each limit is reached inside the run, at a different time: power at 25 m/s (t = 50 s), the
    # current at P = (V_oc - R I_max) I_max (t = 45.6 s), the SOC window's bottom earlier
    assert 0 < np.argmax(soc < 0.05) < np.argmax(margin_i < 0) < np.argmax(margin < 0)
    edge = np.abs(np.diff(beyond.astype(int), prepend=0)) > 0      # a point at a limit's crossing
    ok = ~(edge | np.roll(edge, -1))
    assert np.array_equal(~np.asarray(r.feasible)[ok], beyond[ok])
    assert set(np.asarray(r.infeasible_reason)[beyond & ok]) == {BEYOND_COMPONENT}
    assert set(np.asarray(r.infeasible_reason)[~beyond & ok]) == {FEASIBLE}
    assert "limit" in REASONS[BEYOND_COMPONENT]


def test_the_summary_names_the_limit(inverse):
    cycle = Cycle(name="ramp", t=T, v=V)
    run = run_cycle(inverse, cycle, "smooth:a=0.5")
    by_name = {s.input: s for s in run.summary.stretches}
    assert {"machine.margin", "battery.margin_I"} <= set(by_name)
    text = by_name["machine.margin"].describe()
    assert text.startswith("machine.margin below 0 from ") and "Torque margin" in text
    assert by_name["machine.margin"].t_start == pytest.approx(50.0, abs=0.5)
    assert "Current margin" in by_name["battery.margin_I"].describe()
    assert not np.all(run.result.feasible)
