"""floor, ceil, integer, div, mod and rem of continuously changing variables (Modelica 3.7.1):
the value held between events, an event where it jumps; against OpenModelica's published values
for its IntegerZeroCrossings test, NumPy's functions of the same signal off the event instants,
and closed forms."""
from __future__ import annotations

import numpy as np

from .helpers import RTOL, model_path, relative_error, simulate

PATH = model_path("IntegerEvents.mdl")


def test_a_counter_on_integer_of_time_matches_openmodelica():
    res = simulate(PATH, "IntegerEvents.Counter", t_end=1.0, n=1001)
    t, count = res.t, np.asarray(res["count"])
    # the testsuite's expected values (OpenModelica testsuite, events/IntegerZeroCrossings)
    for when, value in [(.09, 0), (.11, 1), (.19, 1), (.21, 2), (.59, 5), (.61, 6), (.89, 8), (.91, 9)]:
        assert count[np.argmin(np.abs(t - when))] == value
    off = np.abs(t / 0.1 - np.round(t / 0.1)) > 1e-6
    assert np.array_equal(count[off], np.floor(t[off] / 0.1))
    # time events, scheduled at k * 0.1 exactly (a root search would locate them to its tolerance)
    fired = sorted({when for when, _ in res.stats["when_fired"] if 0 < when < 0.95})
    assert fired == [k * 0.1 for k in range(1, 10)]


def test_each_function_of_a_signal_of_time_off_its_events():
    res = simulate(PATH, "IntegerEvents.OfTime", t_end=3.0, n=3001)
    t = res.t
    a = 3 * np.sin(2 * t)
    off = np.abs(a - np.round(a)) > 1e-6
    off &= np.abs(a / 1.5 - np.round(a / 1.5)) > 1e-6
    expected = {"f": np.floor(a), "c": np.ceil(a), "i": np.floor(a), "d": np.trunc(a / 1.5),
                "m": a - np.floor(a / 1.5) * 1.5, "r": a - np.trunc(a / 1.5) * 1.5}
    for name, ref in expected.items():
        assert np.max(np.abs(np.asarray(res[name])[off] - ref[off])) < 1e-9, name
    periods = np.floor(t / 0.3 + 1e-12)
    z = periods * 0.3**2 / 2 + (t - 0.3 * periods) ** 2 / 2     # the integral of the sawtooth
    assert relative_error(res["z"], z) < RTOL


def test_floor_of_a_state_in_its_own_derivative():
    res = simulate(PATH, "IntegerEvents.OfState", t_end=2.0, n=201)
    t = res.t
    # x' = k + 1 on [k, k+1): x reaches k at t_k = sum_{j<k} 1/(j+1)
    crossings = np.cumsum([0.0] + [1.0 / (j + 1) for j in range(5)])
    k = np.searchsorted(crossings, t, side="right") - 1
    x = k + (k + 1) * (t - crossings[k])
    assert relative_error(res["x"], x) < RTOL


def test_arguments_linear_in_time_jump_at_their_crossings():
    """floor(time/T), a decreasing floor(2 - time/0.3), integer((time - 0.5)/0.2), ceil and div:
    equal to NumPy's off the crossings, and every event at a crossing (to 1e-12): the time events
    of the linear arguments, and the state events of the crossings before their first tick."""
    res = simulate(PATH, "IntegerEvents.TimeEvents", t_end=1.5, n=301)
    t = res.t
    crossings = np.unique(np.round(np.concatenate([
        0.2 * np.arange(8), 0.3 * np.arange(6), 0.5 + 0.2 * np.arange(-2, 6), 1 + 0.25 * np.arange(-4, 3)]), 12))
    crossings = crossings[(crossings >= 0) & (crossings <= 1.5)]
    off = np.min(np.abs(t[:, None] - crossings[None, :]), axis=1) > 1e-9
    expected = {"up": np.floor(t / 0.2), "down": np.floor(2 - t / 0.3), "late": np.floor((t - 0.5) / 0.2),
                "c": np.ceil(t / 0.2), "d": np.trunc((t - 1) / 0.25)}
    for name, ref in expected.items():
        assert np.array_equal(np.asarray(res[name])[off], ref[off]), name
    fired = np.array(sorted({when for when, _ in res.stats["when_fired"]}))
    assert np.max(np.min(np.abs(fired[:, None] - crossings[None, :]), axis=1)) < 1e-12
    assert len(fired) == len(crossings)
