"""Functions (Modelica chapter 12) inlined by the compiler: for- and while-loops, protected
locals, default inputs, and their annotations; each against an analytic value."""
from __future__ import annotations

import math

import numpy as np

from .helpers import RTOL, messages, model_path, relative_error, simulate


def test_functions_with_for_and_while_loops():
    res = simulate(model_path("FunctionLoops.mdl"), "UsesLoops", t_end=2.0)
    rate = sum((-1.0)**k / math.factorial(k) for k in range(21))
    assert relative_error(res["a"], np.exp(-rate*res.t)) < RTOL
    assert relative_error(res["b"], (res.t + 1)**3) < RTOL


def test_a_while_loop_on_a_variable_is_refused_with_its_reason(tmp_path):
    path = tmp_path / "W.mdl"
    path.write_text("""function halve
  input Real x;
  output Real y;
algorithm
  y := x;
  while y > 1 loop
    y := y/2;
  end while;
end halve;

model W
  Real a(start = 5, fixed = true);
equation
  der(a) = -halve(a);
end W;
""")
    assert messages(str(path), "W") == [
        (6, 3, "the condition of this while-loop depends on the model's variables: the function cannot be "
               "inlined (only loops whose condition is decided by numbers and counters)")]
