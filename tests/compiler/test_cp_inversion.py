"""Stable inversion (issue 4): thesis examples 3.1-3.4, the flat basic powertrain, linear SISO and MIMO
systems against python-control's transmission zeros, round trips through the forward model, a
non-causal unstable case against its exact solution, and the diesel EGR/VGT model."""
from __future__ import annotations

import sys

import control as ct
import numpy as np
import pytest
import sympy as sp
from scipy.integrate import quad

from .helpers import MODELS, ROOT, inverse_system, linear_mdl, module, relative_error, smooth_step, \
    spline_input, write

TIGHT = dict(rtol=1e-10, atol=1e-12)

# ============================================================================ thesis examples 3.1-3.4

ROAD_LOAD = """
    model RoadLoad "Froberg (2005) Example 3.1: the road-load model (2.1) with the energy W as a state"
      parameter Real m(unit="kg") = 1700;
      parameter Real g(unit="m/s2") = 9.81;
      parameter Real c_r = 0.01;
      parameter Real rho(unit="kg/m3") = 1.29;
      parameter Real c_d = 0.33;
      parameter Real A(unit="m2") = 2.5;
      input Real F(unit="N", start=500) "driving force";
      output Real v(unit="m/s", start=10) "speed";
      Real W(unit="J", start=0) "energy needed to propel the vehicle";
    equation
      m*der(v) = F - m*g*c_r - 0.5*rho*c_d*A*v^2;
      der(W) = F*v;
    end RoadLoad;
"""
M, G, CR, RHO, CD, AREA = 1700.0, 9.81, 0.01, 1.29, 0.33, 2.5


def _force(y, dy):
    """Example 3.3: u = m (y' + g c_r + 1/2 rho c_d A y^2 / m)."""
    return M * (dy + G * CR + 0.5 * RHO * CD * AREA * y ** 2 / M)


@pytest.fixture(scope="module")
def road_load(tmp_path_factory):
    path = write(tmp_path_factory.mktemp("thesis"), "RoadLoad", ROAD_LOAD)
    return path, inverse_system(path), module(path, "inverse"), module(path, "forward")


def test_example_3_1_relative_degree(road_load):
    _, inv, mod, _ = road_load
    assert inv.relative_degree == (1,) and mod.RELATIVE_DEGREE == (1,)
    # L_g h = [1 0] [1/m, x1]^T = 1/m for every x
    assert inv.decoupling.shape == (1, 1) and inv.decoupling[0, 0] == pytest.approx(1 / M, rel=1e-14)
    assert inv.affine and inv.singular_where == ()


def test_example_3_2_coordinates(road_load):
    _, inv, mod, _ = road_load
    assert inv.xi == (sp.Symbol("v", real=True),)
    assert inv.eta == ("W",) and mod.ETA == ("W",)
    assert inv.psi_closed and len(inv.psi_blocks) == 1        # psi^-1: v = y, W = eta
    rng = np.random.default_rng(0)
    y, dy, W = rng.uniform(1, 40, 50), rng.uniform(-3, 3, 50), rng.uniform(0, 1e6, 50)
    x = mod.states({"v": np.array([y, dy])}, np.array([W]))
    np.testing.assert_array_equal(x, np.array([y, W]))


def test_example_3_3_input(road_load):
    _, _, mod, _ = road_load
    rng = np.random.default_rng(1)
    y, dy = rng.uniform(0, 40, 200), rng.uniform(-3, 3, 200)
    for W in (0.0, 3.7e6):                                  # the zero dynamics are not needed for u
        u = mod.inputs({"v": np.array([y, dy])}, np.full((1, y.size), W))
        np.testing.assert_allclose(u[0], _force(y, dy), rtol=1e-13)


def test_example_3_4_zero_dynamics(road_load):
    _, inv, mod, _ = road_load
    rng = np.random.default_rng(2)
    y, dy = rng.uniform(0, 40, 200), rng.uniform(-3, 3, 200)
    for W in (0.0, -2e5, 1e7):                               # eta' does not depend on eta
        s = mod.zero_dynamics({"v": np.array([y, dy])}, np.full((1, y.size), W))
        np.testing.assert_allclose(s[0], y * _force(y, dy), rtol=1e-13)
    # its linearisation: ds/deta = 0 (a pure integration, solvable as an initial value problem)
    assert inv.zd_eigenvalues.shape == (1,) and abs(inv.zd_eigenvalues[0]) < 1e-12
    assert mod.ZD_EIGENVALUES.shape == (1,) and abs(mod.ZD_EIGENVALUES[0]) < 1e-12


def _road_load_trajectory(t):
    return np.array([10 + 2 * np.sin(t), 2 * np.cos(t)])


def _energy(t):
    """W = integral of y u = m (y^2 - y0^2)/2 + m g c_r int y + k int y^3 (k = rho c_d A / 2), y = 10 + 2 sin t."""
    y = 10 + 2 * np.sin(t)
    int_s = 1 - np.cos(t)
    int_s2 = t / 2 - np.sin(2 * t) / 4
    int_s3 = (1 - np.cos(t)) + (np.cos(t) ** 3 - 1) / 3
    int_y = 10 * t + 2 * int_s
    int_y3 = 1000 * t + 600 * int_s + 120 * int_s2 + 8 * int_s3
    return M * (y ** 2 - 100) / 2 + M * G * CR * int_y + 0.5 * RHO * CD * AREA * int_y3


def test_energy_reference_against_quadrature():
    f = lambda s: (10 + 2 * np.sin(s)) * _force(10 + 2 * np.sin(s), 2 * np.cos(s))  # noqa: E731
    for b in (0.3, 2.0, 5.0):
        assert _energy(np.array([b]))[0] == pytest.approx(quad(f, 0.0, b, epsrel=1e-13)[0], rel=1e-12)


def test_example_3_4_energy_integrated_causally(road_load):
    """W(t) = integral of y u. Y is tabulated (linear between samples), so both the scipy solver and the
    default BDF2 on the grid are second order: 1e-6 relative on a fine grid, and the error ratio 4 per halving."""
    _, _, mod, _ = road_load
    t = np.linspace(0.0, 5.0, 2001)
    Y = {"v": _road_load_trajectory(t)}
    exact = _energy(t)
    res = mod.simulate(t, Y, eta0=[0.0], method="RK45")
    assert relative_error(res["W"], exact) < 1e-6
    np.testing.assert_allclose(res.u[0], _force(*Y["v"]), rtol=1e-13)
    for method in (None, "RK45"):
        errors = []
        for n in (201, 401, 801):
            tn = np.linspace(0.0, 5.0, n)
            res = mod.simulate(tn, {"v": _road_load_trajectory(tn)}, eta0=[0.0], method=method)
            errors.append(relative_error(res["W"], _energy(tn)))
        assert errors[0] < 1e-3 and 3.5 < errors[0] / errors[1] < 4.5 and 3.5 < errors[1] / errors[2] < 4.5


def test_road_load_round_trip(road_load):
    _, _, inv, fwd = road_load
    t = np.linspace(0.0, 5.0, 2001)
    Y = {"v": _road_load_trajectory(t)}
    res = inv.simulate(t, Y, eta0=[0.0], method="RK45")
    back = fwd.simulate(t, spline_input(t, res.u), x0=res.x[:, 0], **TIGHT)
    assert relative_error(back["v"], Y["v"][0]) < 1e-6
    assert relative_error(back["W"], res["W"]) < 1e-6


# ============================================================================ the flat basic powertrain

@pytest.fixture(scope="module")
def basic():
    path = MODELS / "BasicPowertrainFlat.mdl"
    return inverse_system(path), module(path, "inverse"), module(path, "forward")


def test_basic_powertrain_has_no_zero_dynamics(basic):
    inv, mod, _ = basic
    assert inv.relative_degree == (2,) and mod.RELATIVE_DEGREE == (2,)
    assert inv.eta == () and mod.ETA == ()
    assert inv.zd_class == "none" and mod.ZD_CLASS == "none" and len(inv.zd_eigenvalues) == 0


def test_basic_powertrain_throttle_switch_is_not_in_psi_inverse(basic):
    """Psi(p_i/p_a) (6.11) and its if-expression enter only alpha and beta, never psi^-1 (section 3.2):
    psi^-1 holds no condition on p_i and no symbol of the throttle (gamma, p_a, A_eff)."""
    inv, _, _ = basic
    assert inv.psi_closed
    throttle = {sp.Symbol(n, real=True) for n in ("gamma", "p_a", "A_eff", "T_a")}
    p_i = sp.Symbol("p_i", real=True)
    assert {b.var.name for b in inv.psi_blocks} == {"v", "p_i"}
    for b in inv.psi_blocks:
        assert not (b.expr.free_symbols & throttle)
        for pw in b.expr.atoms(sp.Piecewise):
            for _, cond in pw.args:
                assert p_i not in cond.free_symbols
    # ... but the throttle's switch is in y'' (through p_i'), i.e. in alpha and beta
    assert any(p_i in c.free_symbols for pw in inv.phi_r[0].atoms(sp.Piecewise) for _, c in pw.args)


def _speed_profile(t):
    """10 -> 14 m/s (the manifold pressure stays between 10 and 70 kPa in third gear)."""
    return smooth_step(t, 1.0, 9.0, 10.0, 14.0, 2)


def test_basic_powertrain_round_trip(basic):
    _, inv, fwd = basic
    t = np.linspace(0.0, 10.0, 1001)
    Y = {"v": _speed_profile(t)}
    res = inv.simulate(t, Y, w={"gear": 3})
    assert res.stats["steps"] == 1                     # algebraic: one vectorised pass
    assert np.all(np.isfinite(res.u)) and 1e4 < res["p_i"].min() and res["p_i"].max() < 1e5
    back = fwd.simulate(t, spline_input(t, res.u), x0=res.x[:, 0], w={"gear": 3}, **TIGHT)
    assert relative_error(back["v"], Y["v"][0]) < 1e-6
    assert relative_error(back["p_i"], res["p_i"]) < 1e-6


# ============================================================================ linear systems

def _nmp_siso():
    """(s - 10)/((s + 1)(s + 2)(s + 3)) in controllable canonical form: r = 2, one zero at +10."""
    A = np.array([[0.0, 1, 0], [0, 0, 1], [-6, -11, -6]])
    return A, np.array([[0.0], [0], [1]]), np.array([[-10.0, 1, 0]])


def _random_siso(seed=3):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(4, 4)) - 2 * np.eye(4), rng.normal(size=(4, 1)), rng.normal(size=(1, 4))


def _minimum_phase_siso():
    """(s + 2)(s + 5)/((s + 1)(s + 3)(s + 4)(s + 6)): r = 2, stable zero dynamics."""
    den = np.poly([-1, -3, -4, -6])
    num = np.poly([-2, -5])
    A = np.diag(np.ones(3), 1)
    A[-1] = -den[::-1][:4]
    C = np.zeros((1, 4))
    C[0, :3] = num[::-1]
    return A, np.array([[0.0], [0], [0], [1]]), C


def _random_mimo(seed=3):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(5, 5)) - 2.5 * np.eye(5), rng.normal(size=(5, 2)), rng.normal(size=(2, 5))


def _mixed_degree_mimo(seed=8):
    """The inputs act on x3, x4 only and y1 reads x1, x2: y1 has relative degree 2, y2 relative degree 1."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(4, 4)) - 2 * np.eye(4)
    B = np.vstack([np.zeros((2, 2)), rng.normal(size=(2, 2))])
    C = np.vstack([np.r_[rng.normal(size=2), 0, 0], rng.normal(size=4)])
    return A, B, C


LINEAR = {
    "NmpSiso": (_nmp_siso, (2,)),
    "RandomSiso": (_random_siso, (1,)),
    "MinPhaseSiso": (_minimum_phase_siso, (2,)),
    "RandomMimo": (_random_mimo, (1, 1)),
    "MixedMimo": (_mixed_degree_mimo, (2, 1)),
}


@pytest.fixture(scope="module")
def linear(tmp_path_factory):
    folder = tmp_path_factory.mktemp("linear")
    out = {}
    for name, (make, _) in LINEAR.items():
        A, B, C = make()
        path = write(folder, name, linear_mdl(name, A, B, C))
        out[name] = (A, B, C, path)
    return out


def _zeros(A, B, C):
    """Transmission zeros by python-control; without slycot the generalised eigenvalues of the
    Rosenbrock pencil report infinite zeros as huge finite ones (3.6e15 for MixedMimo): dropped."""
    z = ct.ss(A, B, C, np.zeros((C.shape[0], B.shape[1]))).zeros()
    return z[np.abs(z) < 1e10 * max(1.0, np.linalg.norm(A))]


def _match(computed, expected):
    computed, expected = np.sort_complex(np.asarray(computed)), np.sort_complex(np.asarray(expected))
    assert computed.shape == expected.shape
    np.testing.assert_allclose(computed, expected, rtol=1e-8, atol=1e-12)


@pytest.mark.parametrize("name", list(LINEAR))
def test_linear_zero_dynamics_are_the_transmission_zeros(linear, name):
    A, B, C, path = linear[name]
    inv = inverse_system(path)
    assert inv.relative_degree == LINEAR[name][1]
    assert len(inv.eta) == A.shape[0] - sum(inv.relative_degree)
    assert inv.zd_linear
    _match(inv.zd_eigenvalues, _zeros(A, B, C))
    expected = "stable" if np.all(np.real(_zeros(A, B, C)) < 0) else "unstable"
    assert inv.zd_class == expected


def test_shipped_linear_diesel_zeros():
    """models/DieselEGRVGTLinear.mdl: A, B, C from its own parameters, zeros by python-control."""
    path = MODELS / "DieselEGRVGTLinear.mdl"
    mod = module(path, "forward")
    p = mod.PARAMETERS
    A = np.array([[p["a11"], p["a12"], p["a13"], p["a14"]], [p["a21"], p["a22"], 0, p["a24"]],
                  [p["a31"], p["a32"], p["a33"], 0], [0, 0, 0, p["a44"]]])
    B = np.array([[0, 0], [0, p["b22"]], [0, p["b32"]], [p["b41"], 0]])
    C = np.array([[0, 0, p["c13"], 0], [p["c21"], p["c22"], p["c23"], p["c24"]]])
    inv = inverse_system(path)
    assert inv.relative_degree == (1, 1)
    _match(inv.zd_eigenvalues, _zeros(A, B, C))
    assert inv.zd_class == "unstable"


def _rest_to_rest(t, degrees, scale=1.0):
    """A smooth move of every output between two rest points (y constant at both ends of the grid)."""
    T = t[-1]
    return {f"y{i + 1}": smooth_step(t, 0.15 * T + 0.05 * i * T, 0.7 * T, 0.0, scale * (1.0 - 0.4 * i), r)
            for i, r in enumerate(degrees)}


@pytest.mark.parametrize("name", list(LINEAR))
def test_linear_round_trip(linear, name):
    """The inverse's inputs, fed open-loop into the forward model, reproduce the prescribed outputs."""
    A, B, C, path = linear[name]
    inv, fwd = module(path, "inverse"), module(path, "forward")
    t = np.linspace(0.0, 3.0, 12001)       # second order in the step (see below): h = 2.5e-4 for 1e-6
    Y = _rest_to_rest(t, inv.RELATIVE_DEGREE)
    res = inv.simulate(t, Y)
    assert res.stats["iterations"] == 1                 # linear zero dynamics: one exact pass
    # the states really produce Y: y = C x along the whole trajectory
    for i in range(C.shape[0]):
        assert relative_error(C[i] @ res.x, Y[f"y{i + 1}"][0]) < 1e-12
    back = fwd.simulate(t, spline_input(t, res.u), x0=res.x[:, 0], **TIGHT)
    for i in range(C.shape[0]):
        assert relative_error(back[f"y{i + 1}"], Y[f"y{i + 1}"][0]) < 1e-6


@pytest.mark.parametrize("name", ["NmpSiso", "RandomMimo"])
def test_linear_zero_dynamics_solution_is_second_order_in_the_grid(linear, name):
    """Exact for a piecewise-linear forcing, so second order for a tabulated smooth Y: the residual of
    x' = A x + B u on the inverse trajectory falls by 4 when the step is halved."""
    A, B, C, path = linear[name]
    inv = module(path, "inverse")
    residual = []
    for n in (751, 1501, 3001):
        t = np.linspace(0.0, 3.0, n)
        res = inv.simulate(t, _rest_to_rest(t, inv.RELATIVE_DEGREE))
        dx = np.gradient(res.x, t, axis=1, edge_order=2)         # (second order too, but far smaller)
        residual.append(np.max(np.abs(dx - A @ res.x - B @ res.u)[:, 10:-10]) / np.max(np.abs(res.x)))
    assert 3.5 < residual[0] / residual[1] < 4.5 and 3.5 < residual[1] / residual[2] < 4.5


def test_non_causal_unstable_linear_case_against_its_exact_solution(linear):
    """NmpSiso: x1' = x2 = 10 x1 + y (from y = -10 x1 + x2). For y = sin(w t) the bounded (non-causal)
    solution is x1 = -(10 sin(w t) + w cos(w t))/(100 + w^2); the iteration needs no start value and
    integrates this mode backwards from the end of the grid."""
    _, _, _, path = linear["NmpSiso"]
    mod = module(path, "inverse")
    assert mod.ZD_CLASS == "unstable" and mod.ZD_LINEAR
    w = 2.0
    t = np.linspace(0.0, 4.0, 8001)
    Y = {"y1": np.array([np.sin(w * t), w * np.cos(w * t), -w * w * np.sin(w * t)])}
    res = mod.simulate(t, Y)
    x1 = -(10 * np.sin(w * t) + w * np.cos(w * t)) / (100 + w * w)
    x2 = -(10 * w * np.cos(w * t) - w * w * np.sin(w * t)) / (100 + w * w)
    inside = t <= t[-1] - 1.5                           # the end condition's error decays like e^(-10 (T - t))
    assert relative_error(res["x1"][inside], x1[inside]) < 1e-6
    assert relative_error(res["x2"][inside], x2[inside]) < 1e-6
    # the exact input: u = y'' - alpha with x3 = x2', i.e. u = x3' + 6 x1 + 11 x2 + 6 x3
    x3 = -(-10 * w * w * np.sin(w * t) - w ** 3 * np.cos(w * t)) / (100 + w * w)
    dx3 = -(-10 * w ** 3 * np.cos(w * t) + w ** 4 * np.sin(w * t)) / (100 + w * w)
    u = dx3 + 6 * x1 + 11 * x2 + 6 * x3
    assert relative_error(res.u[0][inside], u[inside]) < 1e-6


# ============================================================================ the diesel EGR/VGT model

@pytest.fixture(scope="module")
def diesel():
    sys.path.insert(0, str(ROOT / "docs" / "diesel"))
    try:
        import reference_model as ref
    finally:
        sys.path.pop(0)
    path = MODELS / "DieselEGRVGTFlat.mdl"
    return ref, inverse_system(path), module(path, "inverse"), module(path, "forward")


def test_diesel_inverse_structure(diesel):
    ref, inv, mod, _ = diesel
    assert inv.relative_degree == (1, 1) and mod.RELATIVE_DEGREE == (1, 1)
    assert inv.eta == ("p_i", "p_e") and mod.ETA == ("p_i", "p_e")
    assert inv.zd_class == "unstable"


def test_diesel_zero_dynamics_against_the_reference_model(diesel):
    """The zero-dynamics eigenvalues are the transmission zeros of the reference model linearised
    independently (central differences of docs/diesel/reference_model.py, zeros by python-control)."""
    ref, inv, _, _ = diesel
    A, B, C = ref.linearize()
    zeros = np.sort(np.real(_zeros(A, B, C)))
    computed = np.sort(np.real(inv.zd_eigenvalues))
    np.testing.assert_allclose(computed, zeros, rtol=1e-6)
    assert computed[0] == pytest.approx(-6.802, abs=1e-3) and computed[1] == pytest.approx(16.09, abs=1e-2)
    assert np.all(np.abs(np.imag(inv.zd_eigenvalues)) < 1e-9)


def test_diesel_small_deviation_round_trip(diesel):
    ref, _, inv, fwd = diesel
    t = np.linspace(0.0, 3.0, 3001)
    Y = {"lambda": smooth_step(t, 0.5, 2.0, 2.77, 2.77 * 1.01, 1),
         "x_egr": smooth_step(t, 0.5, 2.0, 0.071, 0.076, 1)}
    res = inv.simulate(t, Y)
    assert res.stats["iterations"] > 1 and res.stats["changes"][-1] < 1e-9
    # x, u of the inverse satisfy the reference model: y = h(x, u) and x' = f(x, u)
    y_ref = ref.outputs(res.x, res.u)
    assert relative_error(y_ref[0], Y["lambda"][0]) < 1e-9 and relative_error(y_ref[1], Y["x_egr"][0]) < 1e-9
    back = fwd.simulate(t, spline_input(t, res.u), x0=res.x[:, 0], rtol=1e-10)
    assert relative_error(back["lambda"], Y["lambda"][0]) < 1e-6
    assert relative_error(back["x_egr"], Y["x_egr"][0]) < 1e-6
    # ... relative to the size of the move, too
    assert np.max(np.abs(back["x_egr"] - Y["x_egr"][0])) / 0.005 < 1e-4
