"""If-equations inside when-clauses (Modelica 8.3.4): each branch's equations are the clause's
under the branch's condition; against the hand-run sequence of events (closed form between
them), and the message of an if-equation whose branches assign different variables."""
from __future__ import annotations

import numpy as np
import pytest

from mdlsim.stdlib.common import SimulationError

from .helpers import SOLVER_TOL, forward, messages, model_path

PATH = model_path("WhenIf.mdl")


def test_assignments_reinit_and_terminate_under_the_branches():
    mod = forward(PATH, "WhenIf.Branches")
    t = np.concatenate([[0.0], 0.125 + 0.25 * np.arange(8)])     # between the sample instants 0.25, 0.5, ...
    with pytest.warns(RuntimeWarning, match=r"terminate\(\) at t = 1\.75 s \(WhenIf\.mdl:20\): done"):
        res = mod.simulate(t, np.zeros((0, len(t))), rtol=SOLVER_TOL, atol=SOLVER_TOL)
    # by hand: x' = 1; at 0.75, 1.0, 1.5 the second branch halves x; at 1.75 the else branch ends the run
    x = [0.125, 0.375, 0.625, 0.5, 0.4375, 0.6875, 0.53125]
    k = [0, 1, 2, 12, 22, 23, 33]
    level = [0, 1, 1, 2, 2, 1, 2]
    assert res.stats["terminated"]["time"] == pytest.approx(1.75, abs=1e-12)
    assert np.allclose(res["x"][1:8], x, rtol=0, atol=1e-9)
    assert np.array_equal(res["k"][1:8], k) and np.array_equal(res["level"][1:8], level)


def test_an_assert_is_checked_only_where_its_branch_is_taken():
    mod = forward(PATH, "WhenIf.AssertInBranch")
    t = np.linspace(0, 2, 9)
    # the first branch acts at 0.25 and 0.5 (x < 0.7, unchecked there), the else branch at 0.75
    # (x = 0.75, then halved) and at 1.0 (x = 0.625 < 0.7: the assert fails)
    with pytest.raises(SimulationError, match=r"assertion failed at t = 1 s \(WhenIf\.mdl:36\): x is small in the "
                                              r"second branch"):
        mod.simulate(t, np.zeros((0, len(t))), rtol=SOLVER_TOL, atol=SOLVER_TOL)


@pytest.mark.parametrize("else_branch, expected", [
    ("", "'x' is assigned in some branches of this if-equation in a when-clause only (not in the else branch, "
         "which is empty): each branch assigns the same variables (Modelica 8.3.4)"),
    ("    elseif time > 4 then\n      y = 2;\n", "'x' is assigned in some branches of this if-equation in a "
     "when-clause only (not in branch 2): each branch assigns the same variables (Modelica 8.3.4)"),
])
def test_branches_assigning_different_variables_are_refused(tmp_path, else_branch, expected):
    path = tmp_path / "U.mdl"
    path.write_text("model U\n  discrete Real x(start = 0, fixed = true);\n"
                    "  discrete Real y(start = 0, fixed = true);\n"
                    "equation\n  when sample(0, 1) then\n    if time >= 3 then\n      x = 1;\n      y = 1;\n"
                    f"{else_branch}    end if;\n  end when;\nend U;\n")
    assert (6, 5, expected) in messages(str(path)), messages(str(path))
