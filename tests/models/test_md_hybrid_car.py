"""The hybrid drive's components (issue 19) at hand-computed operating points, and the hybrid car
(models/HybridCar.mdl, FASTSim's 2016 Toyota Prius Two): its parameters and tables are FASTSim's
file's (through mdlsim.stdlib.fastsim_hybrid); the energy management splits the request as its
rules say; an inverse run's energy balance closes (the battery's chemical energy and the fuel's
are the traction at the wheels plus every loss plus the auxiliaries) and the run is charge
sustaining."""
from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from scipy.interpolate import RectBivariateSpline

from mdlsim.compiler.pipeline import load
from mdlsim.stdlib import fastsim_hybrid as fh
from mdlsim.stdlib import fastsim_vehicle as fv
from mdlsim.stdlib.simulation import run_cycle
from .helpers import MODELS, model

#: the hybrid car compiles in 1-2 minutes on a shared machine: every test of it is a slow test
pytestmark = pytest.mark.slow

CAR = model("HybridCar")
I_R, R_WHEEL, M = 10.0, 0.3175, 1635.0
P_EM, TAU_MAX, P_OPT, P_AUX, E_USABLE = 53e3, 163.0, 9940.0, 1050.0, 2.7e6 * 0.7
#: FASTSim's engine efficiency table (fraction of 71 kW) and machine table (fraction of 53 kW)
FC_FRAC = [0.0, 0.005, 0.015, 0.04, 0.06, 0.1, 0.14, 0.2, 0.4, 0.6, 0.8, 1.0]
FC_EFF = [0.08, 0.1, 0.26, 0.33, 0.355, 0.37, 0.38, 0.38, 0.35, 0.34, 0.33, 0.32]
EM_FRAC = [0.0, 0.02, 0.04, 0.06, 0.08, 0.1, 0.2, 0.4, 0.6, 0.8, 1.0]
EM_EFF = [0.85, 0.85, 0.87, 0.89, 0.9, 0.91, 0.93, 0.94, 0.94, 0.93, 0.92]


@functools.lru_cache(maxsize=None)
def _module(mode: str):
    return load(CAR, mode)


def _at(tau_req: float, v: float, soc: float) -> dict:
    """Every variable of the car at speed ``v``, SOC ``soc`` and the request ``tau_req``."""
    r = _module("forward").simulate(np.array([0.0, 1e-6]), np.full((1, 2), tau_req), x0=[v, soc])
    return _First(r)


class _First:
    def __init__(self, result):
        self.result = result

    def __getitem__(self, name: str) -> float:
        return float(self.result[name][0])


def _ems(p_req: float, v: float, soc: float) -> float:
    """The energy management's engine power, by its rules (docs/hybrid_car.md), by hand."""
    w = v / R_WHEEL * I_R
    p_avail = P_EM / max(w, P_EM / TAU_MAX) * w
    soc_on = 0.25 + 0.5 * M * max(26.8224**2 - v**2, 0) / E_USABLE
    soc_d = 0.25 + 0.5 * M * max(22.352**2 - v**2, 0) / E_USABLE + 0.03
    d = (1 + math.tanh((soc - soc_d) / 0.01)) / 2
    s = d * (1 + math.tanh((soc - soc_on) / 0.01)) / 2
    p_th = s * (p_avail + 2000) - (1 - s) * 1000
    k_on = (1 + math.tanh((p_req - p_th) / 1000)) / 2
    return k_on * (P_OPT + (1 - d) * max(p_req + 2 * P_AUX - P_OPT, 0) + d * max(p_req - P_EM, 0))


def _map(w: float, tau: float) -> float:
    """scipy's bicubic spline through the machine's loss map (the model's table2D)."""
    data = np.genfromtxt(MODELS / fh.MACHINE_TABLE, delimiter=",", skip_header=1)
    spline = RectBivariateSpline(data[1:, 0], data[0, 1:], data[1:, 1:], kx=3, ky=3, s=0)
    return float(spline.ev(w, tau))


def _fuel(p: float) -> float:
    return p / float(np.interp(p / 71e3, FC_FRAC, FC_EFF))


def test_parameters_and_tables_are_fastsims(tmp_path):
    veh = fv.read_vehicle(fh.PRIUS_FILE)
    params = fh.hev_parameters(veh)
    defaults = _module("forward").PARAMETERS
    assert {k: defaults[k] for k in params} == pytest.approx(params, rel=1e-9)
    assert params["m"] == veh["mass_kilograms"] and params["P_opt"] == pytest.approx(0.14 * 71e3)
    for path in fh.write_tables(veh, tmp_path):
        assert path.read_text() == (MODELS / path.name).read_text()
    table = np.genfromtxt(MODELS / fh.ENGINE_TABLE, delimiter=",", skip_header=2)
    assert table[:, 1] == pytest.approx([_fuel(p) if p > 0 else 0.0 for p in table[:, 0]], rel=1e-9)


def test_low_soc_the_engine_runs_at_its_best_power_and_charges():
    # 15 m/s (machine 472.4 rad/s, above its base speed: 53 kW available), SOC 0.30 (below the
    # buffer 0.25 + 0.5 m (26.82^2 - 15^2) / E_usable = 0.466), a request of 5 kW
    v, soc = 15.0, 0.30
    w = v / R_WHEEL * I_R
    tau_req = 5000.0 / w
    r = _at(tau_req, v, soc)
    p_e = _ems(5000.0, v, soc)
    assert r["engine.P"] == pytest.approx(p_e, rel=1e-9)
    assert r["coupling.tau"] == pytest.approx(p_e / w, rel=1e-9) and abs(r["coupling.P_loss"]) < 1e-9 * p_e
    assert r["machine.tau"] == pytest.approx(tau_req - p_e / w, rel=1e-9)
    assert r["W_f"] == pytest.approx(_fuel(p_e) / 42.6e6, rel=2e-4)       # the spline through the map's nodes
    # generating: the machine loses (1 - 0.85) of what it converts (FASTSim's first efficiency)
    p_mech = r["machine.tau"] * w
    assert p_mech < 0 and r["machine.P_loss"] == pytest.approx(_map(w, r["machine.tau"]), rel=1e-9)
    assert r["machine.P_loss"] == pytest.approx(-p_mech * 0.15, rel=1e-2)     # the spline of this
    assert r["P_bat"] == pytest.approx(p_mech + r["machine.P_loss"] + P_AUX, rel=1e-9)


def test_high_soc_the_machine_drives_alone():
    v, soc = 15.0, 0.80
    w = v / R_WHEEL * I_R
    r = _at(20000.0 / w, v, soc)
    assert _ems(20000.0, v, soc) < 1e-6 and r["engine.P"] < 1e-6 and r["W_f"] < 1e-12
    p_mech = 20000.0
    eta = float(np.interp(p_mech / P_EM, EM_FRAC, EM_EFF))
    assert r["machine.P_loss"] == pytest.approx(_map(w, 20000.0 / w), rel=1e-9)
    assert r["machine.P_loss"] == pytest.approx(p_mech * (1 / eta - 1), rel=1e-2)     # the spline of this


def test_beyond_the_machine_the_engine_takes_the_rest():
    # 70 kW at 25 m/s, SOC 0.8: the machine gives its 53 kW less P_opt, the engine the rest
    v, soc = 25.0, 0.80
    w = v / R_WHEEL * I_R
    r = _at(70e3 / w, v, soc)
    assert r["engine.P"] == pytest.approx(P_OPT + 70e3 - P_EM, rel=1e-6)
    assert r["machine.tau"] * w == pytest.approx(P_EM - P_OPT, rel=1e-6)


def test_at_standstill_a_low_battery_is_charged_through_the_generator():
    r = _at(0.0, 0.0, 0.30)
    p_e = _ems(0.0, 0.0, 0.30)
    assert p_e == pytest.approx(P_OPT * (1 + math.tanh(1)) / 2, rel=1e-6)     # the engine runs, at P_opt
    assert r["engine.P"] == pytest.approx(p_e, rel=1e-9)
    assert r["coupling.P_gen"] == pytest.approx(p_e, rel=1e-9)             # all of it through the generator
    assert r["coupling.P_elec"] == pytest.approx(-0.85 * p_e, rel=1e-9)
    assert r["P_bat"] == pytest.approx(P_AUX - 0.85 * p_e, rel=1e-9)


def test_energy_balance_closes_and_the_charge_is_sustained_on_udds():
    run = run_cycle(_module("inverse"), "UDDS", "smooth:a=0.5", dt=0.1, eta0=[0.55])
    r, t = run.result, run.result.t
    assert not run.summary.stretches and run.summary.outside_band == 0.0
    w_wheel = r["wheels.w"]
    inertia = (-r["reduction.flange_b.tau"] + r["wheels.flange_b.tau"]) * w_wheel
    traction = r["chassis.F"] * r["v"] + inertia
    losses = (r["engine.P_loss"] + r["coupling.P_loss"] + r["machine.P_loss"] + r["reduction.P_loss"]
              + r["battery.P_loss"] + r["blend.T_brake"] * w_wheel)

    def energy(p):
        return float(np.trapezoid(p, t))
    e_in = energy(r["battery.P_chem"]) + energy(r["engine.P_fuel"])
    assert abs(e_in - energy(traction) - energy(losses) - energy(r["aux.P_aux"])) < 1e-6 * e_in
    # the fuel: the fuel power over the heating value, per distance, at 0.745 kg/l, no idle flow
    litres = energy(r["W_f"]) / 0.745
    assert run.summary.fuel_l_per_100km == pytest.approx(litres / (run.summary.distance_m / 1e5), rel=1e-9)
    assert energy(r["W_f"]) == pytest.approx(energy(r["engine.P_fuel"]) / 42.6e6, rel=1e-12)
    soc = np.asarray(r["SOC"])
    assert 0.25 <= soc.min() and abs(soc[-1] - soc[0]) < 0.1
    residual = float(run.summary.extra["energy balance"].split("residual ")[1].split()[0])
    assert abs(residual) < 1e-9


#: the pack (models/HybridCar.mdl): nominal voltage, resistance, energy; the coupling's split speed
#: and generator efficiency
V_NOM, R_B, E_BAT, W_SPLIT, ETA_GEN = 201.6, 0.06179885170305002, 2.7e6, 100.0, 0.85


@functools.lru_cache(maxsize=None)
def _loss_map() -> RectBivariateSpline:
    data = np.genfromtxt(MODELS / fh.MACHINE_TABLE, delimiter=",", skip_header=1)
    return RectBivariateSpline(data[1:, 0], data[0, 1:], data[1:, 1:], kx=3, ky=3, s=0)


def _soc_rate(soc: float, tau_req: float, v: float) -> float:
    """der(SOC) of the car by hand (the components' equations, the energy management's rules,
    scipy's spline of the loss map) at the request ``tau_req`` and speed ``v``."""
    w = v / R_WHEEL * I_R
    tau_avail = P_EM / max(w, P_EM / TAU_MAX)
    p_e = _ems(tau_req * w, v, soc)
    tau_c = p_e / max(w, W_SPLIT)
    tau_m = max(tau_req, -tau_avail) - tau_c
    spline = _loss_map()
    lo, hi = spline.get_knots()
    loss = float(spline.ev(min(max(w, lo[0]), lo[-1]), min(max(tau_m, hi[0]), hi[-1])))
    p = tau_m * w + loss - ETA_GEN * (p_e - tau_c * w) + P_AUX
    current = 2 * p / (V_NOM + math.sqrt(V_NOM**2 - 4 * R_B * p))
    return -current / (E_BAT / V_NOM)


def test_the_soc_compiled_step_by_step_and_all_at_once_against_solve_ivp():
    """The SOC of an inverse run on UDDS, integrated step by step in the compiled loop and all at
    once by the NumPy passes (the same BDF2 equations), against scipy's solve_ivp of der(SOC) by
    hand, driven by the run's request and speed (which do not depend on the SOC)."""
    from scipy.integrate import solve_ivp

    runs = {m: run_cycle(_module("inverse"), "UDDS", "smooth:a=0.5", dt=0.1, eta0=[0.55], method=m).result
            for m in ("compiled", "numpy")}
    assert "compiled loop" in runs["compiled"].stats["method"]
    assert "all steps at once" in runs["numpy"].stats["method"]
    r = runs["numpy"]
    t, tau, v = r.t, np.asarray(r["tau_req"]), np.asarray(r["v"])
    # the request does not depend on the SOC: both solve its equation to the Newton tolerance
    assert np.max(np.abs(tau - runs["compiled"]["tau_req"])) < 1e-9 * np.max(np.abs(tau))
    ref = solve_ivp(lambda tt, y: [_soc_rate(y[0], np.interp(tt, t, tau), np.interp(tt, t, v))],
                    (t[0], t[-1]), [0.55], t_eval=t, rtol=1e-10, atol=1e-12, max_step=0.1)
    assert ref.success
    compiled, numpy_soc = np.asarray(runs["compiled"]["SOC"]), np.asarray(r["SOC"])
    # both solve the same discrete equations to the Newton tolerance (1e-10 a step, over 13,690 steps)
    assert np.max(np.abs(compiled - numpy_soc)) < 1e-6
    # and follow the ODE to the BDF2 step's error on the 0.1-s grid
    assert np.max(np.abs(compiled - ref.y[0])) < 2e-4
    assert np.max(np.abs(numpy_soc - ref.y[0])) < 2e-4
