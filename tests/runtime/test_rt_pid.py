"""Forward PID driver, eq. (4.1), through the driver protocol, on hand-written first-order plants."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from standin import first_order, two_channel
from mdlsim.stdlib.cycles import Cycle
from mdlsim.stdlib.drivers import DiagonalPID, PIDDriver


def _simulate(module, bound, t_eval, x0):
    """Plant + driver states integrated by solve_ivp, stopping at the driver's breakpoints."""
    nx = len(module.STATES)
    zero_u = np.zeros(len(module.INPUTS))

    def f(t, s):
        x, z = s[:nx], s[nx:]
        y = module.outputs(t, x, zero_u)
        u = bound.control(t, z, y)
        return np.concatenate([module.rhs(t, x, u), bound.state_derivative(t, z, y)])

    stops = np.unique(np.concatenate([[t_eval[0], t_eval[-1]], bound.breakpoints()]))
    stops = stops[(stops >= t_eval[0]) & (stops <= t_eval[-1])]
    s = np.concatenate([x0, bound.initial_state()])
    out = np.empty((s.size, t_eval.size))
    for a, b in zip(stops[:-1], stops[1:]):
        sol = solve_ivp(f, (a, b), s, method="LSODA", rtol=1e-10, atol=1e-12, dense_output=True)
        sel = (t_eval >= a) & (t_eval <= b)
        out[:, sel] = sol.sol(t_eval[sel])
        s = sol.sol(b)
    return out[:nx], out[nx:]


def test_pi_on_first_order_plant_matches_closed_loop_solution():
    tau, K, kp, ki = 5.0, 2.0, 0.8, 0.3
    plant = first_order(tau, K)
    cyc = Cycle("ramp", t=[0.0, 10.0, 30.0, 45.0, 60.0], v=[5.0, 5.0, 15.0, 15.0, 3.0])
    bound = PIDDriver(kp, ki, cycle=cyc).bind(plant)
    assert bound.n_states == 1
    t = np.linspace(0.0, 60.0, 601)
    X, Z = _simulate(plant, bound, t, np.zeros(1))
    # closed loop: [v, z, r, 1]' = M [v, z, r, 1], r' = slope of the segment
    ref = np.empty((2, t.size))
    s = np.array([0.0, 0.0, cyc.v[0], 1.0])
    for k in range(cyc.t.size - 1):
        slope = (cyc.v[k + 1] - cyc.v[k]) / (cyc.t[k + 1] - cyc.t[k])
        M = np.array([[-(1 + K * kp) / tau, K * ki / tau, K * kp / tau, 0.0],
                      [-1.0, 0.0, 1.0, 0.0],
                      [0.0, 0.0, 0.0, slope],
                      [0.0, 0.0, 0.0, 0.0]])
        sel = (t >= cyc.t[k]) & (t <= cyc.t[k + 1])
        for j in np.nonzero(sel)[0]:
            ref[:, j] = (expm(M * (t[j] - cyc.t[k])) @ s)[:2]
        s = expm(M * (cyc.t[k + 1] - cyc.t[k])) @ s
    assert np.max(np.abs(X[0] - ref[0])) < 1e-6
    assert np.max(np.abs(Z[0] - ref[1])) < 1e-6
    # the control is eq. (4.1) with Kd = 0
    u = bound.control(t, Z, X)
    assert np.allclose(u[0], kp * (cyc.speed(t) - X[0]) + ki * Z[0], atol=1e-12)
    assert np.array_equal(bound.breakpoints(), cyc.t)


def test_anti_windup_by_conditional_integration():
    tau, K, kp, ki, umax = 5.0, 2.0, 2.0, 0.5, 3.0
    plant = first_order(tau, K, u_max=umax)          # limit read from module.INPUT_LIMITS
    cyc = Cycle("drop", t=[0.0, 40.0, 41.0, 80.0], v=[10.0, 10.0, 2.0, 2.0])
    bound = PIDDriver(kp, ki, cycle=cyc).bind(plant)
    t = np.linspace(0.0, 80.0, 8001)
    X, Z = _simulate(plant, bound, t, np.zeros(1))
    u = bound.control(t, Z, X)[0]
    sat = t <= 40.0
    # saturated from the start (Kp·10 > u_max) and the error pushes further out: no integration
    assert np.all(u[sat] == umax)
    assert np.max(np.abs(Z[0][sat])) < 1e-12
    assert np.max(np.abs(X[0][sat] - K * umax * (1 - np.exp(-t[sat] / tau)))) < 1e-7
    # leaves the limit as soon as Kp·(r − v) < u_max, i.e. r < v + 1.5 on the ramp (t ≈ 40.31 s)
    v40 = K * umax * (1 - np.exp(-40.0 / tau))
    t_leave = 40.0 + (10.0 - (v40 + umax / kp)) / 8.0
    assert np.all(u[t < t_leave - 0.01] == umax)
    assert np.all(u[(t > t_leave + 0.01) & (t < 60)] < umax)
    # a clip-only PI (no anti-windup) wound up ∫e ≈ 190 and stays at the limit long after
    naive = PIDDriver(kp, ki, cycle=cyc, u_max=1e9).bind(plant)  # integrates all the time

    class ClipOnly:
        n_states = 1
        initial_state = naive.initial_state
        breakpoints = naive.breakpoints
        state_derivative = naive.state_derivative

        def control(self, t, z, y):
            return np.minimum(naive.control(t, z, y), umax)

    Xn, Zn = _simulate(plant, ClipOnly(), t, np.zeros(1))
    assert Zn[0][np.searchsorted(t, 40.0)] > 150
    assert ClipOnly().control(50.0, Zn[:, 5000], Xn[:, 5000])[0] == umax


def test_lower_limit_clamps_the_integral_only_in_the_pushing_direction():
    plant = first_order(5.0, 2.0, u_min=0.0)
    cyc = Cycle("c", t=[0.0, 10.0], v=[1.0, 1.0])
    b = PIDDriver(1.0, 0.5, cycle=cyc).bind(plant)
    # v = 3 > r: raw = −2 + 0.5·z < 0 for z = 0 → clamped at 0, error −2 pushes down: dz = 0
    assert b.control(1.0, np.array([0.0]), np.array([3.0]))[0] == 0.0
    assert b.state_derivative(1.0, np.array([0.0]), np.array([3.0]))[0] == 0.0
    # v = 0.5 < r: raw > 0 inside the limits: integrate the error
    assert b.state_derivative(1.0, np.array([0.0]), np.array([0.5]))[0] == pytest.approx(0.5)
    # below the limit but the error pulls back up: integrate (recovery)
    assert b.state_derivative(1.0, np.array([-10.0]), np.array([0.5]))[0] == pytest.approx(0.5)


def test_derivative_term_uses_a_filtered_error_state():
    plant = first_order(5.0, 2.0)
    cyc = Cycle("c", t=[0.0, 10.0], v=[0.0, 10.0])
    b = PIDDriver(0.0, 0.0, kd=2.0, tf=0.5, cycle=cyc).bind(plant)
    assert b.n_states == 2
    z = np.array([0.0, 1.0])
    y = np.array([2.0])
    e = 5.0 - 2.0
    assert b.control(5.0, z, y)[0] == pytest.approx(2.0 * (e - 1.0) / 0.5)
    assert b.state_derivative(5.0, z, y)[1] == pytest.approx((e - 1.0) / 0.5)


def test_diagonal_pid_for_two_outputs_and_binding_errors():
    mod = two_channel()
    r1 = Cycle("r1", t=[0.0, 5.0], v=[1.0, 1.0])
    r2 = (np.array([0.0, 2.0, 5.0]), np.array([0.0, 2.0, 2.0]))
    drv = DiagonalPID([PIDDriver(2.0, 1.0, cycle=r1, output="y1", input="u2"),
                       PIDDriver(0.5, 0.2, cycle=r2, output="y2", input="u1", u_max=1.0)])
    b = drv.bind(mod)
    assert b.n_states == 2
    u = b.control(3.0, np.array([0.1, 0.2]), np.array([0.5, 1.0]))
    assert u[1] == pytest.approx(2.0 * 0.5 + 1.0 * 0.1)          # u2 from y1's PID
    assert u[0] == pytest.approx(min(0.5 * 1.0 + 0.2 * 0.2, 1.0))  # u1 from y2's PID
    assert np.array_equal(b.breakpoints(), [0.0, 2.0, 5.0])
    t = np.linspace(0, 5, 51)
    X, Z = _simulate(mod, b, t, np.zeros(2))
    assert X.shape == (2, 51) and np.all(np.isfinite(X))
    with pytest.raises(ValueError, match="no output 'speed'"):
        PIDDriver(1, 1, cycle=r1, output="speed").bind(first_order())
    with pytest.raises(ValueError, match="say which input"):
        PIDDriver(1, 1, cycle=r1, output="y1").bind(mod)
    with pytest.raises(ValueError, match="no PID moves input"):
        DiagonalPID([PIDDriver(1, 1, cycle=r1, output="y1", input="u2")]).bind(mod)
    with pytest.raises(ValueError, match="no reference cycle"):
        PIDDriver(1, 1).bind(first_order())
    with pytest.raises(ValueError, match="moved by two PIDs"):
        DiagonalPID([PIDDriver(1, 1, cycle=r1, output="y1", input="u2"),
                     PIDDriver(1, 1, cycle=r1, output="y2", input="u2")]).bind(mod)


def test_standin_simulate_drives_the_protocol():
    plant = first_order(5.0, 2.0)
    cyc = Cycle("c", t=[0.0, 10.0, 20.0], v=[0.0, 10.0, 10.0])
    res = plant.simulate(np.linspace(0, 20, 201), PIDDriver(2.0, 0.5, cycle=cyc))
    assert abs(res["v"][-1] - 10.0) < 0.5 and res.u.shape == (1, 201)
