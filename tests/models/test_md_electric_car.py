"""The electric drive's components (issue 19) at hand-computed operating points, and the electric car
(models/ElectricCar.mdl, FASTSim's 2016 Nissan Leaf): its parameters and tables are FASTSim's file's
(through mdlsim.stdlib.fastsim_vehicle), and an inverse run's energy balance closes: the battery's
chemical energy is the traction at the wheels plus every loss plus the auxiliaries."""
from __future__ import annotations

import functools
import importlib.util
import json
import math
import sys

import numpy as np
import pytest

from mdlsim.compiler.pipeline import load
from mdlsim.stdlib import fastsim_vehicle as fv
from mdlsim.stdlib.simulation import run_cycle
from .helpers import ROOT, model

#: the electric car compiles in 15-20 s (its limits' min/max): every test of it is a slow test
pytestmark = pytest.mark.slow

CAR = model("ElectricCar")
W_NODE = 500.0            # rad/s: a speed node of the loss map
I_R, R_WHEEL = 8.19, 0.336
V_NOM, R_B, P_AUX = 360.0, 0.06529342962, 250.0


@functools.lru_cache(maxsize=None)
def _module(mode: str):
    return load(CAR, mode)


def _at(tau_req: float, w: float = W_NODE, soc: float = 0.9, p=None):
    """Every variable of the car at machine speed ``w``, SOC ``soc`` and the request ``tau_req``."""
    fwd = _module("forward")
    r = fwd.simulate(np.array([0.0, 1e-6]), np.full((1, 2), tau_req), p=p, x0=[w * R_WHEEL / I_R, soc])
    return _First(r)


class _First:
    """A run's values at its first point, by name."""

    def __init__(self, result):
        self.result = result

    def __getitem__(self, name: str) -> float:
        return float(self.result[name][0])


def _current(p: float, r_b: float = R_B) -> float:
    # P = (V_oc - R I) I, the root that goes to P / V_oc as R -> 0
    return (V_NOM - math.sqrt(V_NOM**2 - 4 * r_b * p)) / (2 * r_b)


def test_driving_point_by_hand():
    # 101.6 N.m at 500 rad/s: 50.8 kW, 0.635 of the 80 kW peak; FASTSim's table has 0.95 at 0.6 and
    # 0.94 at 0.8: eta = 0.95 - 0.01 * 0.035 / 0.2 (a node of the map: exact)
    r = _at(101.6)
    p_mech = 101.6 * W_NODE
    eta = 0.95 - 0.01 * 0.035 / 0.2
    assert r["machine.tau"] == pytest.approx(101.6, rel=1e-12)
    assert r["machine.P_loss"] == pytest.approx(p_mech * (1 / eta - 1), rel=1e-9)
    p_bat = p_mech / eta + P_AUX
    assert r["P_bat"] == pytest.approx(p_bat, rel=1e-9)
    assert r["battery.I"] == pytest.approx(_current(p_bat), rel=1e-9)
    assert r["battery.V"] == pytest.approx(V_NOM - R_B * _current(p_bat), rel=1e-9)
    assert r["reduction.P_loss"] == pytest.approx(0.02 * p_mech, rel=1e-9)
    assert r["blend.T_brake"] == 0.0
    assert r["machine.margin"] == pytest.approx(80e3 / W_NODE - 101.6, rel=1e-9)


def test_braking_beyond_the_generator_limit_by_hand():
    # at 500 rad/s the machine has 80 kW / 500 = 160 N.m; a request of -300 N.m: the machine
    # recovers at -160 N.m, the friction brake takes the other 140 N.m, at the wheels 140 i / eta
    r = _at(-300.0)
    assert r["machine.tau"] == pytest.approx(-160.0, rel=1e-12)
    assert r["blend.T_brake"] == pytest.approx(140.0 * I_R / 0.98, rel=1e-12)
    # recovering, the wheels give the machine's side 0.98 of their power: loss (1/0.98 - 1) |P|
    assert r["reduction.P_loss"] == pytest.approx(160.0 * W_NODE * (1 / 0.98 - 1), rel=1e-9)
    # FASTSim's efficiency on every regenerative step is its table's first value, 0.84
    assert r["machine.P_loss"] == pytest.approx(0.16 * 160.0 * W_NODE, rel=2e-3)
    p_bat = -160.0 * W_NODE + r["machine.P_loss"] + P_AUX
    assert r["battery.I"] == pytest.approx(_current(p_bat), rel=1e-9) and r["battery.I"] < 0
    # the wheels see the whole request through the reduction: i tau_req / eta
    wheel_torque = -r["reduction.flange_b.tau"] - r["blend.T_brake"]
    assert wheel_torque == pytest.approx(I_R * -300.0 / 0.98, rel=1e-12)


def test_parameters_and_tables_are_fastsims():
    veh = fv.read_vehicle()
    params = fv.bev_parameters(veh)
    defaults = _module("inverse").PARAMETERS
    assert {k: defaults[k] for k in params} == pytest.approx(params, rel=1e-9)
    assert params["m_ref"] == veh["mass_kilograms"] and params["P_aux"] == veh["pwr_aux_base_watts"]
    w, tau = fv.map_nodes(params)
    table = np.genfromtxt(model("ElectricCar_machine").replace(".mdl", ".csv"), delimiter=",", skip_header=2)
    assert np.allclose(table[:, 0], w) and np.allclose(table[:, 1:], fv.machine_losses(veh, w[:, None], tau[None, :]),
                                                       rtol=1e-9, atol=1e-6)


def test_a_battery_twice_as_large_has_half_the_resistance_and_twice_the_current_limit():
    r = _at(101.6, p={"E_bat": 216e6})
    p_bat = 101.6 * W_NODE / (0.95 - 0.01 * 0.035 / 0.2) + P_AUX
    assert r["battery.I"] == pytest.approx(_current(p_bat, R_B / 2), rel=1e-9)
    assert r["battery.margin_I"] == pytest.approx(2 * 86e3 / V_NOM - r["battery.I"], rel=1e-9)


def test_refuses_a_vehicle_that_is_not_electric():
    with pytest.raises(ValueError, match="not a battery-electric vehicle"):
        fv.bev_parameters({"name": "2012 Ford Fusion", "pt_type": {"Conv": {}}, "chassis": {}})


def test_energy_balance_closes_on_udds():
    run = run_cycle(_module("inverse"), "UDDS", "smooth:a=2", dt=0.1)
    r, t = run.result, run.result.t
    assert not run.summary.stretches and run.summary.outside_band == 0.0
    w_wheel = r["wheels.w"]
    inertia = (-r["reduction.flange_b.tau"] + r["wheels.flange_b.tau"]) * w_wheel
    traction = r["chassis.F"] * r["v"] + inertia
    losses = r["machine.P_loss"] + r["reduction.P_loss"] + r["battery.P_loss"] + r["blend.T_brake"] * w_wheel

    def energy(p):
        return float(np.trapezoid(p, t))
    e_bat = energy(r["battery.P_chem"])
    assert abs(e_bat - energy(traction) - energy(losses) - energy(r["aux.P_aux"])) < 1e-6 * e_bat
    # the wheels' share is their kinetic energy: 0 from rest to rest (to the trapezoid rule's error)
    assert abs(energy(inertia)) < 1e-4 * e_bat
    # SOC: der(SOC) = -I/Q, Q = 108 MJ / 360 V
    d_soc = r["SOC"][0] - r["SOC"][-1]
    assert d_soc == pytest.approx(energy(r["battery.I"]) / (108e6 / V_NOM), rel=1e-4)
    assert 0.05 < r["SOC"][-1] < r["SOC"][0] == pytest.approx(0.95)
    # the summary's rows: the same balance from the model's own P_traction, P_losses, P_auxiliaries
    extra = run.summary.extra
    chem_kwh = e_bat / 3.6e6 / (run.summary.distance_m / 1e5)
    assert extra["electricity"].startswith(f"{chem_kwh:.3f} kWh/100 km from the battery")
    residual = float(extra["energy balance"].split("residual ")[1].split()[0])
    assert abs(residual) < 1e-9
    assert extra["SOC"].startswith("0.9500 -> ") and extra["limits"].startswith("none reached")


def test_us06_asks_for_more_torque_than_the_machine_has_and_the_summary_says_where():
    run = run_cycle(_module("inverse"), "US06", "smooth:a=0.5", dt=0.1)
    r, t = run.result, run.result.t
    w = r["v"] / R_WHEEL * I_R
    beyond = np.abs(r["machine.tau"]) > 80e3 / np.maximum(w, 80e3 / 254.0) + 1e-9     # the limit by hand
    assert beyond.any() and np.array_equal(beyond, r["machine.margin"] < 0)
    assert 45.0 < t[beyond].min() < 55.0                             # from the first hard acceleration on
    assert "machine.margin below 0" in run.summary.extra["limits"]
    assert any(s.input == "tau_req" and s.kind == "above max" for s in run.summary.stretches)   # 254 N.m


# ---------------------------------------------------------------- side by side with FASTSim
FASTSIM_CYCLES = ("UDDS", "HWFET", "WLTC")
RECORDED = ROOT / "bench" / "results" / "fastsim_ev.json"
#: issue 19's goal where the two models describe the same physics (the energy at the battery's
#: terminals: road load, wheels, reduction, machine, auxiliaries); the chemical energy differs by
#: the batteries' models (docs/electric_car.md)
SAME_PHYSICS = 0.03
#: FASTSim with its machine table interpolated as ours: what is left is the cycle's discretisation
SAME_TABLE = 0.01


def _fastsim_figures() -> tuple[dict, str]:
    """FASTSim's figures for the Leaf on the three cycles: computed by FASTSim now where it is
    installed (the bench extra), else those it computed in the last bench run (bench_fastsim_ev.py)."""
    if importlib.util.find_spec("fastsim") is None:
        return json.loads(RECORDED.read_text()), "recorded"
    sys.path.insert(0, str(ROOT / "bench"))
    from bench_fastsim_ev import fastsim_run
    return {c: {"fastsim": fastsim_run(c, 0), "fastsim_linear": fastsim_run(c, 0, linear_map=True)}
            for c in FASTSIM_CYCLES}, "computed"


def test_energy_within_3_percent_of_fastsim_where_the_physics_is_the_same():
    sys.path.insert(0, str(ROOT / "bench"))
    from bench_fastsim_ev import our_run

    figures, how = _fastsim_figures()
    inv = _module("inverse")
    for cycle in FASTSIM_CYCLES:
        fs, lin = figures[cycle]["fastsim"], figures[cycle]["fastsim_linear"]
        ours = our_run(inv, cycle, 0)
        assert ours["distance_m"] == pytest.approx(fs["distance_m"], rel=1e-3), cycle
        terminal = fv.per_100km(ours["terminal_j"], ours["distance_m"])
        reference, same_table = (fv.per_100km(r["terminal_j"], r["distance_m"]) for r in (fs, lin))
        assert terminal == pytest.approx(reference, rel=SAME_PHYSICS), (cycle, how)
        assert terminal == pytest.approx(same_table, rel=SAME_TABLE), (cycle, how)
        # the chemical energy: ours lower by the batteries' losses and FASTSim's lower-node table
        explained = (fs["battery_loss_j"] - ours["battery_loss_j"] + fs["machine_loss_j"] - lin["machine_loss_j"])
        assert ours["chemical_j"] + explained == pytest.approx(fs["chemical_j"], rel=SAME_TABLE), (cycle, how)
        assert ours["soc_end"] == pytest.approx(fs["soc_end"], abs=0.003), (cycle, how)
