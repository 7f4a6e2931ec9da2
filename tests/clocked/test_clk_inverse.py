"""Clocked partitions in an inverse compile: one that reads only the prescribed output is
evaluated along the prescribed trajectory (its variable a known input of the inverse); one that
reads what the inverse solves for is refused at its equation."""
from __future__ import annotations

import numpy as np
import pytest

from mdlsim.compiler.pipeline import load
from mdlsim.dsl.diagnostics import MdlError

M, C, A, T = 1000.0, 50.0, 0.5, 0.5
CART = """model ClockedCart "a cart whose force is scaled by a sampled, filtered copy of its speed"
  parameter Real m = 1000, c = 50, a = 0.5;
  input Real F;
  output Real v(start = 0, fixed = true);
  Real vs(start = 0);
equation
  m*der(v) = F*(1 + hold(vs)/100) - c*v;
  vs = previous(vs) + a*(sample(READ, Clock(0.5)) - previous(vs));
end ClockedCart;
"""


def _write(tmp_path, read: str) -> str:
    path = tmp_path / "ClockedCart.mdl"
    path.write_text(CART.replace("READ", read), encoding="utf-8")
    return str(path)


def test_a_partition_on_the_prescribed_output_is_evaluated_along_it(tmp_path):
    mod = load(_write(tmp_path, "v"), "inverse")
    assert mod.KNOWN == ("vs",)
    t = np.linspace(0.0, 10.0, 201)                 # every tick (0.5 s) a grid point
    v, dv = 12 * np.sin(np.pi * t / 10), 1.2 * np.pi * np.cos(np.pi * t / 10)
    res = mod.simulate(t, {"v": np.vstack([v, dv])})
    ticks, vs, values = np.arange(0.0, 10.0 + 1e-9, T), 0.0, []
    for tk in ticks:                                 # the filter's recursion on v at the ticks
        vs = vs + A * (12 * np.sin(np.pi * tk / 10) - vs)
        values.append(vs)
    between = np.abs(t / T - np.round(t / T)) > 1e-6  # grid points strictly between ticks
    held = np.asarray(values)[np.floor(t / T + 1e-9).astype(int)]
    assert np.max(np.abs(res.w["vs"][between] - held[between])) < 1e-12 * 12
    force = (M * dv + C * v) / (1 + held / 100)
    assert np.max(np.abs(res.u[0][between] - force[between])) < 1e-9 * np.max(np.abs(force))


def test_a_partition_on_the_solved_input_is_refused_at_its_equation(tmp_path):
    with pytest.raises(MdlError) as err:
        load(_write(tmp_path, "F"), "inverse")
    text = str(err.value)
    assert "ClockedCart.mdl:8" in text, text
    assert "the clocked partition at ClockedCart.mdl:8 cannot be part of an inverse run: it depends on 'F'" in text
