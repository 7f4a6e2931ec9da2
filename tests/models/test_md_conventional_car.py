"""The conventional car (models/ConventionalCar.mdl, FASTSim's 2012 Ford Fusion, issue 19): its
parameters and fuel map are FASTSim's file's (through mdlsim.stdlib.fastsim_conventional), its
fuel at standstill and at a steady speed by hand from FASTSim's efficiency table, and its fuel over
UDDS, HWFET and WLTC within 3 % of FASTSim's run (computed by FASTSim where it is installed, else
the figures of the bench's last FASTSim run)."""
from __future__ import annotations

import functools
import importlib.util
import json
import sys

import numpy as np
import pytest

from mdlsim.compiler.pipeline import load
from mdlsim.stdlib import fastsim_conventional as fc
from mdlsim.stdlib import fastsim_vehicle as fv
from .helpers import ROOT, model

CAR = model("ConventionalCar")
#: FASTSim's Fusion: peak brake power (W), auxiliaries (W), transmission efficiency, the first
#: four nodes of its efficiency table (fraction of the peak power, efficiency)
P_MAX, P_AUX, ETA_T = 130500.0, 700.0, 0.875
NODES = ((0.0, 0.10), (0.005, 0.12), (0.015, 0.16), (0.04, 0.22))
#: the fuel map's spline against FASTSim's linear table, relative, at most (the model's comment)
MAP_RTOL = 1.3e-3


@functools.lru_cache(maxsize=None)
def _module(mode: str):
    return load(CAR, mode)


def test_parameters_and_fuel_map_are_fastsims(tmp_path):
    veh = fv.read_vehicle(fc.FUSION_FILE)
    params = fc.conv_parameters(veh)
    defaults = _module("inverse").PARAMETERS
    assert {k: defaults[k] for k in params} == pytest.approx(params, rel=1e-12)
    assert params["m"] == veh["mass_kilograms"] and params["P_aux"] == veh["pwr_aux_base_watts"]
    (written,) = fc.write_tables(veh, tmp_path)
    assert written.read_text() == (ROOT / "models" / fc.ENGINE_TABLE).read_text()


def _fastsim_fuel_power(p: float) -> float:
    """P / eta(P / P_max), FASTSim's table interpolated linearly by hand (the first nodes)."""
    x = p / P_MAX
    for (x0, e0), (x1, e1) in zip(NODES, NODES[1:]):
        if x0 <= x <= x1:
            return p / (e0 + (e1 - e0) * (x - x0) / (x1 - x0))
    raise ValueError(x)


def test_fuel_at_standstill_and_at_a_steady_speed_by_hand():
    inv = _module("inverse")
    t = np.linspace(0.0, 2.0, 21)
    # at rest the engine gives the auxiliaries' 700 W: 0.00536 of its peak, between FASTSim's nodes
    # 0.005 (0.12) and 0.015 (0.16)
    rest = inv.simulate(t, {"v": np.zeros((2, t.size))})
    assert np.allclose(rest["P_e"], P_AUX, rtol=1e-12)
    assert np.allclose(rest["P_fuel"], _fastsim_fuel_power(P_AUX), rtol=MAP_RTOL)
    # at 15 m/s: the road load through the transmission and the auxiliaries (0.0346 of the peak)
    v = 15.0
    steady = inv.simulate(t, {"v": np.vstack([np.full(t.size, v), np.zeros(t.size)])})
    force = 0.5 * 1.1728476932776806 * 0.393 * 2.12 * v**2 + 1644.2724500334996 * 9.81 * 0.007
    p_e = force * v / ETA_T + P_AUX
    assert np.allclose(steady["F_req"], force, rtol=1e-12) and np.allclose(steady["P_e"], p_e, rtol=1e-12)
    assert np.allclose(steady["P_fuel"], _fastsim_fuel_power(p_e), rtol=MAP_RTOL)
    assert np.allclose(steady["W_f"], steady["P_fuel"] / 43.2e6, rtol=1e-12)


def test_refuses_what_it_does_not_model():
    veh = fv.read_vehicle(fc.FUSION_FILE)
    veh["pt_type"]["Conv"]["fc"]["pwr_idle_fuel_watts"] = 500.0
    with pytest.raises(ValueError, match="pwr_idle_fuel_watts"):
        fc.conv_parameters(veh)
    with pytest.raises(ValueError, match="not a conventional car"):
        fc.conv_parameters(fv.read_vehicle())


# ---------------------------------------------------------------- side by side with FASTSim
FASTSIM_CYCLES = ("UDDS", "HWFET", "WLTC")
RECORDED = ROOT / "bench" / "results" / "fastsim_conv.json"
#: issue 19's goal
GOAL = 0.03
#: the engine's mean efficiency: the same table, what is left is the spline and the cycle's steps
SAME_TABLE = 0.005


def _fastsim_figures() -> tuple[dict, str]:
    """FASTSim's figures for the Fusion on the three cycles: computed by FASTSim now where it is
    installed (the bench extra), else those it computed in the last bench run (bench_fastsim_conv.py)."""
    if importlib.util.find_spec("fastsim") is None:
        return json.loads(RECORDED.read_text()), "recorded"
    sys.path.insert(0, str(ROOT / "bench"))
    from bench_fastsim_conv import fastsim_run
    return {c: {"fastsim": fastsim_run(c, 0)} for c in FASTSIM_CYCLES}, "computed"


@pytest.mark.slow          # three cycles at 0.1 s and FASTSim's three runs: about 5 s
def test_fuel_within_3_percent_of_fastsim():
    sys.path.insert(0, str(ROOT / "bench"))
    from bench_fastsim_conv import our_run

    figures, how = _fastsim_figures()
    inv = _module("inverse")
    for cycle in FASTSIM_CYCLES:
        fs = figures[cycle]["fastsim"]
        ours = our_run(inv, cycle, 0)
        assert fs["trace_met"] and ours["infeasible"] == 0, (cycle, how)
        assert ours["distance_m"] == pytest.approx(fs["distance_m"], rel=1e-3), cycle
        per_km = ours["fuel_j"] / ours["distance_m"]
        assert per_km == pytest.approx(fs["fuel_j"] / fs["distance_m"], rel=GOAL), (cycle, how)
        assert ours["engine_j"] / ours["fuel_j"] == pytest.approx(fs["engine_j"] / fs["fuel_j"], rel=SAME_TABLE)
