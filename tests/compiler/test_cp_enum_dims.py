"""An enumeration type as an array dimension (``Real C[Species]``, Modelica 10.1; Modelica by
Example's Reactions_Enum): the array has one element per literal, indexed by the literals
(``C[Species.B]``, or constants of the type) or by 1..n. A chain A -> B -> X of first-order
reactions against its closed form."""
from __future__ import annotations

import numpy as np
import pytest

from mdlsim.compiler.pipeline import load
from mdlsim.dsl.diagnostics import MdlError
from tests.compiler.helpers import write

CHAIN = """
    model EnumChain
      type Species = enumeration(A, B, X);
      constant Species A = Species.A;
      parameter Real k1 = 2, k2 = 1;
      Real C[Species](start = {1, 0, 0}, each fixed = true);
    equation
      der(C[A]) = -k1*C[A];
      der(C[Species.B]) = k1*C[A] - k2*C[Species.B];
      der(C[3]) = k2*C[2];
    end EnumChain;
"""


def test_enumeration_dimension_against_the_closed_form(tmp_path):
    mod = load(write(tmp_path, "EnumChain", CHAIN), "forward")
    t = np.linspace(0.0, 2.0, 21)
    res = mod.simulate(t, None, rtol=1e-10, atol=1e-12)
    a = np.exp(-2 * t)
    b = 2 * (np.exp(-t) - np.exp(-2 * t))             # k1/(k1-k2) (e^-k2 t - e^-k1 t)
    assert np.max(np.abs(res["C[1]"] - a)) < 1e-8
    assert np.max(np.abs(res["C[2]"] - b)) < 1e-8
    assert np.max(np.abs(res["C[3]"] - (1 - a - b))) < 1e-8


def test_an_unknown_dimension_name_is_refused(tmp_path):
    path = write(tmp_path, "EnumBad", CHAIN.replace("Real C[Species]", "Real C[Specie]"))
    with pytest.raises(MdlError, match=r"EnumBad.mdl:\d+:\d+: error: .*'Specie'"):
        load(path, "forward")
