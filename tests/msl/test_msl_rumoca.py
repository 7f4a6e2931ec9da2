"""The small models of the added MSL classes (tests/msl/models) in rumoca, a Modelica compiler,
with mdlsim's Modelica subset (copied as .mo files) offered as its library: the trajectories agree
with ours to 1e-6 relative at the grid times both give. (VariableCircuit is left out: rumoca's
sampler stops on its periodic sources with an internal consistency error.)"""
from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from mdlsim.compiler.pipeline import load
from mdlsim.stdlib import MDL_ROOT

rumoca = pytest.importorskip("rumoca")

MODELS = Path(__file__).resolve().parent / "models"
RTOL = 1e-6
SOLVER_TOL = 1e-10
N_STEPS = 1000
#: model, end time, variables compared
CASES = [
    ("PIDControllers", 1.5, ["PID.y", "plant.y", "outputPID.y", "freePID.y", "PID.D.x"]),
    ("CelsiusParts", 4.0, ["hot.T", "cold.T", "thermometer.T", "fromKelvin.Celsius"]),
    ("Accelerations", 2.0, ["mass.s", "push.v", "rotor.w", "housing.w"]),
    ("MotionSources", 1.5, ["wheel.w", "arm.phi", "arm2.w", "carriage.s", "acc.a", "cart.s"]),
    ("RadiationCollector", 20.0, ["body.T", "a.T", "b.T", "collector.port_b.T"]),
]


@pytest.fixture(scope="module")
def library(tmp_path_factory):
    """The shipped Modelica subset as .mo files, for rumoca."""
    root = tmp_path_factory.mktemp("msl_mo")
    for f in (Path(MDL_ROOT) / "Modelica").rglob("*.mdl"):
        target = root / f.relative_to(MDL_ROOT).with_suffix(".mo")
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(f, target)
    return root


@pytest.mark.slow
@pytest.mark.parametrize("name, t_end, names", CASES, ids=[c[0] for c in CASES])
def test_added_msl_classes_agree_with_rumoca(library, tmp_path, name, t_end, names):
    shutil.copy(MODELS / f"{name}.mdl", tmp_path / f"{name}.mo")
    session = rumoca.Session(roots=[str(tmp_path), str(library)])
    compiled = session.load(str(tmp_path / f"{name}.mo"), model=name)
    run = compiled.simulate(t=t_end, dt=t_end/N_STEPS, config=rumoca.SimConfig(rtol=SOLVER_TOL, atol=SOLVER_TOL))
    theirs = run.to_dict()
    t_theirs = np.asarray(theirs["time"], dtype=float)
    grid = np.linspace(0.0, t_end, N_STEPS + 1)
    ours = load(str(MODELS / f"{name}.mdl"), "forward").simulate(grid, None, rtol=SOLVER_TOL, atol=SOLVER_TOL)
    common = np.isin(np.round(t_theirs, 9), np.round(grid, 9))     # not the event instants rumoca adds
    assert common.sum() > N_STEPS // 2
    for var in names:
        reference = np.asarray(theirs["data"][var], dtype=float)[common]
        mine = np.interp(t_theirs[common], grid, np.asarray(ours[var], dtype=float))
        assert np.max(np.abs(mine - reference)) <= RTOL*max(np.max(np.abs(reference)), 1e-12), var
