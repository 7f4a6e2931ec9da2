"""Sweeps of a model with zero dynamics over sets that have points without a solution (issue 16):
the flexible powertrain (zero dynamics p_i) on FTP75's first 200 s with wheel radii 0.30-0.50 m.
Where the prescribed acceleration needs p_i >= p_a the throttle has no effect (beta = 0) and the
BDF2 step holds p_i; the sweep must record each set's infeasible share instead of failing it, rank
every set, and give the rows run_cycle gives for the same parameters, batched (one NumPy BDF2
solve for the chunk) or one set at a time on the compiled step-by-step BDF2.

The independent fact: the sets with points without a solution are those where the rigid powertrain
(no zero dynamics: p_i algebraic, computed pointwise from the prescribed speed) needs p_i >= p_a
somewhere, and the flexible run holds p_i at least there."""
from __future__ import annotations

import numpy as np
import pytest

from mdlsim.stdlib.simulation import run_cycle
from mdlsim.stdlib.sweep import run as sweep_run
from mdlsim.stdlib.sweep import sweep

from .conftest import BASIC, FLEX, fresh, load, summary_metrics
from .test_sw_batch import _close

RADII = [0.30, 0.40, 0.45, 0.50]
T_END = 200.0
P_AMBIENT = 1e5          # Pa, the models' ambient pressure
CONTINUOUS = ("fuel_l_per_100km", "distance_km", "tracking_rms_kmh", "tracking_max_kmh", "outside_band_pct",
              "infeasible_pct")


def _sweep(**options):
    return sweep(load(FLEX), "FTP75", {"r": RADII}, driver="smooth:a=2", progress=False, t_end=T_END, **options)


def _single(r: float):
    return run_cycle(fresh(FLEX), "FTP75", "smooth:a=2", p={"r": r}, t_end=T_END)


@pytest.fixture(scope="module")
def singles():
    return [_single(r) for r in RADII]


@pytest.fixture(scope="module")
def rigid_p_i():
    """p_i of the rigid powertrain (algebraic) for each radius."""
    return [run_cycle(fresh(BASIC), "FTP75", "smooth:a=2", p={"r": r}, t_end=T_END).result["p_i"] for r in RADII]


def test_rigid_reference_needs_ambient_intake_pressure_for_large_wheels(rigid_p_i):
    """The reference itself: the rigid model needs p_i >= p_a only with the larger wheels."""
    assert [bool(np.any(p >= P_AMBIENT)) for p in rigid_p_i] == [False, True, True, True]


@pytest.mark.parametrize("compiled", [False, pytest.param(True, marks=pytest.mark.slow)],
                         ids=["batched-numpy", "compiled-per-set"])
def test_sweep_over_wheel_radii_records_the_held_points_and_ranks_every_set(singles, rigid_p_i, compiled,
                                                                           monkeypatch):
    if compiled:                      # (the compiled flavour, as for sweeps of COMPILED_SETS sets or more)
        monkeypatch.setattr(sweep_run, "COMPILED_SETS", 1)
    res = _sweep(chunk=1 if compiled else len(RADII))
    assert not res.errors
    share = np.asarray(res.columns["infeasible_pct"])
    assert share[0] == 0 and np.all(share[1:] > 0)
    assert np.all(np.diff(share[1:]) > 0)             # larger wheels: more of the time without a solution
    for k, run in enumerate(singles):
        ref = summary_metrics(run.summary)
        for name in CONTINUOUS:
            assert _close(res[name][k], ref[name]), (name, k, res[name][k], ref[name])
        held = run.result.infeasible_reason != 0
        assert np.all(held[rigid_p_i[k] >= P_AMBIENT])
        assert np.all(run.result["p_i"] < P_AMBIENT) and np.all(np.isfinite(run.result.u))
    by_fuel = res.top(len(RADII))
    assert by_fuel.info["rows"].tolist() == [3, 2, 1, 0]   # larger wheels, lower engine speed, less fuel
    assert np.all(np.diff(np.asarray(by_fuel.columns["fuel_l_per_100km"])) > 0)
    by_share = res.top(len(RADII), key="infeasible_pct")
    assert by_share.info["rows"].tolist() == [0, 1, 2, 3]
    assert "with points without a solution (inputs held there): 3 of 4" in res.summary()
