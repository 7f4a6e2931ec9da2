"""A result answers for every variable of the model by any of its Modelica names: those alias
elimination removed (``a = b``, ``a = -b``, ``a = k*b``, ``a = parameter``) included, forward and
inverse, in a batch over parameters, and in the CSV columns; each compared with the analytic
solution of the circuit or drive."""
from __future__ import annotations

import csv

import numpy as np
import pytest

from mdlsim.compiler.pipeline import Options, generate, import_text

from .helpers import RTOL, SOLVER_TOL, model_path, relative_error, simulate

#: the RC circuit of SeveralClasses.mdl: R = 100, C = 1e-3, V = 10
R, C, V = 100.0, 1e-3, 10.0
#: the geared drive of GearedDrive.mdl
J_MOTOR, J_LOAD, RATIO, D = 0.1, 2.0, 4.0, 0.5
J_EQ = J_LOAD + RATIO**2 * J_MOTOR


def rc_reference(t, r=R):
    """Every variable of the RC circuit: the capacitor charging through the resistor."""
    v_c = V * (1 - np.exp(-t / (r * C)))
    i = V / r * np.exp(-t / (r * C))
    zero, source = np.zeros_like(t), np.full_like(t, V)
    return {"C.v": v_c, "R.v": V - v_c, "R.i": i, "C.i": i, "source.v": source, "source.i": -i,
            "R.p.v": source, "R.n.v": v_c, "C.p.v": v_c, "C.n.v": zero, "source.p.v": source,
            "source.n.v": zero, "ground.p.v": zero, "R.p.i": i, "R.n.i": -i, "C.p.i": i,
            "C.n.i": -i, "source.p.i": -i, "source.n.i": i, "ground.p.i": zero}


def test_every_variable_of_a_circuit_answers_by_each_of_its_names():
    res = simulate(model_path("SeveralClasses.mdl"), "RCCircuit", t_end=0.3)
    ref = rc_reference(res.t)
    assert set(res.variables) == set(ref)                  # every declared variable is listed
    assert res.states == ("C.v",) and "R.i" not in res.algebraic      # R.i was eliminated
    for name, values in ref.items():
        assert relative_error(res[name], values) < RTOL, name


def test_the_csv_has_a_column_for_every_variable(tmp_path):
    res = simulate(model_path("SeveralClasses.mdl"), "RCCircuit", t_end=0.3, n=31)
    path = res.to_csv(tmp_path / "rc.csv")
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    header, data = rows[0], np.array(rows[1:], dtype=float).T
    ref = rc_reference(data[0])
    assert header[:2] == ["t [s]", "C.v"] and sorted(header[1:]) == sorted(ref)
    for name, column in zip(header[1:], data[1:]):
        assert relative_error(column, ref[name]) < RTOL, name


def test_aliases_in_a_batch_over_parameters_have_each_run_s_coefficient():
    res = simulate(model_path("SeveralClasses.mdl"), "RCCircuit", t_end=0.3, p={"R.R": np.array([100.0, 50.0])})
    assert res.batched
    for k, r in enumerate((100.0, 50.0)):
        ref = rc_reference(res.t, r)
        for name in ("R.i", "source.i", "R.n.i", "ground.p.v", "source.p.v", "R.n.v"):
            assert relative_error(res[name][k], ref[name]) < RTOL, (name, r)
        one = res.select(k)
        assert relative_error(one["source.n.i"], ref["source.n.i"]) < RTOL
        assert relative_error(one["R.v"], ref["R.v"]) < RTOL


def drive_reference(t, w, dw, tau):
    """The drive's variables from the load speed w, its derivative dw and the motor torque tau."""
    damping = D * w
    return {"w": w, "load.w": w, "motor.w": RATIO * w, "tau": tau, "source.tau": tau,
            "source.flange.tau": -tau, "motor.flange_a.tau": tau,
            "motor.flange_b.tau": J_MOTOR * RATIO * dw - tau,
            "gear.flange_a.tau": tau - J_MOTOR * RATIO * dw, "load.flange_b.tau": -damping,
            "damper.tau": damping, "damper.flange_b.tau": damping, "damper.flange_a.tau": -damping,
            "damper.w_rel": w, "fixed.flange.phi": np.zeros_like(t), "damper.flange_a.phi": np.zeros_like(t)}


def test_a_drive_forward_answers_for_its_flange_torques():
    path = model_path("GearedDrive.mdl")
    text, _ = generate(path, "forward", Options(model="GearedDrive"))
    mod = import_text(text, "mdlsim_language_results_drive_fwd")
    t = np.linspace(0.0, 4.0, 81)
    tau = 1.5
    res = mod.simulate(t, np.full((1, t.size), tau), rtol=SOLVER_TOL, atol=SOLVER_TOL)
    w = RATIO * tau / D * (1 - np.exp(-D * t / J_EQ))
    dw = RATIO * tau / J_EQ * np.exp(-D * t / J_EQ)
    for name, values in drive_reference(t, w, dw, np.full_like(t, tau)).items():
        assert relative_error(res[name], values) < RTOL, name
    assert len(res.variables) == 30


def test_a_drive_inverse_answers_for_its_flange_torques():
    path = model_path("GearedDrive.mdl")
    text, _ = generate(path, "inverse", Options(model="GearedDrive"))
    mod = import_text(text, "mdlsim_language_results_drive_inv")
    t = np.linspace(0.0, 3.0, 61)
    w, dw = np.sin(t), np.cos(t)
    assert not np.any(mod.ZD_MATRIX)                  # eta = motor.phi, the integral of w: eta' = w
    res = mod.simulate(t, {"w": np.vstack([w, dw])})     # causally, by default (no non-causal solution is bounded)
    assert "BDF2" in res.stats["method"], res.stats["method"]
    tau = (J_EQ * dw + D * w) / RATIO
    for name, values in drive_reference(t, w, dw, tau).items():
        assert relative_error(res[name], values) < RTOL, name


def test_an_unknown_name_is_refused_with_the_names_there_are():
    res = simulate(model_path("SeveralClasses.mdl"), "RCCircuit", t_end=0.01, n=3)
    with pytest.raises(KeyError, match=r"no variable 'R\.j' in this result \(it has: .*R\.i"):
        res["R.j"]


def _unanswered(module) -> list[str]:
    """The declared variables a result of ``module`` would not answer for."""
    answered = set(module.STATES) | set(module.INPUTS) | set(module.KNOWN) | set(module.OUTPUTS) \
        | set(module.EXTRA_OUTPUTS) | set(module.ALGEBRAIC) | set(module._aliases(module.parameters()))
    return [n for n in module.VARIABLES if n not in answered]


@pytest.mark.parametrize("path, model", [("SeveralClasses.mdl", "RCCircuit"), ("GearedDrive.mdl", "GearedDrive"),
                                         ("HeatRod.mdl", None), ("StateSpace.mdl", None), ("Slices.mdl", None),
                                         ("ComponentArrays.mdl", "Ladder.RCLadder")])
def test_every_declared_variable_of_a_language_model_is_in_its_results(path, model):
    text, compiled = generate(model_path(path), "forward", Options(model=model))
    module = import_text(text, "mdlsim_language_results_" + path.replace(".", "_"))
    declared = [v.name for v in compiled.flat.variables if v.variability not in ("parameter", "constant")]
    assert list(module.VARIABLES) == declared and declared
    assert _unanswered(module) == []


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["forward", "inverse"])
def test_every_declared_variable_of_a_shipped_model_is_in_its_results(mode):
    from pathlib import Path

    from mdlsim.compiler.pipeline import load
    shipped = sorted((Path(__file__).resolve().parents[2] / "models").glob("*.mdl"))
    assert len(shipped) >= 8
    for path in shipped:
        assert _unanswered(load(path, mode)) == [], path.name
