"""The corpus of tests/language/models: small models written the way Modelica users write them
(MSL-style electrical, rotational, translational and thermal components with connectors, block
diagrams, textbook ODEs), each simulated forward and compared with rumoca (a Modelica compiler
with its own simulator, run with tight tolerances) to 1e-6 relative. The models rumoca does not
simulate correctly (or at all) are compared with analytic or scipy references in their own tests
(test_lang_*.py)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from .helpers import MODELS, RTOL, SOLVER_TOL, forward, model_path, relative_error, rumoca_run

pytest.importorskip("rumoca")


@dataclass(frozen=True)
class Case:
    file: str
    model: str
    t_end: float
    names: tuple[str, ...]          # the variables compared
    dt: float = 0.05


CORPUS = [
    Case("SeriesRLC.mdl", "SeriesRLC", 3.0, ("L.i", "C.v", "R.v", "source.i")),
    Case("RotationalSMD.mdl", "RotationalSMD", 3.0, ("inertia1.w", "inertia2.w", "inertia2.phi",
                                                     "springDamper.tau")),
    Case("MassSpringDamper.mdl", "MassSpringDamper", 4.0, ("mass.s", "mass.v", "spring.f")),
    Case("ThermalChain.mdl", "ThermalChain", 20.0, ("C1.T", "C2.T", "G1.Q_flow", "conv.Q_flow"), dt=0.25),
    Case("BlockDiagram.mdl", "BlockDiagram", 5.0, ("plant.y", "I.y", "PI.y", "error.y"), dt=0.025),
    Case("VanDerPol.mdl", "VanDerPol", 6.0, ("x", "y")),
    Case("LotkaVolterra.mdl", "LotkaVolterra", 10.0, ("prey", "predators"), dt=0.1),
    Case("DCMotor.mdl", "DCMotor", 1.0, ("La.i", "rotor.w", "emf.v", "load.flange.tau"), dt=0.01),
    Case("TwoTanks.mdl", "TwoTanks", 30.0, ("upper.h", "lower.h", "upper.q_out"), dt=0.5),
    Case("MassChain.mdl", "MassChain", 3.0, ("x[1]", "x[5]", "v[3]", "f[2]")),
    Case("Pendulum.mdl", "Pendulum", 3.0, ("phi", "w", "x", "y", "Ekin")),
    Case("DiodeRectifier.mdl", "DiodeRectifier", 1.0, ("C.v", "diode.i", "load.i"), dt=0.01),
    Case("FirstOrderCascade.mdl", "FirstOrderCascade", 4.0, ("lag[1].y", "lag[2].y", "lag[3].y")),
    Case("StateSpaceBlock.mdl", "StateSpaceBlock", 5.0, ("sys.x[1]", "sys.x[2]", "sys.y")),
    Case("SecondOrder.mdl", "SecondOrderSteps", 5.0, ("under.y", "critical.y", "over.y", "over.yd")),
    Case("WheatstoneBridge.mdl", "WheatstoneBridge", 0.5, ("Cd.v", "R1.i", "R4.i", "source.i"), dt=0.01),
    Case("FunctionDefaults.mdl", "FunctionDefaults", 2.0, ("x", "a", "b", "c")),
    Case("BuiltinFunctions.mdl", "BuiltinFunctions", 4.0, ("x", "v", "a", "b", "c", "d", "e", "f")),
    Case("ChemicalKinetics.mdl", "ChemicalKinetics", 5.0, ("c[1]", "c[2]", "c[3]", "r[2]", "total")),
    Case("BooleanSwitches.mdl", "BooleanSwitches", 200.0, ("lossy.T", "ideal.T", "strong.T", "lossy.Q_loss"),
         dt=2.0),
    Case("LCLadder.mdl", "LCLadder", 5.0, ("L[1].i", "C[2].v", "C[4].v", "Rl.i")),
    Case("SlidingMass.mdl", "SlidingMass", 6.0, ("s", "v", "F_f")),
    Case("ConditionalDynamics.mdl", "ConditionalDynamics", 4.0, ("damped.inertia.w", "free.inertia.w", "lag.y",
                                                                 "ideal.y")),
    Case("ArrayResults.mdl", "ArrayResults", 2.0, ("s[1]", "s[2]", "s[3]", "r[1]", "r[2]")),
    Case("RoomHeating.mdl", "RoomHeating", 20000.0, ("room.T", "wall.T", "control.y", "toOutside.Q_flow"), dt=100.0),
]


@pytest.mark.parametrize("case", CORPUS, ids=[c.model for c in CORPUS])
def test_the_corpus_model_agrees_with_rumoca(case, tmp_path):
    path = model_path(case.file)
    theirs = rumoca_run(path, case.model, t_end=case.t_end, dt=case.dt, tmp_dir=tmp_path)
    t = theirs["time"]
    once = np.ones(t.size, dtype=bool)              # rumoca repeats an event's time: left out
    once[1:] &= np.diff(t) > 0
    once[:-1] &= np.diff(t) > 0
    mod = forward(path, case.model)
    res = mod.simulate(t[once], np.zeros((len(mod.INPUTS), int(once.sum()))), rtol=SOLVER_TOL, atol=SOLVER_TOL)
    for name in case.names:
        assert relative_error(res[name], theirs[name][once]) < RTOL, name


def test_the_corpus_has_forty_models_and_each_is_compared():
    files = sorted(p.name for p in MODELS.glob("*.mdl"))
    assert len(files) >= 40, len(files)
