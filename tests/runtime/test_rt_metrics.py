"""Metrics on hand-computed cases."""
import json

import numpy as np
import pytest

from mdlsim.stdlib.cycles import Cycle
from mdlsim.stdlib.metrics import (Stretch, distance, fuel_consumption, fuel_mass, infeasible_stretches,
                            summarize, time_outside_band, tolerance_band, tracking_error)
from mdlsim.stdlib.runtime import Result


def test_distance():
    t = np.array([0.0, 10.0, 20.0, 30.0])
    assert distance(t, [0.0, 10.0, 10.0, 0.0]) == 200.0


def test_fuel_on_constant_flow():
    t = np.linspace(0.0, 100.0, 1001)
    # 0.5 g/s for 100 s = 50 g = 0.05 kg → 0.05 / 0.745 l = 0.0671141 l over 1 km → 6.71141 l/100 km
    flow = np.full_like(t, 0.5e-3)
    assert fuel_mass(t, flow) == pytest.approx(0.05)
    assert fuel_consumption(t, flow, 1000.0) == pytest.approx(0.05 / 0.745 * 100, rel=1e-12)
    assert fuel_consumption(t, flow, 1000.0) == pytest.approx(6.711409, rel=1e-6)
    # below the idle flow (0.15 g/s), the idle flow counts: 0.015 kg → 2.013423 l/100 km
    low = np.full_like(t, 0.05e-3)
    assert fuel_consumption(t, low, 1000.0) == pytest.approx(2.013423, rel=1e-6)
    # both parameters: idle 0.2 g/s, density 0.8 kg/l → 0.02 / 0.8 l per 0.5 km = 5 l/100 km
    assert fuel_consumption(t, low, 500.0, idle_flow=0.2e-3, density=0.8) == pytest.approx(5.0)
    with pytest.raises(ValueError, match="positive distance"):
        fuel_consumption(t, flow, 0.0)


def test_tracking_error_hand_made():
    c = Cycle("c", t=[0.0, 10.0], v=[10.0, 10.0])
    t = np.linspace(0.0, 10.0, 11)
    v = np.full(11, 10.0)
    v[5] = 11.0  # one sample off by 1 m/s, weight 1 s of 10 s
    te = tracking_error(t, v, c)
    assert te.max == 1.0 and te.t_max == 5.0 and te.max_kmh == pytest.approx(3.6)
    assert te.rms == pytest.approx(np.sqrt(1.0 / 10.0))


def test_tolerance_band_and_share_outside():
    kmh = 1 / 3.6
    # 0 until 10 s, ramp 1 m/s² to 10 m/s at 20 s, hold; a peak at 30 s (15 m/s) and back at 31 s
    c = Cycle("c", t=[0.0, 10.0, 20.0, 29.5, 30.0, 30.5, 40.0],
              v=[0.0, 0.0, 10.0, 10.0, 15.0, 10.0, 10.0])
    t = np.array([5.0, 10.5, 15.0, 25.0, 29.2, 31.0])
    lo, hi = tolerance_band(t, c)
    # at 15 s the window [14, 16] spans 4..6 m/s; at 10.5 s, [9.5, 11.5] spans 0..1.5
    # at 29.2 s, [28.2, 30.2] holds the 15 m/s peak at 30 s (a breakpoint inside the window)
    # at 31.0 s, [30, 32] holds the peak at its left end
    assert np.allclose(lo, np.array([0, 0, 4, 10, 10, 10]) - 2 * kmh)
    assert np.allclose(hi, np.array([0, 1.5, 6, 10, 15, 15]) + 2 * kmh)
    # a hand-made run on a 1-s grid: inside except at 15 s (+1 m/s above 6 + 0.556) and at 25 s
    tt = np.arange(0.0, 41.0)
    v = c.speed(tt)
    v[15] = 7.0       # above 6 + 0.556
    v[25] = 9.5       # inside: 10 − 0.556 < 9.5
    v[26] = 9.3       # below 9.444: outside
    share = time_outside_band(tt, v, c)
    # weights: 1 s for inner samples, 0.5 s at the ends; total 40 s
    assert share == pytest.approx(2.0 / 40.0)


def test_tolerance_band_vectorised_matches_brute_force():
    rng = np.random.default_rng(1)
    tk = np.cumsum(rng.uniform(0.1, 1.5, 300))
    c = Cycle("r", t=tk, v=rng.uniform(0, 30, 300))
    t = np.linspace(tk[0] - 2, tk[-1] + 2, 3001)
    lo, hi = tolerance_band(t, c)
    fine = np.linspace(-1, 1, 20001)
    for j in range(0, t.size, 97):  # brute force: dense sampling of the window plus breakpoints
        s = np.concatenate([t[j] + fine, tk[np.abs(tk - t[j]) <= 1]])
        vv = c.speed(s)
        assert lo[j] == pytest.approx(vv.min() - 2 / 3.6, abs=1e-12)
        assert hi[j] == pytest.approx(vv.max() + 2 / 3.6, abs=1e-12)


def test_infeasible_stretches_hand_made():
    t = np.arange(10.0)
    u = np.array([0.0, 1.2, 1.5, 0.9, 1.0, -0.2, -0.5, -0.1, 1.1, 0.5])
    s = infeasible_stretches(t, u, "A_eff", lo=0.0, hi=1.0)
    assert s == [Stretch(1.0, 2.0, "A_eff", "above max", 1.5, 1.0),
                 Stretch(5.0, 7.0, "A_eff", "below min", -0.5, 0.0),
                 Stretch(8.0, 8.0, "A_eff", "above max", 1.1, 1.0)]
    assert infeasible_stretches(t, u, "A_eff") == []
    assert infeasible_stretches(t, u, "A_eff", hi=2.0) == []


def test_summary_table_and_dict():
    t = np.linspace(0.0, 100.0, 101)
    c = Cycle("flat", t=[0.0, 100.0], v=[10.0, 10.0])
    v = np.full(101, 10.0)
    v[50] = 11.0
    u = np.where((t >= 20) & (t <= 30), 2.0, 0.5)
    res = Result(t=t, x=v[None], u=u[None], y=np.vstack([v, np.full(101, 0.5e-3)]),
                 states=("v",), inputs=("A_eff",), outputs=("v", "fuel"),
                 stats={"steps": 50, "wall_time": 0.25}, mode="inverse", model="Basic")
    s = summarize(res, c, fuel_flow="fuel", input_limits={"A_eff": (0.0, 1.0)}, driver="smooth:a=5")
    assert s.distance_m == pytest.approx(1001.0)  # the 1-m/s spike adds a 1-m triangle
    assert s.fuel_l_per_100km == pytest.approx(0.05 / 0.745 / 1.001 * 100)
    assert s.outside_band == pytest.approx(1 / 100)
    assert len(s.stretches) == 1 and (s.stretches[0].t_start, s.stretches[0].t_end) == (20.0, 30.0)
    text = s.table()
    for piece in ("Basic (inverse)", "flat", "smooth:a=5", "1.000 km", "6.705 l/100 km",
                  "0.15 g/s", "0.745 kg/l", "1.00 % of the time", "A_eff above max 1 from 20.00 s to 30.00 s",
                  "wall time", "0.250 s", "steps", "50"):
        assert piece in text, piece
    d = json.loads(json.dumps(s.to_dict()))
    assert d["steps"] == 50 and d["stretches"][0]["kind"] == "above max"
    assert d["tracking_max"] == pytest.approx(1.0)
