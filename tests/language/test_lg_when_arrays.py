"""Array equations in when-clauses (Modelica 8.3.5), scalarised as outside them: a discrete
state-space system against its difference equation run by hand, a when-statement's array
assignment, and reinit() of a vector of states against the closed form."""
from __future__ import annotations

import numpy as np
import pytest

from .helpers import RTOL, messages, model_path, relative_error, simulate

PATH = model_path("WhenArrays.mdl")
A = np.array([[0.5, 0.25], [-0.125, 0.75]])


def _held(ticks: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The value set at the last tick strictly before each t (at a tick: the value before it)."""
    k = np.searchsorted(ticks, t, side="left") - 1
    return np.where(k >= 0, values[np.maximum(k, 0)], np.nan)


def _recurrence(b: np.ndarray, n_ticks: int, with_y: bool):
    ticks = 0.1 * np.arange(n_ticks)
    x, xs, ys = np.ones(2), [], []
    for tk in ticks:
        u = np.sin(3 * tk)
        ys.append(x[0] - x[1] + 0.25 * u)
        x = A @ x + b * u
        xs.append(x)
    return ticks, np.array(xs), np.array(ys)


def test_discrete_state_space_against_its_difference_equation():
    res = simulate(PATH, "WhenArrays.DiscreteStateSpace", t_end=1.05, n=22)
    ticks, xs, ys = _recurrence(np.array([1.0, 0.5]), 11, True)
    t = res.t[1:]                       # after the first tick at t = 0
    for i in range(2):
        assert relative_error(res[f"x[{i + 1}]"][1:], _held(ticks, xs[:, i], t)) < 1e-12
    assert relative_error(res["y[1]"][1:], _held(ticks, ys, t)) < 1e-12


def test_array_assignment_in_a_when_statement():
    res = simulate(PATH, "WhenArrays.Statements", t_end=1.05, n=22)
    ticks, xs, _ = _recurrence(np.array([1.0, 0.5]), 11, False)
    for i in range(2):
        assert relative_error(res[f"x[{i + 1}]"][1:], _held(ticks, xs[:, i], res.t[1:])) < 1e-12


def test_reinit_of_a_vector_of_states():
    res = simulate(PATH, "WhenArrays.Bounce", t_end=1.0, n=101)
    t = res.t
    h0, v0, a = np.array([1.0, 2.0]), np.array([0.0, 1.0]), np.array([-1.0, -2.0])
    for i in range(2):
        v_half = v0[i] + a[i] * 0.5
        h_half = h0[i] + v0[i] * 0.5 + a[i] * 0.125
        after = t - 0.5
        v = np.where(t <= 0.5, v0[i] + a[i] * t, -0.5 * v_half + a[i] * after)
        h = np.where(t <= 0.5, h0[i] + v0[i] * t + a[i] * t**2 / 2,
                     h_half - 0.5 * v_half * after + a[i] * after**2 / 2)
        assert relative_error(res[f"h[{i + 1}]"], h) < RTOL
        assert relative_error(res[f"v[{i + 1}]"], v) < RTOL


@pytest.mark.parametrize("equation, expected", [
    ("x = {1, 2, 3}", "the two sides of this equation have the sizes [2] and [3]"),
    ("reinit(x, {1, 2, 3})", "the two sides of this reinit() have the sizes [2] and [3]"),
])
def test_array_equations_of_different_sizes_are_refused(tmp_path, equation, expected):
    path = tmp_path / "W.mdl"
    path.write_text("model W\n  discrete Real x[2](each start = 0, each fixed = true);\nequation\n"
                    f"  when time > 0.5 then\n    {equation};\n  end when;\nend W;\n")
    assert (5, 5, expected) in messages(str(path)), messages(str(path))
