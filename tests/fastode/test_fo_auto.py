"""method="auto" (the default --solver of mdlc): the compiled integrator wherever it can run the
problem, else LSODA saying why; a long numba compile is announced on stderr; MDLSIM_SOLVER sets
another default. Against the closed form of the decay x0 exp(-k t)."""
import time

import numpy as np
import pytest

from fo_helpers import mdl_model
from mdlsim.compiler.cli import build_parser
from mdlsim.stdlib.runtime import forward_compiled, jit

T = np.linspace(0.0, 3.0, 31)
EXACT = 2.0 * np.exp(-0.7 * T)                      # Decay.mdl: x0 = 2, k = 0.7


def test_auto_without_numba_is_lsoda_saying_why(monkeypatch):
    monkeypatch.setattr(forward_compiled, "numba_available", lambda: False)
    mod = mdl_model("Decay")
    res = mod.simulate(T, None, method="auto", rtol=1e-10, atol=1e-12)
    assert res.stats["method"] == ("LSODA (auto: the compiled path is not used: numba cannot be imported "
                                   "(pip install numba))")
    assert np.max(np.abs(res["x"] - EXACT)) < 1e-8


def test_auto_where_the_compiled_path_does_not_apply_is_lsoda_saying_why():
    mod = mdl_model("Decay")
    res = mod.simulate(T, lambda t, x, y: [], method="auto", rtol=1e-10, atol=1e-12)
    assert res.stats["method"].startswith("LSODA (auto: the compiled path is not used: the input is an arbitrary")
    assert np.max(np.abs(res["x"] - EXACT)) < 1e-8


@pytest.mark.slow
def test_auto_runs_the_compiled_integrator_where_it_applies():
    """(slow: numba's first compile of the kernel in a fresh clone)"""
    mod = mdl_model("Decay")
    res = mod.simulate(T, None, method="auto", rtol=1e-10, atol=1e-12)
    assert "numba" in res.stats["method"], res.stats["method"]
    assert np.max(np.abs(res["x"] - EXACT)) < 1e-8


def test_a_long_compile_is_announced_once_and_a_short_one_is_not(capsys):
    with jit.announced("the thing", after=0.05):
        time.sleep(0.3)
    with jit.announced("the quick thing", after=5.0):
        pass
    err = capsys.readouterr().err
    assert err == ("mdlsim: numba is compiling the thing (a first run: a minute or so, once; later runs load it "
                   "from numba's cache)\n")


@pytest.mark.parametrize("command", ["simulate", "sweep"])
def test_the_default_solver_is_auto_unless_mdlsim_solver_says(monkeypatch, command):
    extra = ["--param", "k=1"] if command == "sweep" else []
    monkeypatch.delenv("MDLSIM_SOLVER", raising=False)
    assert build_parser(command).parse_args([command, "M.mdl", *extra]).solver == "auto"
    monkeypatch.setenv("MDLSIM_SOLVER", "BDF")
    assert build_parser(command).parse_args([command, "M.mdl", *extra]).solver == "BDF"


def test_a_python_run_that_names_no_method_takes_mdlsim_solver_else_auto(monkeypatch):
    """The generated module's simulate() and simulate_forward() default to the command line's
    default: $MDLSIM_SOLVER (any case), else auto (here without numba: LSODA saying why)."""
    mod = mdl_model("Decay")
    monkeypatch.setenv("MDLSIM_SOLVER", "bdf")
    res = mod.simulate(T, None, rtol=1e-10, atol=1e-12)
    assert res.stats["method"] == "BDF"
    assert np.max(np.abs(res["x"] - EXACT)) < 1e-8
    monkeypatch.delenv("MDLSIM_SOLVER")
    monkeypatch.setattr(forward_compiled, "numba_available", lambda: False)
    res = mod.simulate(T, None, rtol=1e-10, atol=1e-12)
    assert res.stats["method"].startswith("LSODA (auto: the compiled path is not used: numba cannot be imported")
    assert np.max(np.abs(res["x"] - EXACT)) < 1e-8
