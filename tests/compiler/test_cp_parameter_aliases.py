"""A parameter bound to another (``Inner g(k = gain)``: g.k is an alias of gain) is set by either
name, from Python and on the command line; a parameter computed from an expression is refused
naming its binding; sweeps say which name to use."""
from __future__ import annotations

import numpy as np
import pytest

from tests.compiler.helpers import module, write

MODEL = """
    model Inner
      parameter Real k = 1;
      input Real u;
      output Real y;
    equation
      y = k*u;
    end Inner;

    model Outer "x' = g.k u + h.k u - x with g.k = gain, h.k = 2 gain"
      parameter Real gain = 2;
      parameter Real twice = 2*gain;
      Inner g(k = gain);
      Inner h(k = twice);
      input Real u(start = 1);
      output Real x(start = 0, fixed = true);
    equation
      g.u = u;
      h.u = u;
      der(x) = g.y + h.y - x;
    end Outer;
"""


@pytest.fixture(scope="module")
def path(tmp_path_factory):
    return write(tmp_path_factory.mktemp("aliases"), "Outer", MODEL)


def _slope(mod, p) -> float:
    """x'(0) at x = 0, u = 1: g.k + h.k = 3 gain."""
    return float(mod.rhs(0.0, np.zeros(1), np.ones(1), p=p)[0])


def test_an_alias_sets_the_parameter_it_is_bound_to(path):
    mod = module(path, model="Outer")
    assert "g.k" not in mod.PARAMETERS and mod.PARAMETER_BINDINGS["g.k"] == "gain"
    assert _slope(mod, None) == pytest.approx(6.0)
    assert _slope(mod, {"g.k": 3.0}) == pytest.approx(9.0)           # gain = 3: 3 + 6
    assert _slope(mod, {"gain": 3.0}) == pytest.approx(9.0)


def test_a_computed_parameter_and_a_parameter_given_twice_are_refused(path):
    mod = module(path, model="Outer")
    with pytest.raises(KeyError, match=r"computed from its binding \(twice = 2\*gain\)"):
        mod.parameters({"h.k": 5.0})
    with pytest.raises(KeyError, match=r"'gain' is given twice: as 'gain' and as 'g.k'"):
        mod.parameters({"gain": 3.0, "g.k": 4.0})


def test_the_command_line_takes_an_alias_and_names_a_computed_parameter(path, cli):
    rc, out, err = cli("simulate", path, "--model", "Outer", "--mode", "forward", "--t-end", "1",
                       "--input", "u=1", "--set", "g.k=3", "--csv", "-")
    assert rc == 0, err
    rows = [line.split(",") for line in out.strip().splitlines()[1:]]
    t, x = float(rows[-1][0]), float(rows[-1][1])
    assert t == pytest.approx(1.0)
    assert x == pytest.approx(9.0 * (1 - np.exp(-1.0)), rel=1e-5)     # x = 9 (1 - e^-t)
    rc, out, err = cli("simulate", path, "--model", "Outer", "--mode", "forward", "--t-end", "1", "--input", "u=1",
                       "--set", "h.k=5")
    assert rc == 2 and "--set h.k: parameter" in err and "computed from its binding" in err, err


def test_a_sweep_names_the_parameter_an_alias_stands_for(path, cli):
    rc, out, err = cli("sweep", path, "--model", "Outer", "--mode", "forward", "--t-end", "1",
                       "--param", "g.k=1,2")
    assert rc == 2 and "g.k is bound in Outer (g.k = gain): use gain" in err, err
