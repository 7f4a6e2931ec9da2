"""Dummy derivatives (Mattsson and Söderlind, 1993) on the pendulum after Pantelides.

Equations (as Pantelides leaves them): 0: x' = u, 1: y' = v, 2: u' = -λx, 3: v' = -λy - g,
4: x² + y² = L², 5: 2x x' + 2y y' = 0 (4 differentiated), 6: x'' = u' (0 differentiated),
7: y'' = v' (1 differentiated), 8: 2x'² + 2x x'' + 2y'² + 2y y'' = 0 (5 differentiated).
Which position is a state depends on where the pendulum is: at the bottom (x = 0) the constraint
does not determine x (∂/∂x' of equation 5 vanishes), so x and u stay states and y, v are
computed from the constraint; at the horizontal (y = 0) it is the other way round.
"""
from __future__ import annotations

import numpy as np
import pytest

from mdlsim.compiler.structural.dummy_derivatives import (NoRegularChoice, dummy_derivatives,
                                                          independent_columns)

PARENT = [-1, -1, -1, -1, -1, 4, 0, 1, 5]
DEPTH = [0, 0, 0, 0, 0, 1, 1, 1, 2]
HIGHEST = [6, 7, 8]
ORDER = {"x": 0, "y": 0, "u": 0, "v": 0, "x'": 1, "y'": 1, "u'": 1, "v'": 1, "x''": 2, "y''": 2}
LOWER = {"x''": "x'", "y''": "y'", "u'": "u", "v'": "v", "x'": "x", "y'": "y"}
#: derivatives with a derivative of their own after Pantelides (so not the highest)
HAS_DERIVATIVE = {"x'", "y'"}


class Pendulum:
    """The partial derivatives of the equations above at a point (x, y) of the circle, at rest."""

    def __init__(self, x: float, y: float, prefer: tuple[str, ...]):
        dx = dy = 0.0
        self.partials = {
            5: {"x'": 2 * x, "y'": 2 * y},
            6: {"x''": 1.0, "u'": -1.0},
            7: {"y''": 1.0, "v'": -1.0},
            8: {"x'": 4 * dx, "x''": 2 * x, "y'": 4 * dy, "y''": 2 * y},
        }
        self.prefer = prefer          # of equal order, the first is preferred as dummy

    def candidates(self, equations, among):
        found = {v for k in equations for v in self.partials[k] if ORDER[v] >= 1}
        found = found & among if among is not None else found - HAS_DERIVATIVE
        return sorted(found, key=lambda v: (-ORDER[v], self.prefer.index(v.rstrip("'"))))

    def jacobian(self, equations, variables):
        return np.array([[self.partials[k].get(v, 0.0) for v in variables] for k in equations])

    def lower(self, v):
        return LOWER[v]


def _states(dummies: set) -> set:
    return {"x", "y", "u", "v"} - {LOWER[d] for d in dummies if ORDER[d] == 1}


@pytest.mark.parametrize("prefer", [("x", "u", "y", "v"), ("y", "v", "x", "u")])
def test_at_the_bottom_x_and_u_are_the_states(prefer):
    dummies = dummy_derivatives(Pendulum(0.0, -1.0, prefer), HIGHEST, PARENT, DEPTH)
    assert dummies == {"x''", "y''", "v'", "y'"}
    assert _states(dummies) == {"x", "u"}


@pytest.mark.parametrize("prefer", [("x", "u", "y", "v"), ("y", "v", "x", "u")])
def test_at_the_horizontal_y_and_v_are_the_states(prefer):
    dummies = dummy_derivatives(Pendulum(1.0, 0.0, prefer), HIGHEST, PARENT, DEPTH)
    assert dummies == {"x''", "y''", "u'", "x'"}
    assert _states(dummies) == {"y", "v"}


def test_in_between_the_preferred_dummy_is_taken():
    s = np.sqrt(0.5)
    assert _states(dummy_derivatives(Pendulum(s, -s, ("x", "u", "y", "v")), HIGHEST, PARENT, DEPTH)) == {"y", "v"}
    assert _states(dummy_derivatives(Pendulum(s, -s, ("y", "v", "x", "u")), HIGHEST, PARENT, DEPTH)) == {"x", "u"}


def test_independent_columns_skip_a_dependent_one():
    m = np.array([[1.0, 2.0, 0.0], [0.0, 0.0, 1.0]])
    assert independent_columns(m) == [0, 2]          # column 1 is twice column 0


def test_no_regular_choice_is_refused():
    class Degenerate(Pendulum):
        def jacobian(self, equations, variables):
            return np.zeros((len(equations), len(variables)))

    with pytest.raises(NoRegularChoice) as err:
        dummy_derivatives(Degenerate(1.0, 0.0, ("x", "u", "y", "v")), HIGHEST, PARENT, DEPTH)
    assert err.value.equations == (6, 7, 8)
