"""The optimisation API: CycleObjective returns run_cycle's / mdlc simulate's numbers, is
cheap to call (no recompilation, no re-smoothing, no new gear schedule) and drives
scipy.optimize.minimize (Nelder-Mead over two gear ratios)."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from scipy.optimize import minimize

from mdlsim.stdlib.simulation import run_cycle
from mdlsim.stdlib.sweep import METRICS, CycleObjective, Evaluation, SweepError

from .conftest import BASIC, FLEX, ROOT, fresh, load, summary_metrics

COMPARED = [m for m in METRICS if m != "wall_time_s"]


@pytest.fixture(scope="module")
def objective():
    return CycleObjective(load(BASIC), "NEDC", "smooth:a=2", names=["i[1]", "i[2]"], base_params={"m": 1500.0})


@pytest.mark.parametrize("path", [BASIC, pytest.param(FLEX, marks=pytest.mark.slow)])   # (numba's BDF2 kernel)
def test_equals_run_cycle(path):
    """The same numbers as a fresh run_cycle: the counts exactly, the rest to 1e-12 (the
    objective runs an algebraic model's compiled loop (numba): the same expressions point by
    point, libm's functions instead of NumPy's; a fresh module's first run the NumPy passes)."""
    obj = CycleObjective(load(path), "NEDC", "smooth:a=2", names=["i[2]", "i[3]"], base_params={"m": 1500.0})
    for x in ([6.5, 4.4], [7.2, 4.9], [6.5, 4.4], [7.2, 4.9]):       # repeated points too
        ev = obj(x)
        assert isinstance(ev, Evaluation) and float(ev) == ev["fuel_l_per_100km"]
        assert str(ev) == repr(ev) == repr(float(ev))        # printed as the plain number (l/100 km)
        ref = summary_metrics(run_cycle(fresh(path), "NEDC", "smooth:a=2",
                                        p={"m": 1500.0, "i[2]": x[0], "i[3]": x[1]}).summary)
        for name in COMPARED:
            if name in ("infeasible_stretches", "feasible"):
                assert ev[name] == ref[name], (name, x, ev[name], ref[name])
            else:
                assert ev[name] == pytest.approx(ref[name], rel=1e-12, abs=1e-12), (name, x, ev[name], ref[name])
        assert ev.params == {"i[2]": x[0], "i[3]": x[1]}


def test_equals_mdlc_simulate(objective):
    """The figures a fresh ``mdlc simulate --set ... --json`` prints."""
    ev = objective([12.5, 7.1])
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.run([sys.executable, "-m", "mdlsim.compiler.cli", "simulate", BASIC, "--cycle", "NEDC", "--mode",
                           "inverse", "--driver", "smooth:a=2", "--set", "m=1500", "--set", "i[1]=12.5",
                           "--set", "i[2]=7.1", "--json"], capture_output=True, text=True, env=env, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)["inverse"]
    same = dict(rel=1e-12, abs=1e-12)      # (the objective runs the compiled loop, mdlc the NumPy passes)
    assert ev["fuel_l_per_100km"] == pytest.approx(out["fuel_l_per_100km"], **same)
    assert ev["distance_km"] == pytest.approx(out["distance_km"], **same)
    assert ev["tracking_rms_kmh"] == pytest.approx(out["tracking_rms"] * 3.6, **same)
    assert ev["tracking_max_kmh"] == pytest.approx(out["tracking_max"] * 3.6, **same)
    assert ev["outside_band_pct"] == pytest.approx(100 * out["outside_band"], **same)
    assert ev["infeasible_stretches"] == len(out["stretches"])
    assert ev["infeasible_s"] == sum(s["t_end"] - s["t_start"] for s in out["stretches"])


def test_batch_equals_single_calls(objective):
    X = np.array([[12.0, 6.5], [13.0, 7.0], [14.0, 7.5]])
    res = objective.batch(X, chunk=2)
    assert len(res) == 3 and res.names == ("i[1]", "i[2]")
    assert np.array_equal(res["i[1]"], X[:, 0])
    for k, x in enumerate(X):
        ev = objective(x)
        for name in COMPARED:
            a, b = float(res[name][k]), float(ev[name])
            assert abs(a - b) <= 1e-12 * max(abs(a), abs(b)), (name, k)
    assert np.allclose(objective.values(X), res["fuel_l_per_100km"], rtol=1e-15, atol=0)


def test_calls_are_cheap(objective, monkeypatch):
    """No recompilation, no smoothing of the cycle, no gear schedule per call."""
    import mdlsim.compiler.pipeline as pipeline
    import mdlsim.stdlib.drivers as drivers
    import mdlsim.stdlib.simulation as simulation
    import mdlsim.stdlib.sweep.context as context
    calls = []
    monkeypatch.setattr(pipeline, "generate", lambda *a, **k: calls.append("generate"))
    monkeypatch.setattr(drivers.SmoothDriver, "reference", lambda *a, **k: calls.append("reference"))
    monkeypatch.setattr(simulation, "known_inputs", lambda *a, **k: calls.append("known_inputs"))
    monkeypatch.setattr(context, "known_inputs", lambda *a, **k: calls.append("known_inputs"))
    for x in ([12.0, 6.5], [12.1, 6.6], [12.2, 6.7]):
        assert np.isfinite(objective(x))
    objective.batch([[12.0, 6.5], [12.3, 6.9]])
    assert calls == []


def test_nelder_mead_over_two_gear_ratios(objective):
    x0 = objective.x0
    assert list(x0) == [13.1482, 6.8464]
    f0 = float(objective(x0))
    bounds = [(0.8 * x0[0], 1.2 * x0[0]), (0.8 * x0[1], 1.2 * x0[1])]
    opt = minimize(objective, x0, method="Nelder-Mead", bounds=bounds,
                   options={"maxfev": 40, "xatol": 1e-3, "fatol": 1e-6})
    assert opt.nfev <= 41 and opt.fun < f0
    assert np.all(opt.x >= [b[0] for b in bounds]) and np.all(opt.x <= [b[1] for b in bounds])
    best = objective(opt.x)
    assert float(best) == opt.fun


def test_penalty_and_sign():
    obj = CycleObjective(load(BASIC), "NEDC", "smooth:a=2", names=["i[1]"], penalty=0.01)
    ev = obj([13.0])
    assert float(ev) == ev["fuel_l_per_100km"] + 0.01 * ev["infeasible_s"]
    neg = CycleObjective(load(BASIC), "NEDC", "smooth:a=2", names=["i[1]"], metric="distance_km", sign=-1)
    assert float(neg([13.0])) == -neg([13.0])["distance_km"]


def test_errors():
    with pytest.raises(SweepError, match="did you mean 'fuel_l_per_100km'"):
        CycleObjective(load(BASIC), "NEDC", "smooth:a=2", names=["i[1]"], metric="fuel")
    with pytest.raises(SweepError, match="did you mean 'm'"):
        CycleObjective(load(BASIC), "NEDC", "smooth:a=2", names=["mm"])
    obj = CycleObjective(load(BASIC), "NEDC", "smooth:a=2", names=["i[1]", "i[2]"])
    with pytest.raises(ValueError, match="expected 2 values"):
        obj([1.0])
