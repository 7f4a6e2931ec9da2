"""The map engine (issue 19: an engine characterised by a fuel map over speed and torque): at a
node of its map the fuel flow and the efficiency are the hand-computed ones, between the nodes
scipy's bicubic spline through the same map; its speed on a load inertia with a linear drag is the
closed-form first-order response; the inverse gives back the torque that drives a prescribed speed."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import RectBivariateSpline

from mdlsim.compiler.pipeline import load
from .helpers import TEST_MODELS

MODEL = str(TEST_MODELS / "MapEngineRotor.mdl")
Q_HV, ETA_I = 42.6e6, 0.38            # the test map's heating value and indicated efficiency
J, D = 0.2 + 1.8, 0.2                 # engine and load inertia, the load's drag


def _willans(w, tau):
    """The test map's formula: (brake power + friction 0.02 w^2 + 5 w) / (eta_i q_hv)."""
    return (w * tau + 0.02 * w**2 + 5.0 * w) / (ETA_I * Q_HV)


def test_fuel_flow_at_a_node_and_between_the_nodes():
    fwd = load(MODEL, "forward")
    t = np.array([0.0, 1e-6])
    r = fwd.simulate(t, np.full((1, 2), 40.0), x0=[200.0])
    # at the node (200 rad/s, 40 N.m): 9800 W of fuel power at 38 %
    assert r["W_f"][0] == pytest.approx((200 * 40 + 0.02 * 200**2 + 5 * 200) / (ETA_I * Q_HV), rel=1e-9)
    assert r["engine.eta"][0] == pytest.approx(8000.0 / ((8000 + 800 + 1000) / ETA_I), rel=1e-9)
    assert r["engine.margin"][0] == pytest.approx(140.0 - 40.0, rel=1e-9)
    data = np.genfromtxt(TEST_MODELS / "MapEngineRotor_fuel.csv", delimiter=",", skip_header=1)
    ref = RectBivariateSpline(data[1:, 0], data[0, 1:], data[1:, 1:], kx=3, ky=3, s=0)
    for w0, tau in ((250.0, 70.0), (430.0, 135.0)):
        r = fwd.simulate(t, np.full((1, 2), tau), x0=[w0])
        assert r["W_f"][0] == pytest.approx(float(ref.ev(w0, tau)), rel=1e-9)
        assert r["W_f"][0] == pytest.approx(_willans(w0, tau), rel=0.02)      # the map is a spline of this


def test_speed_is_the_first_order_response():
    fwd = load(MODEL, "forward")
    t = np.linspace(0.0, 5.0, 51)
    r = fwd.simulate(t, np.full((1, t.size), 60.0), x0=[200.0], rtol=1e-10, atol=1e-10)
    # (J_e + J_l) w' = tau - d w: w = tau/d + (w0 - tau/d) exp(-d t / J)
    assert np.max(np.abs(r["w"] - (300.0 + (200.0 - 300.0) * np.exp(-D * t / J)))) < 1e-6


def test_inverse_gives_the_driving_torque():
    inv = load(MODEL, "inverse")
    t = np.linspace(0.0, 4.0, 401)
    w, dw = 200.0 + 50.0 * np.sin(t), 50.0 * np.cos(t)
    r = inv.simulate(t, {"w": np.vstack([w, dw])})
    assert np.max(np.abs(r["tau"] - (J * dw + D * w))) < 1e-9
