"""Modelica compatibility: the library and the models load in rumoca (a Modelica compiler, the
``bench`` extra), and where rumoca simulates them forward (inputs bound in a wrapper model) its
trajectories agree with ours. Skipped when rumoca is not installed."""
from __future__ import annotations

import re
import shutil

import numpy as np
import pytest

from .helpers import LIBRARY, MODELS, forward, model

rumoca = pytest.importorskip("rumoca")

MODEL_NAMES = ["BasicPowertrain", "BasicPowertrainFlat", "FlexPowertrain", "FlexPowertrainFlat",
               "DieselEGRVGT", "DieselEGRVGTFlat", "BasicPowertrainBraked"]


@pytest.fixture(scope="module")
def mo_tree(tmp_path_factory):
    """The library and the models copied as .mo files (rumoca reads Modelica's file names)."""
    root = tmp_path_factory.mktemp("mo")
    for f in LIBRARY.rglob("*.mdl"):
        target = root / f.relative_to(LIBRARY.parent).with_suffix(".mo")
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(f, target)
    for name in MODEL_NAMES:
        shutil.copy(MODELS / f"{name}.mdl", root / f"{name}.mo")
    return root


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_models_load_in_rumoca(mo_tree, name):
    session = rumoca.Session(roots=[str(mo_tree)])
    compiled = session.load(str(mo_tree / f"{name}.mo"), model=name)
    assert len(compiled.states) >= 2


def _wrapped(mo_tree, name, values):
    """The model's source with its inputs bound to constants (rumoca has no input signals)."""
    src = (mo_tree / f"{name}.mo").read_text()
    src = src.replace(f"model {name}", f"model {name}Bound", 1).replace(f"end {name};", f"end {name}Bound;")
    src = re.sub(r"\s*annotation\(inverse\([^;]*\);", "", src)         # the one non-Modelica extension
    src = src.replace("equation\n", "equation\n" + "".join(f"  {k} = {v!r};\n" for k, v in values.items()), 1)
    for k in values:
        src = re.sub(rf"input (Real|Integer) {k}\(", rf"\1 {k}(", src)
    session = rumoca.Session(roots=[str(mo_tree)])
    return session.loads(src, model=f"{name}Bound", filename=str(mo_tree / f"{name}Bound.mo"))


@pytest.mark.parametrize("name, inputs, known", [
    ("FlexPowertrain", {"A_eff": 6e-5}, {"gear": 2}),
    ("DieselEGRVGT", {"u_egr": 1.2e-4, "A_vgt": 3.8e-5}, {}),
])
def test_forward_trajectories_agree_with_rumoca(mo_tree, name, inputs, known):
    compiled = _wrapped(mo_tree, name, {**inputs, **known})
    run = compiled.simulate(t=2.0, dt=0.01, config=rumoca.SimConfig(rtol=1e-10, atol=1e-10)).to_dict()
    t = np.asarray(run["time"])
    ours = forward(model(name))
    u = np.array([inputs[n] for n in ours.INPUTS])[:, None] * np.ones((1, t.size))
    res = ours.simulate(t, u, w=known, rtol=1e-10, atol=1e-10)
    for k, state in enumerate(ours.STATES):
        theirs = np.asarray(run["data"][state])
        scale = np.max(np.abs(res.x[k]))
        assert np.max(np.abs(theirs - res.x[k])) < 1e-5 * scale, state
