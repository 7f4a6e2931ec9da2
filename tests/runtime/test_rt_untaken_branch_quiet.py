"""An if-expression's branch that is not taken is evaluated too (the generated code computes both
sides of ``np.where``); a division by zero there is not the user's concern and must not print a
numpy RuntimeWarning, while the result is what the taken branch says."""
from __future__ import annotations

import warnings

import numpy as np

from mdlsim.compiler.pipeline import load

MODEL = """model Guarded
  Real x(start = 0, fixed = true);
  output Real y "2/x once x passes 0.5: the branch 2/x is evaluated at x = 0 too";
  output Real z;
equation
  der(x) = 1;
  y = 2/max(x, 0.5);
  z = if y > 3 then 1 else 0 "a condition on y: the event code evaluates y (and 2/x) at x = 0";
end Guarded;
"""


def test_a_division_by_zero_in_the_untaken_branch_is_quiet(tmp_path, monkeypatch):
    monkeypatch.setenv("MDLSIM_CACHE", str(tmp_path / "cache"))
    (tmp_path / "Guarded.mdl").write_text(MODEL, encoding="utf-8")
    module = load(tmp_path / "Guarded.mdl", "forward")
    t = np.linspace(0.0, 2.0, 21)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = module.simulate(t, None, rtol=1e-10, atol=1e-12)
    y = np.asarray(res["y"])
    np.testing.assert_allclose(y, 2.0 / np.maximum(t, 0.5), rtol=1e-8)     # x(t) = t
    np.testing.assert_array_equal(np.asarray(res["z"]), np.where(t < 2 / 3, 1.0, 0.0))
