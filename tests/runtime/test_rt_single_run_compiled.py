"""A single drive-cycle run of an algebraic inverse model takes its compiled loop (issue 20):
``run_cycle`` and ``mdlc simulate`` ask for it where the call names no method; where numba cannot
be imported the run takes the NumPy passes and its stats say why. Both give the road-load force
of a user's vehicle model, m v' + c_r m g + rho c_d A v^2 / 2 on the smoothed cycle, and agree
with each other to 1e-12 relative (the tolerance of the compiled loop's tests on NEDC)."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from mdlsim.compiler.pipeline import load
from mdlsim.stdlib.runtime import inverse_compiled
from mdlsim.stdlib.simulation import _driver, as_cycle, reference, run_cycle

MDL = Path(__file__).parent / "mdl"
M, C_R, C_D, A, RHO, G = 1500.0, 0.012, 0.32, 2.2, 1.2, 9.81
DRIVER = "smooth:a=2"
#: the compiled loop against the NumPy passes (the same expressions, point by point)
SAME = 1e-12


def _road_load_force(t):
    """F of RoadLoad.mdl by hand, on the smoothed NEDC of the run's grid ``t``."""
    Y = reference(_inverse(), as_cycle("NEDC"), t, _driver(DRIVER, "inverse"))["speed"]
    return M * Y[1] + C_R * M * G + 0.5 * RHO * C_D * A * Y[0] ** 2


def _inverse():
    return load(str(MDL / "RoadLoad.mdl"), "inverse")


def _relative(got, want):
    return float(np.max(np.abs(got - want)) / np.max(np.abs(want)))


def test_a_cycle_run_takes_the_compiled_loop_and_gives_the_road_load_force():
    pytest.importorskip("numba")
    inv = _inverse()
    run = run_cycle(inv, "NEDC", DRIVER, dt=1.0)
    assert run.result.stats["method"] == "algebraic (no zero dynamics): one compiled loop (numba)"
    force = _road_load_force(run.result.t)
    assert _relative(run.result["F"], force) < SAME
    numpy = run_cycle(inv, "NEDC", DRIVER, dt=1.0, method="numpy")
    assert numpy.result.stats["method"] == "algebraic (no zero dynamics): one vectorised pass"
    assert _relative(run.result["F"], numpy.result["F"]) < SAME
    for name in ("distance_m", "tracking_rms", "tracking_max", "outside_band"):
        assert getattr(run.summary, name) == pytest.approx(getattr(numpy.summary, name), rel=SAME, abs=0.0)
    assert [(s.t_start, s.t_end, s.kind) for s in run.summary.stretches] == \
        [(s.t_start, s.t_end, s.kind) for s in numpy.summary.stretches]


def test_without_numba_the_run_takes_the_numpy_passes_and_says_why(monkeypatch):
    inv = _inverse()
    saved = inverse_compiled._INVERSE.pop(inv, None)        # (compiled by another test: forgotten here)
    monkeypatch.setitem(sys.modules, "numba", None)          # import numba: ImportError
    try:
        run = run_cycle(inv, "NEDC", DRIVER, dt=1.0)
    finally:
        inverse_compiled._INVERSE.pop(inv, None)
        if saved is not None:
            inverse_compiled._INVERSE[inv] = saved
    assert run.result.stats["method"] == ("algebraic (no zero dynamics): one vectorised pass (not compiled: "
                                          "numba cannot be imported (pip install numba))")
    assert _relative(run.result["F"], _road_load_force(run.result.t)) < SAME


def test_models_with_zero_dynamics_keep_their_default_solver():
    """The flexible powertrain's inverse (stable zero dynamics): BDF2 on the NumPy passes, the
    class checked along the run, as before; a call naming its method keeps it."""
    flex = load(str(Path(__file__).parents[2] / "models" / "FlexPowertrain.mdl"), "inverse")
    assert inverse_compiled.single_run_options(flex, {}) == {}
    inv = _inverse()
    assert inverse_compiled.single_run_options(inv, {}) == {"method": "compiled"}
    assert inverse_compiled.single_run_options(inv, {"method": "numpy"}) == {"method": "numpy"}


def test_the_command_line_inverse_run_on_given_outputs_takes_the_compiled_loop(tmp_path, capsys):
    """``mdlc simulate --mode inverse --Y speeds.csv``: v = 10 + 2 sin(t/5) with its derivative,
    F by hand; the printed solver line names the compiled loop."""
    pytest.importorskip("numba")
    from mdlsim.compiler.cli import main
    t = np.linspace(0.0, 30.0, 301)
    v, dv = 10.0 + 2.0 * np.sin(t / 5.0), 0.4 * np.cos(t / 5.0)
    rows = "\n".join(f"{a:.17g},{b:.17g},{c:.17g}" for a, b, c in zip(t, v, dv))
    (tmp_path / "speeds.csv").write_text("t,speed,der(speed)\n" + rows + "\n")
    out = tmp_path / "out.csv"
    rc = main(["simulate", str(MDL / "RoadLoad.mdl"), "--mode", "inverse", "--Y", str(tmp_path / "speeds.csv"),
               "--csv", str(out)])
    assert rc == 0
    assert "method algebraic (no zero dynamics): one compiled loop (numba)" in capsys.readouterr().out
    header = out.read_text().splitlines()[0].split(",")
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    force = M * dv + C_R * M * G + 0.5 * RHO * C_D * A * v ** 2
    assert _relative(data[:, header.index("F [N]")], force) < 1e-9


def test_a_parameter_the_model_divides_by_is_an_error_on_the_compiled_loop_too():
    """m = 0: the NumPy passes raise where they divide by it (1/m); the compiled loop gives inf
    there (numba's arithmetic), and the run takes the NumPy passes, which name the parameter: no
    silent u = 0."""
    from mdlsim.stdlib.runtime import SimulationError
    pytest.importorskip("numba")
    with pytest.raises(SimulationError, match=r"a division by zero\) with the parameters given \(m = 0\)"):
        run_cycle(_inverse(), "NEDC", DRIVER, dt=1.0, p={"m": 0.0})
