"""A when-assigned variable with ``fixed = false`` whose clause acts at initial() and whose pre()
nothing reads is determined by that first firing (OpenModelica's TestTwoOut: ``Real out(fixed =
false)`` set by ``when {sample(0, 0.1), initial()}``); it was refused as "under-determined: 0
conditions for 1 state". Where pre() of it is read, its value before the first firing is needed,
and the refusal stays. Against the closed form."""
from __future__ import annotations

import numpy as np
import pytest

from mdlsim.compiler.pipeline import load
from mdlsim.dsl.diagnostics import MdlError
from tests.compiler.helpers import write

SET_AT_INITIAL = """
model SetAtInitial
  Real out(fixed = false);
equation
  when {sample(0, 0.1), initial()} then
    out = -6*time;
  end when;
end SetAtInitial;
"""

COUNTS_FROM_ITS_PRE = """
model CountsFromItsPre
  Real n(fixed = false);
equation
  when {sample(0, 0.1), initial()} then
    n = pre(n) + 1;
  end when;
end CountsFromItsPre;
"""


def test_a_guess_overwritten_at_initial_is_no_condition_missing(tmp_path):
    mod = load(write(tmp_path, "SetAtInitial", SET_AT_INITIAL))
    t = np.array([0.0, 0.05, 0.15, 0.25, 0.32])
    res = mod.simulate(t, None, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(res["out"], -6*np.floor(t/0.1 + 1e-9)*0.1, atol=1e-12)


def test_a_guess_whose_pre_is_read_stays_undetermined(tmp_path):
    with pytest.raises(MdlError, match=r"the initial system is under-determined: 0 conditions for 1 state"):
        load(write(tmp_path, "CountsFromItsPre", COUNTS_FROM_ITS_PRE))
