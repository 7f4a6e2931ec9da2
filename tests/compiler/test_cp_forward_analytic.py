"""Generated forward modules against closed-form solutions (issue 3: 1e-8 relative with tight tolerances)."""
from __future__ import annotations

import numpy as np
import pytest

from .helpers import module, relative_error, write

TIGHT = dict(rtol=1e-10, atol=1e-12)


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("analytic")


@pytest.fixture(scope="module")
def decay(folder):
    return module(write(folder, "Decay", """
        model Decay "x' = -a x + u"
          parameter Real a = 0.7 "rate";
          input Real u(start=0);
          output Real x(start=2);
        equation
          der(x) = -a*x + u;
        end Decay;
    """))


def test_exponential_decay(decay):
    t = np.linspace(0.0, 5.0, 51)
    res = decay.simulate(t, np.zeros((1, t.size)), **TIGHT)
    exact = 2.0 * np.exp(-0.7 * t)
    assert res.x.shape == (1, t.size)
    assert np.max(np.abs(res["x"] - exact) / exact) < 1e-8
    np.testing.assert_array_equal(res.t, t)
    assert relative_error(res.y[0], exact) < 1e-8          # y = x


def test_exponential_decay_with_parameters_start_and_constant_input(decay):
    """p overrides a parameter, x0 the start value; a constant input u0: x = u0/a + (x0 - u0/a) e^(-a t)."""
    t = np.linspace(0.0, 3.0, 31)
    a, x0, u0 = 1.9, -0.5, 0.8
    res = decay.simulate(t, np.full((1, t.size), u0), p={"a": a}, x0=[x0], **TIGHT)
    exact = u0 / a + (x0 - u0 / a) * np.exp(-a * t)
    assert np.max(np.abs(res["x"] - exact) / np.abs(exact)) < 1e-8
    assert decay.PARAMETERS == {"a": 0.7}                  # defaults untouched
    assert decay.rhs(0.0, np.array([x0]), np.array([u0]), p={"a": a})[0] == pytest.approx(-a * x0 + u0, rel=1e-15)


def _msd_exact(t, m, c, k, F0, w, s0, v0):
    """m s'' + c s' + k s = F0 sin(w t), s(0) = s0, s'(0) = v0 (underdamped), by hand."""
    D = (k - m * w * w) ** 2 + (c * w) ** 2
    a = F0 * (k - m * w * w) / D
    b = -F0 * c * w / D
    sigma = -c / (2 * m)
    wd = np.sqrt(k / m - sigma ** 2)
    C1 = s0 - b
    C2 = (v0 - a * w - sigma * C1) / wd
    s = np.exp(sigma * t) * (C1 * np.cos(wd * t) + C2 * np.sin(wd * t)) + a * np.sin(w * t) + b * np.cos(w * t)
    v = (np.exp(sigma * t) * ((sigma * C1 + wd * C2) * np.cos(wd * t) + (sigma * C2 - wd * C1) * np.sin(wd * t))
         + a * w * np.cos(w * t) - b * w * np.sin(w * t))
    return s, v


MSD = """
    model MSD "mass, spring and damper forced by F"
      parameter Real m(unit="kg") = 2;
      parameter Real c(unit="N.s/m") = 0.8;
      parameter Real k(unit="N/m") = 5;
      input Real F(unit="N", start=0);
      output Real s(unit="m", start=0.3);
      Real v(unit="m/s", start=-0.2);
    equation
      der(s) = v;
      m*der(v) + c*v + k*s = F;
    end MSD;
"""


def test_forced_mass_spring_damper(tmp_path):
    mod = module(write(tmp_path, "MSD", MSD))
    assert mod.STATES == ("s", "v") and mod.INPUTS == ("F",) and mod.OUTPUTS == ("s",)
    t = np.linspace(0.0, 8.0, 161)
    F0, w = 3.0, 1.7
    res = mod.simulate(t, lambda s, x, y: [F0 * np.sin(w * s)], **TIGHT)
    s_exact, v_exact = _msd_exact(t, 2.0, 0.8, 5.0, F0, w, 0.3, -0.2)
    assert relative_error(res["s"], s_exact) < 1e-8
    assert relative_error(res["v"], v_exact) < 1e-8
    np.testing.assert_allclose(res.u[0], F0 * np.sin(w * t), rtol=0, atol=1e-14)


def test_forced_mass_spring_damper_with_time_in_the_model(tmp_path):
    """The force written with ``time`` in the model; parameters overridden with p."""
    text = MSD.replace("input Real F(unit=\"N\", start=0);",
                       "input Real u(start=0);\n      Real F;\n      parameter Real F0 = 1;\n"
                       "      parameter Real w = 1;").replace("= F;", "= F + u;\n      F = F0*sin(w*time);")
    mod = module(write(tmp_path, "MSDt", text.replace("model MSD", "model MSDt").replace("end MSD", "end MSDt")))
    t = np.linspace(0.0, 6.0, 121)
    p = {"m": 1.5, "c": 0.3, "k": 7.0, "F0": 2.5, "w": 3.1}
    res = mod.simulate(t, np.zeros((1, t.size)), p=p, **TIGHT)
    s_exact, v_exact = _msd_exact(t, 1.5, 0.3, 7.0, 2.5, 3.1, 0.3, -0.2)
    assert relative_error(res["s"], s_exact) < 1e-8
    assert relative_error(res["v"], v_exact) < 1e-8
    assert relative_error(res["F"], 2.5 * np.sin(3.1 * t)) < 1e-12


LOGISTIC = """
    model Logistic "N' = r N (1 - N/K)"
      parameter Real r = 1.5;
      parameter Real K = 10;
      input Real h(start=0) "harvest";
      output Real N(start=0.5);
    equation
      der(N) = r*N*(1 - N/K) - h;
    end Logistic;
"""


def _logistic(t, r, K, N0):
    return K / (1 + (K / N0 - 1) * np.exp(-r * t))


def test_logistic_growth(tmp_path):
    mod = module(write(tmp_path, "Logistic", LOGISTIC))
    t = np.linspace(0.0, 8.0, 81)
    res = mod.simulate(t, np.zeros((1, t.size)), **TIGHT)
    exact = _logistic(t, 1.5, 10.0, 0.5)
    assert np.max(np.abs(res["N"] - exact) / exact) < 1e-8
    res = mod.simulate(t, np.zeros((1, t.size)), p={"r": 0.8, "K": 3.0}, x0=[4.5], **TIGHT)   # decays to K
    exact = _logistic(t, 0.8, 3.0, 4.5)
    assert np.max(np.abs(res["N"] - exact) / exact) < 1e-8


def test_batch_of_parameter_values_equals_separate_runs(tmp_path):
    mod = module(write(tmp_path, "Logistic", LOGISTIC))
    t = np.linspace(0.0, 5.0, 51)
    rates = np.array([0.5, 1.0, 2.0])
    batch = mod.simulate(t, np.zeros((1, t.size)), p={"r": rates, "K": 6.0}, **TIGHT)
    assert batch.x.shape == (1, 3, t.size) and batch.y.shape == (1, 3, t.size)
    for k, r in enumerate(rates):
        single = mod.simulate(t, np.zeros((1, t.size)), p={"r": float(r), "K": 6.0}, **TIGHT)
        np.testing.assert_allclose(batch.x[:, k, :], single.x, rtol=1e-12, atol=0)
        exact = _logistic(t, r, 6.0, 0.5)
        assert np.max(np.abs(batch.x[0, k] - exact) / exact) < 1e-8
    # the model functions broadcast a batch too: (n, n_batch, n_times)
    x = np.full((1, 3, 4), 2.0)
    f = mod.rhs(0.0, x, np.zeros((1, 3, 4)), p={"r": rates, "K": 6.0})
    np.testing.assert_allclose(f[0], (rates * 2.0 * (1 - 2.0 / 6.0))[:, None] * np.ones(4), rtol=1e-14)


def test_model_without_inputs(tmp_path):
    """An autonomous model: no inputs at all (u=None)."""
    mod = module(write(tmp_path, "Auto", """
        model Auto
          parameter Real r = 1.5;
          parameter Real K = 10;
          output Real N(start=0.5);
        equation
          der(N) = r*N*(1 - N/K);
        end Auto;
    """))
    assert mod.INPUTS == ()
    t = np.linspace(0.0, 4.0, 41)
    res = mod.simulate(t, None, **TIGHT)
    exact = _logistic(t, 1.5, 10.0, 0.5)
    assert np.max(np.abs(res["N"] - exact) / exact) < 1e-8
    assert res.u.shape == (0, t.size)


def test_model_without_parameters(tmp_path):
    mod = module(write(tmp_path, "NoPar", """
        model NoPar
          input Real u(start=0);
          output Real x(start=2);
        equation
          der(x) = -x + u;
        end NoPar;
    """))
    assert mod.PARAMETERS == {}
    t = np.linspace(0.0, 3.0, 31)
    res = mod.simulate(t, np.ones((1, t.size)), **TIGHT)
    exact = 1 + np.exp(-t)
    assert np.max(np.abs(res["x"] - exact) / exact) < 1e-8
