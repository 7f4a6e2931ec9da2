"""Non-causal low-pass driver against scipy.signal and the analytic transfer function."""
import numpy as np
import pytest
from scipy import signal

from mdlsim.stdlib.cycles import Cycle, load_cycle
from mdlsim.stdlib.drivers import LowpassDriver


def _chain(n, tau):
    A = (-np.eye(n) + np.eye(n, k=-1)) / tau
    B = np.zeros((n, 1))
    B[0, 0] = 1 / tau
    return A, B


@pytest.mark.parametrize("n, tau", [(1, 1.5), (2, 2.0), (4, 0.7)])
def test_forward_backward_equals_scipy_lsim_twice(n, tau):
    c = Cycle("hill", t=[0, 20, 30, 60, 80, 120 + 60 * n * tau],
              v=[0, 0, 10, 10, 0, 0])
    h = 0.01
    t = np.arange(0.0, c.t[-1] + h / 2, h)
    R = LowpassDriver(tau, order=n).reference(c, t, n)
    A, B = _chain(n, tau)
    w = c.speed(t)
    # forward pass: states of 1/(τs+1)^n, first-order hold, from rest
    sys = signal.StateSpace(A, B, np.eye(n), np.zeros((n, 1)))
    xf = signal.lsim(sys, w, t, X0=np.zeros(n), interp=True)[2].reshape(t.size, n)
    yf = xf[:, -1]
    # backward pass on the reversed forward output, from the steady state at the end
    xb = signal.lsim(sys, yf[::-1], t, X0=np.full(n, yf[-1]), interp=True)[2].reshape(t.size, n)
    xb = xb[::-1]
    assert np.max(np.abs(R[0] - xb[:, -1])) < 1e-9
    # derivatives of the backward output y = e_nᵀ x in reversed time σ = −t:
    # d^k y/dσ^k = e_nᵀ A^k x for k < n, and e_nᵀ A^n x + e_nᵀ A^(n−1) B u for k = n
    en = np.zeros(n)
    en[-1] = 1
    for k in range(1, n + 1):
        Ak = np.linalg.matrix_power(A, k)
        dsig = xb @ (en @ Ak)
        if k == n:
            dsig = dsig + (en @ np.linalg.matrix_power(A, n - 1) @ B)[0] * yf
        assert np.max(np.abs(R[k] - (-1) ** k * dsig)) < 1e-8 * max(1.0, np.max(np.abs(dsig))), k


@pytest.mark.parametrize("n, tau, w", [(1, 2.0, 0.2), (3, 1.0, 0.5), (4, 2.0, 0.15)])
def test_sine_response_matches_the_transfer_function(n, tau, w):
    """Zero phase: the steady response to A sin(ωt) is A |F(jω)|² sin(ωt), |F|² = (1+τ²ω²)^−n;
    its k-th derivative A |F|² ω^k sin(ωt + kπ/2)."""
    A = 5.0
    tk = np.arange(0.0, 600.0 + 1e-9, 0.01)
    c = Cycle("sine", t=tk, v=20.0 + A * np.sin(w * tk))
    t = tk[(tk >= 250) & (tk <= 350)]
    R = LowpassDriver(tau, order=n).reference(c, t, n)
    gain = (1 + (tau * w) ** 2) ** (-n)
    for k in range(n + 1):
        ref = (20.0 if k == 0 else 0.0) + A * gain * w**k * np.sin(w * t + k * np.pi / 2)
        assert np.max(np.abs(R[k] - ref)) < 1e-4 * A * w**k, k


def test_order_rules_and_nonuniform_grid():
    nedc = load_cycle("NEDC")
    d = LowpassDriver(2.0)
    t = nedc.grid(0.01)
    R2 = d.reference(nedc, t, 2)       # relative degree 2 chosen from the request
    assert R2.shape == (3, t.size)
    R2b = LowpassDriver(2.0, order=2).reference(nedc, t, 2)
    assert np.array_equal(R2, R2b)
    with pytest.raises(ValueError, match="relative degree"):
        LowpassDriver(2.0, order=1).reference(nedc, t, 2)
    with pytest.raises(ValueError, match="tau must be a positive"):
        LowpassDriver(-1.0)
    # a non-uniform grid is served by interpolation from the uniform one
    tn = np.sort(np.concatenate([t[::7], [100.003, 555.555]]))
    tn = tn[(tn > 50) & (tn < 1100)]
    Rn = LowpassDriver(2.0, order=3).reference(nedc, np.concatenate([[0.0], tn, [1180.0]]), 2)[:, 1:-1]
    Ru = LowpassDriver(2.0, order=3).reference(nedc, nedc.grid(0.001), 2)
    ref = np.array([np.interp(tn, nedc.grid(0.001), row) for row in Ru])
    assert np.max(np.abs(Rn - ref)) < 1e-4


def test_lowpass_tracks_the_cycle_with_look_ahead():
    """Non-causal: the smoothed speed starts rising before the cycle does (Fig. 4.3)."""
    c = Cycle("step", t=[0, 50, 55, 100], v=[0, 0, 10, 10])
    t = np.arange(0.0, 100.0, 0.01)
    v = LowpassDriver(1.0, order=2).reference(c, t, 0)[0]
    assert v[np.searchsorted(t, 49.0)] > 1e-3
    # symmetric impulse response: the response to a ramp is point-symmetric about its middle
    mid = np.searchsorted(t, 52.5)
    for d in (100, 300, 500):
        assert v[mid + d] + v[mid - d] == pytest.approx(10.0, abs=1e-6)
