"""A Boolean equal to a Boolean that a condition defines (``b = a`` with ``a = time > 0.5``, as
connect() of two Boolean ports writes it: DrModelica's watchdog) is defined by that condition too.
The compile stopped with "internal error: TypeError: Relational cannot be used in Mul". Against
the closed forms."""
from __future__ import annotations

import numpy as np

from mdlsim.compiler.pipeline import load
from tests.compiler.helpers import write

ALIAS = """
model BoolAlias
  Boolean a;
  Boolean b;
  Real y;
  Real x(start = 0, fixed = true);
equation
  a = time > 0.5;
  b = a;
  y = if b then 1 else 0;
  der(x) = y;
end BoolAlias;
"""

PORTS = """
connector EventPort
  Boolean signal;
end EventPort;
model EventGenerator
  parameter Real eventTime = 1;
  EventPort out;
equation
  out.signal = time > eventTime;
end EventGenerator;
model Integrator
  EventPort on;
  Real x(start = 0, fixed = true);
equation
  der(x) = if on.signal then 2 else 0;
end Integrator;
model System
  EventGenerator gen(eventTime = 0.25);
  Integrator integrator;
equation
  connect(gen.out, integrator.on);
end System;
"""


def test_a_boolean_alias_of_a_condition_switches_with_it(tmp_path):
    mod = load(write(tmp_path, "BoolAlias", ALIAS))
    t = np.linspace(0.0, 1.0, 11)
    res = mod.simulate(t, None, rtol=1e-10, atol=1e-12)
    on = t > 0.5 + 1e-9
    np.testing.assert_array_equal(res["b"], on.astype(float))
    np.testing.assert_array_equal(res["y"], on.astype(float))
    np.testing.assert_allclose(res["x"], np.maximum(t - 0.5, 0.0), atol=1e-9)


def test_connected_boolean_ports_carry_the_condition(tmp_path):
    mod = load(write(tmp_path, "System", PORTS))          # System: the model no other class uses
    t = np.linspace(0.0, 1.0, 11)
    res = mod.simulate(t, None, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(res["integrator.x"], 2*np.maximum(t - 0.25, 0.0), atol=1e-9)
    np.testing.assert_array_equal(res["integrator.on.signal"], (t > 0.25).astype(float))
