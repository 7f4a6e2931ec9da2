"""Hybrid models, inverse (issue 15 part D): a when-clause whose conditions depend only on known
signals (here the prescribed speed) is evaluated along the prescribed trajectory, its variable a
known piecewise-constant input of the inverse; every other hybrid construct in an inverse compile
is refused with a message naming the clause and its place."""
from __future__ import annotations

import numpy as np
import pytest

from mdlsim.compiler.pipeline import load
from mdlsim.dsl.diagnostics import MdlError
from tests.compiler.helpers import write

CART = """
    model Cart "A cart with two gears chosen by its speed"
      parameter Real m = 1000, c = 50;
      input Real F "driving force";
      output Real v(start = 0, fixed = true) "speed";
      Integer gear(start = 1);
      Real r "gear ratio";
    equation
      m*der(v) = F*r - c*v;
      r = if gear == 1 then 2 else 1;
      when v > 10 then
        gear = 2;
      elsewhen v < 5 then
        gear = 1;
      end when;
    end Cart;
"""


def test_gear_from_the_prescribed_speed_and_the_force_that_follows(tmp_path):
    """v = 12 sin(pi t / 10): second gear from the first grid point where v > 10 until the first
    where v < 5 (hysteresis), and F = (m v' + c v) / r(gear) exactly (relative degree 1)."""
    mod = load(write(tmp_path, "Cart", CART), "inverse")
    assert mod.KNOWN == ("gear",) and mod.STATES == ("v",)
    t = np.linspace(0.0, 10.0, 101)
    v, dv = 12 * np.sin(np.pi * t / 10), 1.2 * np.pi * np.cos(np.pi * t / 10)
    res = mod.simulate(t, {"v": np.vstack([v, dv])})
    gear, expected = res.w["gear"], []
    for speed in v:                                 # the hysteresis, by hand
        last = expected[-1] if expected else 1
        expected.append(2 if speed > 10 else 1 if speed < 5 else last)
    assert list(gear) == expected and 1 in gear and 2 in gear
    ratio = np.where(np.array(expected) == 1, 2.0, 1.0)
    assert np.max(np.abs(res.u[0] - (1000 * dv + 50 * v) / ratio)) < 1e-9 * 4000


def test_the_same_cart_forward_shifts_at_the_located_speeds(tmp_path):
    """Forward with F = 2000: v -> 40/... the gear changes exactly where v crosses 10."""
    mod = load(write(tmp_path, "Cart", CART))
    t = np.linspace(0.0, 20.0, 201)
    res = mod.simulate(t, np.full((1, t.size), 2000.0), rtol=1e-10, atol=1e-10)
    (t_shift, branch), = res.stats["when_fired"]
    # first gear: v' = (4000 - 50 v)/1000, v = 80 (1 - exp(-t/20)); v = 10 at t = -20 ln(7/8)
    assert branch == 0 and t_shift == pytest.approx(-20 * np.log(7 / 8), rel=1e-8)


@pytest.mark.parametrize("clause, words", [
    ("when F > 100 then\n        gear = 2;\n      end when;", "depends on 'F'"),
    ("when v > 10 then\n        reinit(v, 0);\n      end when;", "reinit() sets a state"),
])
def test_other_hybrid_constructs_are_refused_in_an_inverse_compile(tmp_path, clause, words):
    source = CART.replace("""when v > 10 then
        gear = 2;
      elsewhen v < 5 then
        gear = 1;
      end when;""", clause)
    if "gear = 2" not in clause:
        source = source.replace("Integer gear(start = 1);", "parameter Integer gear = 1;")
    path = write(tmp_path, "CartBad", source.replace("model Cart ", "model CartBad ").replace("end Cart;",
                                                                                          "end CartBad;"))
    with pytest.raises(MdlError) as err:
        load(path, "inverse")
    text = str(err.value)
    assert "CartBad.mdl:10" in text and "cannot be part of an inverse run" in text and words in text, text
