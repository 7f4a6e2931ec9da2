"""The compiled integrator against the scipy path on the shipped powertrains over NEDC.

Given inputs: the throttle of the inverse run (smooth:a=5), clipped to the input limits, and the
cycle's gear schedule. Closed loop: the PID driver (kp=8e-5, ki=1e-6) from rest. The reference
is the scipy path (LSODA) at a tight tolerance; at rtol 1e-6 both paths differ from it by the
same order, far below 1e-3 of each variable's range.
"""
import numpy as np
import pytest

pytest.importorskip("numba")

from fo_helpers import pid_setup, powertrain, rel_diff, throttle_trace  # noqa: E402

#: the numba kernels' first compile takes minutes in a fresh clone (README: the slow tests)
pytestmark = pytest.mark.slow

BASIC, FLEX = "BasicPowertrainFlat", "FlexPowertrainFlat"


def _compare(fw, t, u, w, x0, ref_rtol, tight, loose):
    ref = fw.simulate(t, u, x0=x0, w=w, rtol=ref_rtol)                   # scipy LSODA
    assert not ref.stats.get("method", "").startswith("compiled")
    scipy_loose = fw.simulate(t, u, x0=x0, w=w, rtol=1e-6)
    out = {}
    for method in ("compiled", "compiled:rodas4"):
        fine = fw.simulate(t, u, x0=x0, w=w, rtol=ref_rtol, method=method)
        coarse = fw.simulate(t, u, x0=x0, w=w, rtol=1e-6, method=method)
        assert fine.stats["method"].startswith("compiled") and coarse.stats["method"].startswith("compiled")
        out[method] = (rel_diff(fine.x, ref.x), rel_diff(coarse.x, ref.x))
        assert np.all(out[method][0] < tight), (method, "tight", out[method][0])
        assert np.all(out[method][1] < loose), (method, "rtol 1e-6", out[method][1])
        # inputs, outputs, events and algebraic variables as the scipy path has them
        assert coarse.u.shape == ref.u.shape and coarse.y.shape == ref.y.shape
        assert np.all(rel_diff(fine.u, ref.u) < 10 * tight)
        assert np.all(rel_diff(fine.y, ref.y) < 10 * tight)
        assert set(coarse.algebraic) == set(ref.algebraic)
        assert fine.stats["events"] == ref.stats["events"]
    # the scipy path at the same loose tolerance is off from the reference by the same order
    assert np.all(rel_diff(scipy_loose.x, ref.x) < loose)
    return out


def test_basic_powertrain_given_throttle():
    fw = powertrain(BASIC)
    t, u, w, x0 = throttle_trace(BASIC, 200.0)
    out = _compare(fw, t, u, w, x0, ref_rtol=1e-9, tight=1e-6, loose=1e-4)
    assert out["compiled"][1].max() < 1e-4


def test_basic_powertrain_pid_driver():
    fw = powertrain(BASIC)
    t, drv, w, x0 = pid_setup(BASIC, 200.0)
    _compare(fw, t, drv, w, x0, ref_rtol=1e-9, tight=1e-6, loose=2e-4)


def test_flexible_powertrain_given_throttle():
    fw = powertrain(FLEX)
    t, u, w, x0 = throttle_trace(FLEX, 100.0)
    _compare(fw, t, u, w, x0, ref_rtol=1e-8, tight=1e-5, loose=1e-3)


def test_flexible_powertrain_pid_driver():
    fw = powertrain(FLEX)
    t, drv, w, x0 = pid_setup(FLEX, 60.0)
    _compare(fw, t, drv, w, x0, ref_rtol=1e-8, tight=1e-5, loose=1e-3)


def test_pid_control_and_driver_state_match_the_driver_law():
    # the control on the grid is BoundPID.control of the integrated states, as the scipy path
    fw = powertrain(BASIC)
    t, drv, w, x0 = pid_setup(BASIC, 100.0)
    res = fw.simulate(t, drv, x0=x0, w=w, rtol=1e-8, method="compiled")
    ref = fw.simulate(t, drv, x0=x0, w=w, rtol=1e-8)
    lo, hi = fw.INPUT_LIMITS["A_eff"]
    assert np.all(res.u >= lo) and np.all(res.u <= hi)
    assert np.max(np.abs(res.u - ref.u)) < 1e-5 * hi
    assert np.max(np.abs(res.y[0] - res.x[0])) == 0.0


def test_batch_parameters_run_one_compiled_run_each():
    fw = powertrain(BASIC)
    t, u, w, x0 = throttle_trace(BASIC, 60.0)
    batch = fw.simulate(t, u, x0=x0, w=w, p={"m": np.array([1500.0, 1900.0])}, rtol=1e-7, method="compiled")
    assert batch.x.shape == (2, 2, t.size)
    for k, m in enumerate((1500.0, 1900.0)):
        one = fw.simulate(t, u, x0=x0, w=w, p={"m": m}, rtol=1e-7, method="compiled")
        assert np.array_equal(batch.x[:, k], one.x)
