"""pre(v) in a when-clause of a variable the continuous equations compute: its left limit at the
event, from the states before it (OpenModelica's testsuite model PreAndAliasedVar: pre() of an
alias of a computed variable and of a constant). Against the closed form; pre() of a variable
that changes at the events of a relation is refused by name (its left limit is not kept)."""
from __future__ import annotations

import numpy as np
import pytest

from mdlsim.compiler.pipeline import load
from mdlsim.dsl.diagnostics import MdlError
from tests.compiler.helpers import write


def test_pre_of_computed_variables_and_aliases(tmp_path):
    """c = a + pre(b) = t - t = 0 and e = a + pre(d) = t + 4 at each sample; s' = 1 - s with pre(w)
    of w = 2 s: at 0.1 k, f = 2 (1 - exp(-0.1 k))."""
    path = write(tmp_path, "PreAliased", """
        class PreAliased
          Real a = time;
          Real b = -a;
          Real c;
          Real d = 4;
          Real e;
          Real s(start = 0, fixed = true);
          Real w = 2*s;
          discrete Real f;
        equation
          der(s) = 1 - s;
          when sample(0.1, 0.1) then
            c = a + pre(b);
            e = a + pre(d);
            f = pre(w);
          end when;
        end PreAliased;
    """)
    t = np.array([0.0, 0.15, 0.55, 0.95])
    res = load(path, "forward").simulate(t, None, rtol=1e-11, atol=1e-12)
    assert np.max(np.abs(res["c"])) < 1e-12
    assert np.max(np.abs(res["e"][1:] - (np.floor(t[1:] * 10 + 1e-9) / 10 + 4))) < 1e-12
    last = np.floor(t * 10 + 1e-9) / 10
    assert np.max(np.abs(res["f"] - 2 * (1 - np.exp(-last)))) < 1e-9


def test_pre_of_a_variable_with_a_relation_is_refused(tmp_path):
    path = write(tmp_path, "PreRelation", """
        model PreRelation
          Real s(start = 0, fixed = true);
          Real r = if s > 0.5 then 1 else 0;
          discrete Real f;
        equation
          der(s) = 1;
          when s > 0.5 then
            f = pre(r);
          end when;
        end PreRelation;
    """)
    with pytest.raises(MdlError, match=r"PreRelation\.mdl:8:\d+: error: pre\(r\): 'r' changes at the events of the "
                                       r"relation 's > 0.5'.*declare 'r' discrete"):
        load(path, "forward")
