"""Implicit smoothing driver, eqs. (4.3)-(4.4), against independent references."""
import numpy as np
import pytest
import sympy as sp
from scipy.integrate import quad

from mdlsim.stdlib.cycles import Cycle, load_cycle
from mdlsim.stdlib.drivers import SmoothDriver


def _kernel_derivatives(a, rmax):
    """The test's own kernel: g and its derivatives from sympy, normalised by quad."""
    s = sp.Symbol("s", real=True)
    g = sp.exp(-a**2 / (a**2 - s**2))
    C = quad(sp.lambdify(s, g), -a, a, epsabs=1e-13, epsrel=1e-12)[0]
    fs = [sp.lambdify(s, sp.diff(g, s, r)) for r in range(rmax + 1)]
    return [(lambda x, f=f: f(x) / C if abs(x) < a else 0.0) for f in fs]


@pytest.fixture(scope="module")
def nedc():
    return load_cycle("NEDC")


def test_constant_cycle_passes_unchanged():
    c = Cycle("const", t=[0.0, 100.0], v=[12.5, 12.5])
    t = np.linspace(-10, 110, 1201)
    R = SmoothDriver(5).reference(c, t, 4)
    assert np.all(R[0] == 12.5)
    assert np.all(R[1:] == 0.0)


def test_derivatives_match_finite_differences_of_the_smoothed_signal(nedc):
    """Fourth-order central differences of v_d^(k) converge to v_d^(k+1) at rate h⁴
    (only the test differentiates)."""
    def errors(a, h):
        t = np.arange(0.0, 200.0 + h / 2, h)
        R = SmoothDriver(a).reference(nedc, t, 5)
        out = []
        for k in range(5):
            f = R[k]
            fd = (-f[4:] + 8 * f[3:-1] - 8 * f[1:-3] + f[:-4]) / (12 * h)
            scale = np.max(np.abs(R[k + 1]))
            assert scale > 0
            out.append(np.max(np.abs(fd - R[k + 1][2:-2])) / scale)
        return np.array(out)

    for a in (2.0, 5.0):
        coarse, fine = errors(a, 0.005), errors(a, 0.0025)
        assert np.all(coarse < 2e-4), coarse
        # h⁴ convergence (a ratio of 16), down to the rounding floor
        assert np.all((fine < coarse / 10) | (fine < 1e-9)), (coarse, fine)


def test_constant_stretches_longer_than_2a_reproduced_exactly(nedc):
    a = 5.0
    t = nedc.grid(0.01)
    R = SmoothDriver(a).reference(nedc, t, 4)
    vc = nedc.speed(t)
    # the constant stretches of NEDC longer than 2a, found from the breakpoints
    tk, vk = nedc.t, nedc.v
    seg = np.nonzero((np.diff(vk) == 0) & (np.diff(tk) > 2 * a))[0]
    # merge consecutive constant segments at the same speed (e.g. idle PM + K1)
    checked = 0
    for i in seg:
        t0, t1 = tk[i], tk[i + 1]
        while i > 0 and vk[i - 1] == vk[i]:
            i -= 1
            t0 = tk[i]
        inner = (t > t0 + a) & (t < t1 - a)
        assert np.max(np.abs(R[0][inner] - vc[inner])) <= 1e-12
        assert np.max(np.abs(R[1:, inner])) <= 1e-12
        checked += inner.sum()
    assert checked > 30000  # many stretches, including 15, 32, 35, 50, 70, 100, 120 km/h ones
    # inside a, next to a kink, the smoothing does act
    near = (t > 61 - a) & (t < 61 + a)
    assert np.max(np.abs(R[0][near] - vc[near])) > 1e-3


def test_matches_quadrature_of_the_convolution_with_the_piecewise_linear_cycle():
    rng = np.random.default_rng(3)
    tk = np.cumsum(rng.uniform(0.3, 2.0, 40))
    vk = rng.uniform(0, 20, 40)
    c = Cycle("random", t=tk, v=vk)
    a = 2.5
    G = _kernel_derivatives(a, 3)

    def vlin(tau):
        return np.interp(tau, tk, vk)

    t = np.array([tk[5] + 0.1, tk[12], 20.0, 31.7, tk[0] - 1.0, tk[-1] + 1.5])
    R = SmoothDriver(a).reference(c, t, 3)
    for j, tj in enumerate(t):
        pts = [p for p in tk if tj - a < p < tj + a]
        for r in range(4):
            # d^r/dt^r ∫ G(t − τ) v(τ) dτ = ∫ G^(r)(t − τ) v(τ) dτ
            ref = quad(lambda tau: G[r](tj - tau) * vlin(tau), tj - a, tj + a, points=pts,
                       limit=400, epsabs=1e-12, epsrel=1e-11)[0]
            assert R[r, j] == pytest.approx(ref, abs=1e-9 * max(1.0, abs(ref))), (tj, r)


def test_smooth_signal_derivatives_analytically():
    """A fine piecewise-linear sampling of a slow sine: the smoothed derivatives equal the
    convolution of the kernel with the sine's analytic derivatives (quad), up to the sampling."""
    A, w = 10.0, 0.3
    tk = np.arange(0.0, 100.0 + 1e-9, 0.02)
    c = Cycle("sine", t=tk, v=20.0 + A * np.sin(w * tk))
    a = 2.0
    G = _kernel_derivatives(a, 0)[0]
    dsin = [lambda x: np.sin(x), lambda x: np.cos(x), lambda x: -np.sin(x), lambda x: -np.cos(x),
            lambda x: np.sin(x)]
    t = np.array([20.0, 33.3, 50.0, 71.1])
    R = SmoothDriver(a).reference(c, t, 4)
    for j, tj in enumerate(t):
        for r in range(5):
            ref = (20.0 if r == 0 else 0.0) + A * w**r * quad(
                lambda tau: G(tj - tau) * dsin[r](w * tau), tj - a, tj + a, epsabs=1e-13)[0]
            # sampling error of the piecewise-linear trace: ~ h²/12 · w² relative
            assert R[r, j] == pytest.approx(ref, abs=1e-5 * A * w**r), (tj, r)


def test_unsorted_times_and_references_for_several_outputs(nedc):
    d = SmoothDriver(3)
    t = np.linspace(0, 200, 2001)
    perm = np.random.default_rng(0).permutation(t.size)
    R = d.reference(nedc, t, 2)
    Rp = d.reference(nedc, t[perm], 2)
    assert np.array_equal(Rp, R[:, perm])
    sig2 = (np.array([0.0, 50.0, 100.0, 200.0]), np.array([1.0, 1.0, 3.0, 3.0]))
    out = d.references({"lambda": nedc, "x_egr": sig2}, t, orders={"lambda": 1, "x_egr": 2})
    assert out["lambda"].shape == (2, t.size) and out["x_egr"].shape == (3, t.size)
    assert np.array_equal(out["lambda"], R[:2])
    # the x_egr reference: a ramp 1→3 over 50..100 s, smoothed only within a of the kinks
    far = (t > 53) & (t < 97)
    assert np.allclose(out["x_egr"][0][far], 1.0 + (t[far] - 50.0) / 25.0, atol=1e-12, rtol=0)
    assert np.allclose(out["x_egr"][1][far], 1.0 / 25.0, atol=1e-14, rtol=0)
    with pytest.raises(ValueError, match="a must be a positive"):
        SmoothDriver(0)
    with pytest.raises(ValueError, match="derivative order"):
        d.reference(nedc, t, -1)


def test_stencil_path_equals_pair_path(nedc):
    """A uniform grid holding every kink takes the shared-stencil path; the same times with one
    extra sample (no longer uniform) take the per-pair path: both give the same numbers."""
    t = nedc.grid(0.01)[:40001]
    d = SmoothDriver(3.0)
    fast = d.reference(nedc, t, 4)
    slow = d.reference(nedc, np.concatenate([t, [400.005]]), 4)[:, :-1]
    scale = np.max(np.abs(fast), axis=1, keepdims=True)
    assert np.max(np.abs(fast - slow) / scale) < 1e-12  # rounding of the grid times
    # a kink at 61 s lies on the grid: the slope there is the right-hand one on both paths
    j = np.searchsorted(t, 61.0)
    assert t[j] == 61.0 and fast[1, j] == slow[1, j]


def test_kernel_tables_file_is_rebuilt_when_missing_or_broken(tmp_path, monkeypatch):
    """The antiderivative tables come from their file when it is there (the same numbers as
    building them), and are built (and the file written again) when it is missing or broken."""
    from mdlsim.stdlib import drivers as D
    path = tmp_path / "bump_tables.npz"
    monkeypatch.setattr(D, "_TABLES_FILE", path)
    u = np.linspace(-1.0, 1.0, 2001)
    i0, F1, F2 = D._build_antiderivative_tables()
    for content in (None, b"not an npz file"):
        if content is not None:
            path.write_bytes(content)
        D._antiderivative_tables.cache_clear()
        j0, G1, G2 = D._antiderivative_tables()
        assert j0 == i0 and np.array_equal(G1(u), F1(u)) and np.array_equal(G2(u), F2(u))
        assert path.is_file() and path.stat().st_size > 1000
    D._antiderivative_tables.cache_clear()
    j0, G1, G2 = D._antiderivative_tables()              # now from the file
    assert j0 == i0 and np.array_equal(G2(u), F2(u))
    D._antiderivative_tables.cache_clear()
