"""Driver models (thesis chapter 4): smoothing drivers for inverse runs, a PID driver for forward runs.

Inverse simulation (eqs. 3.9, 4.2–4.4) needs the desired output and its derivatives up to the
relative degree r: ``driver.reference(cycle, t, order) -> ndarray (order + 1, len(t))`` holding
v_d, v_d′, …, v_d⁽ᵒʳᵈᵉʳ⁾. Two such drivers:

- :class:`SmoothDriver` ``(a)``: the implicit driver of eqs. (4.3)–(4.4), convolution with the C∞
  compact bump kernel g(t) = exp(−a²/(a²−t²)) for |t| < a, else 0, normalised by C = ∫g.
- :class:`LowpassDriver` ``(tau, order=None)``: the non-causal linear low-pass driver of
  section 4.2: the filter 1/(τs+1)ⁿ run forward and then backward in time (zero phase).

Several outputs (the diesel case) take one reference each: ``driver.references({"lambda": sig1,
"x_egr": sig2}, t, orders={"lambda": 1, "x_egr": 1}) -> {name: ndarray (r+1, n)}``, where a signal
is a :class:`~mdlsim.stdlib.cycles.Cycle` or a piecewise-linear ``(t, values)`` pair.

Forward simulation: the PID driver of eq. (4.1), :class:`PIDDriver`, and :class:`DiagonalPID`
(one PID per output/input pair, for several outputs). A forward ``simulate`` integrates the
driver's own states together with the plant through this protocol::

    driver.bind(module)            # once: reads module.INPUTS, module.OUTPUTS, module.INPUT_LIMITS
                                   # (dict input name -> (min or None, max or None)); returns a bound driver
    bound.n_states : int           # number of driver states z (PID: 1, the error integral)
    bound.initial_state() -> ndarray (n_states,)
    bound.control(t, z, y) -> ndarray (n_inputs,)        # u from time, driver state, plant outputs y (n_outputs,)
    bound.state_derivative(t, z, y) -> ndarray (n_states,)
    bound.breakpoints() -> ndarray of times where the reference has kinks or jumps (solver should stop there)

(``control`` and ``state_derivative`` also accept a whole trajectory: ``t`` of shape ``(n,)``,
``z`` of shape ``(n_states, n)``, ``y`` of shape ``(n_outputs, n)``.) A PID with ``kd != 0`` has a
second state, a first-order filter of the error (time constant ``tf``), whose output gives the
derivative term. Anti-windup is by **conditional integration** (clamping): the integral stops
while the unsaturated control is beyond a limit and the error would push it further out.

Command-line specs: :func:`parse_driver` (``"smooth:a=5"``, ``"lowpass:tau=2,order=4"``,
``"pid:kp=8e-5,ki=1e-6,kd=0"``).
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from functools import lru_cache

import numpy as np
from scipy.interpolate import BPoly, CubicHermiteSpline, PPoly
from scipy.special import comb

from .common import PIDLoop
from .cycles import as_signal

__all__ = ["SmoothDriver", "LowpassDriver", "PIDDriver", "DiagonalPID", "BoundPID",
           "parse_driver", "bump_kernel"]

# ----------------------------------------------------------------------------------------------
# The bump kernel (4.4) and its analytic derivatives and antiderivatives
# ----------------------------------------------------------------------------------------------
_W_MAX = 700.0  # exp(-w) underflows past here: the kernel and all its derivatives are 0 to double


@lru_cache(maxsize=None)
def _h_polynomial(m: int) -> np.polynomial.Polynomial:
    """Q_m with dᵐ/duᵐ h(u) = Q_m(u) (1 − u²)^(−2m) h(u), h(u) = exp(−1/(1 − u²)) (eq. 4.4).

    From h′ = −2u (1 − u²)^(−2) h: Q_0 = 1 and Q_(m+1) = Q_m′ D² + (4 m u D − 2u) Q_m, D = 1 − u².
    """
    P = np.polynomial.Polynomial
    if m == 0:
        return P([1.0])
    q = _h_polynomial(m - 1)
    k = m - 1
    D = P([1.0, 0.0, -1.0])
    u = P([0.0, 1.0])
    return q.deriv() * D * D + (4 * k * u * D - 2 * u) * q


@lru_cache(maxsize=None)
def _h_derivative(m: int):
    """Numpy function of u for dᵐ/duᵐ exp(−1/(1−u²)), analytic (eq. 4.4); 0 outside |u| < 1."""
    q = _h_polynomial(m)

    def h_m(x):
        x = np.asarray(x, dtype=float)
        out = np.zeros_like(x)
        one_minus = 1.0 - x * x
        inside = one_minus * _W_MAX > 1.0
        if np.any(inside):
            xi = x[inside]
            d = one_minus[inside]
            out[inside] = q(xi) * d ** (-2.0 * m) * np.exp(-1.0 / d)
        return out

    return h_m


def _gauss_legendre(f, lo, hi, n=16):
    """∫ f over each interval [lo_i, hi_i] (vectorised Gauss–Legendre, n nodes)."""
    x, w = np.polynomial.legendre.leggauss(n)
    mid, half = 0.5 * (hi + lo), 0.5 * (hi - lo)
    nodes = mid[:, None] + half[:, None] * x[None, :]
    return half * (f(nodes) @ w)


#: the tables' file in ``stdlib/__pycache__`` (building them takes 0.3 s, most of a first
#: inverse run in a process); the name changes with what they are built from
_TABLES_FILE = Path(__file__).parent / "__pycache__" / "bump_tables.v1-801.npz"


@lru_cache(maxsize=None)
def _antiderivative_tables():
    """Quintic/septic Hermite tables of F1(u) = ∫₋₁ᵘ h / I0 and F2(u) = ∫₋₁ᵘ F1 on [−1, 1],
    built once (``_build_antiderivative_tables``) and kept in ``_TABLES_FILE`` (written
    atomically; a read-only or broken file only means building them again)."""
    try:
        with np.load(_TABLES_FILE) as z:
            return float(z["i0"]), PPoly(z["c1"], z["x"]), PPoly(z["c2"], z["x"])
    except (OSError, KeyError, ValueError):
        pass
    i0, F1, F2 = _build_antiderivative_tables()
    try:
        _TABLES_FILE.parent.mkdir(exist_ok=True)
        tmp = _TABLES_FILE.with_name(f"{_TABLES_FILE.name}.{os.getpid()}.tmp")
        with open(tmp, "wb") as fh:
            np.savez(fh, i0=i0, c1=F1.c, c2=F2.c, x=F1.x)
        os.replace(tmp, _TABLES_FILE)
    except OSError:
        pass
    return i0, F1, F2


def _build_antiderivative_tables():
    """Node values come from Gauss–Legendre quadrature of h and u·h on every node interval (to
    rounding), the node derivatives from the analytic h, h′, h″: the tables are exact to ~2e-14.
    """
    h0, h1, h2 = _h_derivative(0), _h_derivative(1), _h_derivative(2)
    nodes = np.linspace(-1.0, 1.0, 801)
    lo, hi = nodes[:-1], nodes[1:]
    cum0 = np.concatenate([[0.0], np.cumsum(_gauss_legendre(h0, lo, hi))])
    cum1 = np.concatenate([[0.0], np.cumsum(_gauss_legendre(lambda x: x * h0(x), lo, hi))])
    i0 = cum0[-1]
    # symmetrise: F1(u) + F1(−u) = 1 and ∫₋₁ᵘ w h(w) dw is even in u
    f1 = 0.5 * (cum0 + i0 - cum0[::-1]) / i0
    m1 = 0.5 * (cum1 + cum1[::-1]) / i0
    f2 = nodes * f1 - m1
    d0, d1, d2 = h0(nodes) / i0, h1(nodes) / i0, h2(nodes) / i0
    # Hermite data → Bernstein form → power form (PPoly evaluates ~20× faster; ~1e-14 error)
    F1 = PPoly.from_bernstein_basis(BPoly.from_derivatives(nodes, np.stack([f1, d0, d1, d2], axis=1)))
    F2 = PPoly.from_bernstein_basis(BPoly.from_derivatives(nodes, np.stack([f2, f1, d0, d1], axis=1)))
    return i0, F1, F2


def bump_kernel(s, a: float, m: int = 0) -> np.ndarray:
    """The normalised kernel g(s)/C of eq. (4.4) (C = ∫g), or its m-th derivative (analytic)."""
    i0 = _antiderivative_tables()[0]
    s = np.asarray(s, dtype=float)
    return _h_derivative(m)(s / a) / (a ** (m + 1) * i0)


def _unit_step(x):
    return (x >= 0).astype(float)


# ----------------------------------------------------------------------------------------------
# Smoothing driver (4.3)-(4.4)
# ----------------------------------------------------------------------------------------------
def _kinks(tk: np.ndarray, vk: np.ndarray):
    """Breakpoints where the slope changes and the jumps Δs of the slope (the cycle held constant
    before and after): v_c″ = Σ Δs_k δ(t − t_k)."""
    slopes = np.concatenate([[0.0], np.diff(vk) / np.diff(tk), [0.0]])
    ds = np.diff(slopes)
    keep = ds != 0
    return tk[keep], ds[keep]


def _aligned_grid(t: np.ndarray, kt: np.ndarray):
    """``(h, kink sample indices)`` when t is uniform and every kink lies on t's lattice."""
    if t.size < 2 or kt.size == 0:
        return None
    h = (t[-1] - t[0]) / (t.size - 1)
    if not h > 0 or np.max(np.abs(np.diff(t) - h)) > 1e-9 * h:
        return None
    pos = (kt - t[0]) / h
    jk = np.rint(pos)
    if np.max(np.abs(pos - jk)) > 1e-7:
        return None
    return h, jk.astype(np.int64)


@lru_cache(maxsize=64)
def _stencils(order: int, a: float, h: float):
    """The kernel terms of orders 0..order on the 2a/h + 1 samples around a kink (a uniform grid
    of step h), computed once per (order, a, h): smoothing a cycle again on the same grid (an
    optimisation loop's run_cycle calls) reuses them."""
    M = int(math.floor(a / h * (1 + 1e-12)))
    m = np.arange(-M, M + 1)
    stencils = tuple(np.asarray(st, dtype=float) for st in SmoothDriver._terms(m * h / a, order, a, np.ones(m.size)))
    for st in stencils:
        st.setflags(write=False)
    m.setflags(write=False)
    return m, stencils


#: (sample, kink) pairs scattered at once at least: temporaries of this size stay in the caches
#: and in the allocator's pool (the whole cycle at once, 60,000 pairs on FTP75's 0.1-s grid, pays
#: for fresh pages on every call)
PAIRS_PER_CHUNK = 8192


#: (sample, kink) pairs scattered at once at most (a memory bound; cycles have far fewer kinks)
MAX_PAIRS = 2_000_000


def _kink_chunks(jk: np.ndarray, half: int, pairs: int):
    """``(start, stop)`` of runs of consecutive kinks, each cut where the next kink is more than
    2·``half`` samples away (so that no sample is within ``half`` of kinks of two runs) once the run
    holds ``pairs`` / (2·``half`` + 1) kinks, and anywhere at ``MAX_PAIRS``."""
    width = 2 * half + 1
    per, most = max(1, pairs // width), max(1, MAX_PAIRS // width)
    if jk.size <= per:
        yield 0, jk.size
        return
    start = 0
    for cut in np.nonzero(np.diff(jk) > 2 * half)[0] + 1:
        while cut - start > most:
            yield start, start + most
            start += most
        if cut - start >= per:
            yield start, int(cut)
            start = int(cut)
    while start < jk.size:
        yield start, min(jk.size, start + most)
        start += most


def _scatter_kinks(out, m, stencils, jk, ds, pairs: int = PAIRS_PER_CHUNK):
    """``out[r] += Σ_k Δs_k stencil_r(· − j_k)``: each order's stencil scattered to the samples
    around each kink, in runs of kinks (:func:`_kink_chunks`) of which no two reach the same
    sample, so every sample sums its kinks' terms in their order, whatever the runs."""
    n, half = out.shape[1], int(m[-1])
    for start, stop in _kink_chunks(jk, half, pairs):
        lo = max(0, int(jk[start]) - half)
        hi = min(n, int(jk[stop - 1]) + half + 1)
        if hi <= lo:
            continue
        idx = jk[start:stop, None] + m[None, :] - lo
        ok = (idx >= 0) & (idx < hi - lo)
        inside = bool(ok.all())
        flat = idx.ravel() if inside else idx[ok]
        w = ds[start:stop, None]
        for r, st in enumerate(stencils):
            wts = w * st[None, :]
            out[r, lo:hi] += np.bincount(flat, weights=wts.ravel() if inside else wts[ok], minlength=hi - lo)


class _ReferenceMixin:
    def references(self, signals: dict, t, orders: dict | None = None) -> dict:
        """One reference per output: ``{name: signal}`` → ``{name: ndarray (r+1, n)}``."""
        orders = orders or {}
        unknown = set(orders) - set(signals)
        if unknown:
            raise ValueError(f"orders given for outputs without a reference: {sorted(unknown)}")
        return {name: self.reference(sig, t, int(orders.get(name, 0)))
                for name, sig in signals.items()}


@dataclass(frozen=True)
class SmoothDriver(_ReferenceMixin):
    """Implicit driver, eqs. (4.3)–(4.4): v_d = (g/C) * v_c with the compact C∞ bump kernel.

    ``a`` (s) is the tracking time constant (half the kernel's support). The cycle is piecewise
    linear, so v_c″ is a sum of Dirac impulses Δs_k δ(t − t_k) at its kinks and

        v_d(t)      = v_c(t)  + Σ Δs_k E0(t − t_k),      E0 = G⁽⁻²⁾ − ramp,
        v_d′(t)     = v_c′(t) + Σ Δs_k E1(t − t_k),      E1 = G⁽⁻¹⁾ − step,
        v_d⁽ʳ⁾(t)   =           Σ Δs_k G⁽ʳ⁻²⁾(t − t_k)  (r ≥ 2),

    with G = g/C, its analytic derivatives G⁽ᵐ⁾ (a polynomial recurrence) and its first two antiderivatives
    G⁽⁻¹⁾, G⁽⁻²⁾ (tabulated to rounding). E0, E1 and G⁽ᵐ⁾ vanish for |t − t_k| ≥ a, so only
    samples within ``a`` of a kink are touched and any stretch farther than ``a`` from every kink
    (a constant stretch longer than 2a, minus a at each end) is reproduced exactly. No numerical
    differentiation anywhere. On a uniform grid holding every kink (a 1-s cycle on a 0.01-s
    grid), the kernel terms are evaluated once on a 2a/h-point stencil shared by all kinks;
    otherwise per (sample, kink) pair.
    """

    a: float
    max_pairs: int = MAX_PAIRS  # memory bound: (sample, kink) pairs evaluated at once

    def __post_init__(self):
        if not (isinstance(self.a, (int, float)) and math.isfinite(self.a) and self.a > 0):
            raise ValueError(f"SmoothDriver: a must be a positive number of seconds, got {self.a!r}")

    def reference(self, cycle, t, order: int = 0) -> np.ndarray:
        """v_d and its derivatives up to ``order`` at times ``t``: shape ``(order + 1, len(t))``."""
        order = _check_order(order)
        tk, vk = as_signal(cycle)
        t = np.asarray(t, dtype=float)
        if t.ndim != 1:
            raise ValueError("t must be a 1-D array of times")
        perm = None
        if np.any(np.diff(t) < 0):
            perm = np.argsort(t, kind="stable")
            t = t[perm]
        n = t.size
        out = np.zeros((order + 1, n))
        out[0] = np.interp(t, tk, vk)
        slopes = np.concatenate([[0.0], np.diff(vk) / np.diff(tk), [0.0]])
        a = float(self.a)
        kt, ds = _kinks(tk, vk)
        grid = _aligned_grid(t, kt)
        if grid is not None:
            h, jk = grid
            if order >= 1:  # slope right-continuous at the kinks, by sample index
                # (the number of breakpoints at or before each sample: a running count)
                jb = np.clip(np.rint((tk - t[0]) / h), 0, n).astype(np.int64)
                out[1] = slopes[np.cumsum(np.bincount(jb, minlength=n + 1)[:n])]
            self._add_aligned(out, order, a, h, jk, ds)
        else:
            if order >= 1:
                out[1] = slopes[np.searchsorted(tk, t, side="right")]
            self._add_pairs(out, order, a, t, kt, ds)
        if perm is not None:
            inv = np.empty_like(perm)
            inv[perm] = np.arange(perm.size)
            out = out[:, inv]
        return out

    @staticmethod
    def _terms(u, order, a, ds):
        """Weights of the kink impulses on samples at u = (t − t_k)/a, orders 0..order."""
        i0, F1, F2 = _antiderivative_tables()
        yield ds * a * (F2(u) - np.maximum(u, 0.0))
        if order >= 1:
            yield ds * (F1(u) - _unit_step(u))
        for r in range(2, order + 1):
            yield ds * (_h_derivative(r - 2)(u) / (a ** (r - 1) * i0))

    def _add_pairs(self, out, order, a, t, kt, ds):
        """General times: every (sample, kink) pair with |t − t_k| < a, in bounded chunks."""
        n = t.size
        lo = np.searchsorted(t, kt - a, side="right")
        hi = np.searchsorted(t, kt + a, side="left")
        counts = hi - lo
        csum = np.cumsum(counts)
        start = 0
        while start < kt.size:
            base = csum[start - 1] if start else 0
            stop = max(start + 1, int(np.searchsorted(csum, base + self.max_pairs, side="right")))
            cnt = counts[start:stop]
            total = int(cnt.sum())
            if total:
                offs = np.repeat(np.cumsum(cnt) - cnt, cnt)
                idx = np.arange(total) - offs + np.repeat(lo[start:stop], cnt)
                k = np.repeat(np.arange(start, stop), cnt)
                u = (t[idx] - kt[k]) / a
                for r, wts in enumerate(self._terms(u, order, a, ds[k])):
                    out[r] += np.bincount(idx, weights=wts, minlength=n)
            start = stop

    @staticmethod
    def _add_aligned(out, order, a, h, jk, ds):
        """Uniform grid with every kink on a sample: one stencil of the kernel terms per order
        (evaluated once on 2a/h + 1 points) for all kinks, scattered to the samples around each
        (:func:`_scatter_kinks`): the convolution of the kink impulses with the stencil, over the
        kinks only."""
        m, stencils = _stencils(order, a, h)
        _scatter_kinks(out, m, stencils, jk, ds)

    def spec(self) -> str:
        return f"smooth:a={self.a:g}"


# ----------------------------------------------------------------------------------------------
# Non-causal low-pass driver
# ----------------------------------------------------------------------------------------------
@lru_cache(maxsize=64)
def _chain_foh(n: int, tau: float, h: float):
    """Exact first-order-hold discretisation of the chain of n lags 1/(τs+1) over a step h:
    x[k+1] = Φ x[k] + Γ0 w[k] + Γ1 w[k+1] (Φ lower triangular, diagonal e^(−h/τ))."""
    A = (-np.eye(n) + np.eye(n, k=-1)) / tau
    B = np.zeros((n, 1))
    B[0, 0] = 1.0 / tau
    M = np.zeros((n + 2, n + 2))
    M[:n, :n] = A * h
    M[:n, n:n + 1] = B * h
    M[n, n + 1] = 1.0
    from scipy import linalg   # the low-pass driver only: importing scipy.signal/linalg costs ~1 s

    E = linalg.expm(M)
    phi, g1, g2 = E[:n, :n], E[:n, n], E[:n, n + 1]
    return phi, g1 - g2, g2


def _run_chain(w: np.ndarray, n: int, tau: float, h: float) -> np.ndarray:
    """States (n, K) of the chain driven by w (K samples, step h), starting in steady state w[0].

    Φ is lower triangular with a constant diagonal ρ, so stage j obeys the scalar recursion
    x_j[k+1] = ρ x_j[k] + f_j[k] with f_j known from the stages before it: one scipy lfilter
    per stage (no Python loop over samples), exact for the discretised filter.
    """
    phi, g0, g1 = _chain_foh(n, tau, h)
    rho = phi[0, 0]
    K = w.size
    x = np.empty((n, K))
    for j in range(n):
        f = g0[j] * w[:-1] + g1[j] * w[1:]
        if j:
            f = f + phi[j, :j] @ x[:j, :-1]
        x[j, 0] = w[0]
        from scipy import signal

        x[j, 1:] = signal.lfilter([1.0], [1.0, -rho], f, zi=[rho * w[0]])[0]
    return x


@dataclass(frozen=True)
class LowpassDriver(_ReferenceMixin):
    """Non-causal linear low-pass driver (section 4.2): F(s) = 1/(τs+1)ⁿ forward, then backward.

    Zero phase (overall |F(jω)|² = 1/(1+τ²ω²)ⁿ, no overshoot, relative degree 2n). ``order`` is n
    (default: the requested derivative order r, at least 1; it must be ≥ r). The derivatives are
    read from the backward filter's states and its input (chain states x_i, x_0 = input):
    D^k x_n = τ^−k Σ_j C(k, j)(−1)^(k−j) x_(n−j), exact for the discretised filter.

    Discretisation: exact first-order hold (matrix exponential) on a uniform grid: exact for the
    cycle when its breakpoints lie on the grid (e.g. 1-s cycles on a 0.01-s grid starting at an
    integer time); the backward pass holds the forward output linearly between samples. The runs
    start in steady state, the backward one ``30·n·τ`` after the end of the grid so that the
    forward output has settled. A non-uniform ``t`` is served from a uniform grid of its smallest
    step, by cubic Hermite interpolation with the next derivative.
    """

    tau: float
    order: int | None = None

    def __post_init__(self):
        if not (isinstance(self.tau, (int, float)) and math.isfinite(self.tau) and self.tau > 0):
            raise ValueError(f"LowpassDriver: tau must be a positive number of seconds, got {self.tau!r}")
        if self.order is not None and (not isinstance(self.order, (int, np.integer)) or self.order < 1):
            raise ValueError(f"LowpassDriver: order must be an integer >= 1, got {self.order!r}")

    def reference(self, cycle, t, order: int = 0) -> np.ndarray:
        """v_d and its derivatives up to ``order`` at times ``t``: shape ``(order + 1, len(t))``."""
        order = _check_order(order)
        n = self.order if self.order is not None else max(order, 1)
        if n < order:
            raise ValueError(f"LowpassDriver: filter order {n} < requested derivative order {order} "
                             "(the filter's relative degree must be at least r)")
        tk, vk = as_signal(cycle)
        t = np.asarray(t, dtype=float)
        if t.ndim != 1 or t.size < 2:
            raise ValueError("t must be a 1-D array of at least two times")
        steps = np.diff(t)
        if np.any(steps <= 0):
            raise ValueError("LowpassDriver: t must increase strictly")
        h = float(steps.min())
        uniform = np.allclose(steps, h, rtol=1e-9, atol=0.0)
        tau = float(self.tau)
        pad_back = 30.0 * n * tau
        pad_front = min(pad_back, max(0.0, t[0] - tk[0]))  # before tk[0] the cycle is constant
        m0 = int(math.ceil(pad_front / h - 1e-9))
        if uniform:
            m1 = int(math.ceil(pad_back / h))
            grid = t[0] + h * np.arange(-m0, t.size + m1)
        else:
            count = int(math.ceil((t[-1] - t[0]) / h - 1e-9))
            if count > 20_000_000:
                raise ValueError("LowpassDriver: the smallest step of t is too small for its span")
            m1 = int(math.ceil(pad_back / h))
            grid = t[0] + h * np.arange(-m0, count + 1 + m1)
        w = np.interp(grid, tk, vk)
        fwd = _run_chain(w, n, tau, h)[-1]
        back = _run_chain(fwd[::-1], n, tau, h)[:, ::-1]
        states = np.vstack([fwd[None, :], back])  # x_0 (input of the backward pass), x_1..x_n
        top = min(n, order + (0 if uniform else 1))
        derivs = np.empty((top + 1, grid.size))
        for k in range(top + 1):
            j = np.arange(k + 1)
            coef = comb(k, j) * (-1.0) ** (k - j)
            derivs[k] = (-1.0) ** k * tau ** (-k) * (coef @ states[n - j])
        if uniform:
            return derivs[:order + 1, m0:m0 + t.size]
        out = np.empty((order + 1, t.size))
        for k in range(order + 1):
            if k + 1 <= top:
                out[k] = CubicHermiteSpline(grid, derivs[k], derivs[k + 1])(t)
            else:
                out[k] = np.interp(t, grid, derivs[k])
        return out

    def spec(self) -> str:
        return f"lowpass:tau={self.tau:g}" + (f",order={self.order}" if self.order else "")


def _check_order(order) -> int:
    if not isinstance(order, (int, np.integer)) or order < 0:
        raise ValueError(f"derivative order must be an integer >= 0, got {order!r}")
    return int(order)


# ----------------------------------------------------------------------------------------------
# Forward PID driver (4.1)
# ----------------------------------------------------------------------------------------------
def _limits_of(module, name: str, lo, hi):
    lim = dict(getattr(module, "INPUT_LIMITS", {}) or {}).get(name, (None, None))
    lo = lim[0] if lo is None else lo
    hi = lim[1] if hi is None else hi
    return (-np.inf if lo is None else float(lo)), (np.inf if hi is None else float(hi))


@dataclass(frozen=True)
class PIDDriver:
    """Forward PID driver, eq. (4.1): u = Kp·e + Ki·∫e + Kd·de/dt, e = v_c − y, saturated.

    ``cycle`` is the reference (a Cycle or a ``(t, values)`` pair; the unsmoothed cycle), ``output``
    the tracked plant output, ``input`` the plant input it moves (default: the module's only input).
    Limits ``u_min``/``u_max`` override ``module.INPUT_LIMITS``. Anti-windup: conditional
    integration. The derivative term uses a first-order filtered error, time constant ``tf`` (s).
    ``z0`` is the initial error integral.
    """

    kp: float
    ki: float
    kd: float = 0.0
    cycle: object = None
    output: str = "v"
    input: str | None = None
    u_min: float | None = None
    u_max: float | None = None
    tf: float = 0.1
    z0: float = 0.0

    def __post_init__(self):
        for key in ("kp", "ki", "kd", "tf", "z0"):
            val = getattr(self, key)
            if not (isinstance(val, (int, float, np.floating)) and math.isfinite(val)):
                raise ValueError(f"PIDDriver: {key} must be a finite number, got {val!r}")
        if self.kd and not self.tf > 0:
            raise ValueError("PIDDriver: tf must be positive when kd != 0")
        if self.u_min is not None and self.u_max is not None and self.u_min > self.u_max:
            raise ValueError(f"PIDDriver: u_min {self.u_min} > u_max {self.u_max}")

    def with_cycle(self, cycle) -> "PIDDriver":
        return replace(self, cycle=cycle)

    def bind(self, module) -> "BoundPID":
        return DiagonalPID([self]).bind(module)

    def spec(self) -> str:
        return f"pid:kp={self.kp:g},ki={self.ki:g},kd={self.kd:g}"


@dataclass(frozen=True)
class DiagonalPID:
    """One :class:`PIDDriver` per output/input pair (a diagonal pairing given by the user)."""

    pids: tuple = field(default_factory=tuple)

    def __init__(self, pids):
        object.__setattr__(self, "pids", tuple(pids))
        if not self.pids:
            raise ValueError("DiagonalPID needs at least one PIDDriver")

    def with_cycle(self, cycle) -> "DiagonalPID":
        return DiagonalPID([p.with_cycle(cycle) for p in self.pids])

    def bind(self, module) -> "BoundPID":
        inputs = tuple(module.INPUTS)
        outputs = tuple(module.OUTPUTS)
        used: dict[str, str] = {}
        rows = []
        for pid in self.pids:
            if pid.cycle is None:
                raise ValueError(f"PID driver for output {pid.output!r} has no reference cycle "
                                 "(give cycle=... or use .with_cycle(cycle))")
            if pid.output not in outputs:
                raise ValueError(f"PID driver: the model has no output {pid.output!r} "
                                 f"(outputs: {', '.join(outputs) or 'none'})")
            name = pid.input
            if name is None:
                if len(inputs) != 1 or len(self.pids) != 1:
                    raise ValueError("PID driver: say which input it moves (input=...); the model "
                                     f"has inputs {', '.join(inputs) or 'none'}")
                name = inputs[0]
            if name not in inputs:
                raise ValueError(f"PID driver: the model has no input {name!r} "
                                 f"(inputs: {', '.join(inputs) or 'none'})")
            if name in used:
                raise ValueError(f"PID driver: input {name!r} is moved by two PIDs "
                                 f"(outputs {used[name]!r} and {pid.output!r})")
            used[name] = pid.output
            lo, hi = _limits_of(module, name, pid.u_min, pid.u_max)
            rows.append((pid, outputs.index(pid.output), inputs.index(name), lo, hi))
        missing = [u for u in inputs if u not in used]
        if missing:
            raise ValueError(f"PID driver: no PID moves input(s) {', '.join(missing)}")
        return BoundPID(rows, len(inputs))


class BoundPID:
    """A PID driver bound to a module (the forward-driver protocol in the module docstring)."""

    def __init__(self, rows, n_inputs: int):
        self._rows = []
        offset = 0
        for pid, yi, ui, lo, hi in rows:
            tk, vk = as_signal(pid.cycle)
            n = 2 if pid.kd else 1
            self._rows.append((pid, yi, ui, lo, hi, tk, vk, offset))
            offset += n
        self.n_states = offset
        self.n_inputs = n_inputs
        self.inputs_limits = [(r[2], r[3], r[4]) for r in self._rows]

    def initial_state(self) -> np.ndarray:
        z = np.zeros(self.n_states)
        for pid, *_, off in self._rows:
            z[off] = pid.z0
        return z

    def _terms(self, row, t, z, y):
        pid, yi, ui, lo, hi, tk, vk, off = row
        e = np.interp(t, tk, vk) - np.asarray(y)[yi]
        raw = pid.kp * e + pid.ki * np.asarray(z)[off]
        if pid.kd:
            raw = raw + pid.kd * (e - np.asarray(z)[off + 1]) / pid.tf
        return e, raw

    def control(self, t, z, y) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        u = np.zeros((self.n_inputs,) + t.shape)
        for row in self._rows:
            _, raw = self._terms(row, t, z, y)
            u[row[2]] = np.clip(raw, row[3], row[4])
        return u

    def state_derivative(self, t, z, y) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        dz = np.zeros((self.n_states,) + t.shape)
        for row in self._rows:
            pid, _, _, lo, hi, _, _, off = row
            e, raw = self._terms(row, t, z, y)
            push = pid.ki * e
            clamp = ((raw > hi) & (push > 0)) | ((raw < lo) & (push < 0))
            dz[off] = np.where(clamp, 0.0, e)
            if pid.kd:
                dz[off + 1] = (e - np.asarray(z)[off + 1]) / pid.tf
        return dz

    def breakpoints(self) -> np.ndarray:
        return np.unique(np.concatenate([r[5] for r in self._rows]))

    @property
    def pid_loops(self) -> tuple[PIDLoop, ...]:
        """The loops as the compiled integrator runs them (the same law as :meth:`control` and
        :meth:`state_derivative`)."""
        return tuple(PIDLoop(kp=pid.kp, ki=pid.ki, kd=pid.kd, tf=pid.tf, u_min=lo, u_max=hi, output=yi, input=ui,
                             state=off, reference_t=tk, reference_v=vk)
                     for pid, yi, ui, lo, hi, tk, vk, off in self._rows)


# ----------------------------------------------------------------------------------------------
# Command-line specs
# ----------------------------------------------------------------------------------------------
_SPECS = {
    "smooth": ({"a"}, {"a"}),
    "lowpass": ({"tau"}, {"tau", "order"}),
    "pid": ({"kp", "ki"}, {"kp", "ki", "kd", "tf", "u_min", "u_max", "output", "input"}),
}


def parse_driver(spec: str):
    """``"smooth:a=5"``, ``"lowpass:tau=2[,order=4]"``, ``"pid:kp=8e-5,ki=1e-6[,kd=0,...]"`` → driver.

    A PID parsed here has no cycle yet: give it one with ``.with_cycle(cycle)``.
    """
    kind, values = _spec_values(spec)

    def num(key, positive=False):
        try:
            x = float(values[key])
        except ValueError:
            raise ValueError(f"driver spec {spec!r}: {key}={values[key]!r} is not a number") from None
        if not math.isfinite(x) or (positive and x <= 0):
            raise ValueError(f"driver spec {spec!r}: {key}={values[key]!r} must be "
                             f"{'a positive' if positive else 'a finite'} number")
        return x

    if kind == "smooth":
        return SmoothDriver(a=num("a", positive=True))
    if kind == "lowpass":
        order = _order(spec, values)
        return LowpassDriver(tau=num("tau", positive=True), order=order)
    kw = {k: num(k) for k in ("kp", "ki", "kd", "u_min", "u_max") if k in values}
    if "tf" in values:
        kw["tf"] = num("tf", positive=True)
    for k in ("output", "input"):
        if k in values:
            kw[k] = values[k]
    return PIDDriver(**kw)


def _spec_values(spec: str) -> tuple[str, dict[str, str]]:
    """``(kind, key → value text)`` of a driver spec, every key allowed for the kind, the required
    ones given, none twice."""
    if not isinstance(spec, str) or not spec.strip():
        raise ValueError("empty driver spec (expected e.g. smooth:a=5, lowpass:tau=2, "
                         "pid:kp=8e-5,ki=1e-6,kd=0)")
    kind, _, rest = spec.strip().partition(":")
    kind = kind.strip().lower()
    if kind not in _SPECS:
        raise ValueError(f"unknown driver {kind!r} in {spec!r} (known: smooth, lowpass, pid)")
    required, allowed = _SPECS[kind]
    values: dict[str, str] = {}
    for item in filter(None, (p.strip() for p in rest.split(","))):
        key, eq, val = item.partition("=")
        key, val = key.strip().lower(), val.strip()
        if not eq or not val:
            raise ValueError(f"driver spec {spec!r}: {item!r} is not key=value")
        if key not in allowed:
            raise ValueError(f"driver spec {spec!r}: unknown key {key!r} for {kind} "
                             f"(allowed: {', '.join(sorted(allowed))})")
        if key in values:
            raise ValueError(f"driver spec {spec!r}: key {key!r} given twice")
        values[key] = val
    missing = required - set(values)
    if missing:
        raise ValueError(f"driver spec {spec!r}: missing {', '.join(sorted(missing))}")
    return kind, values


def _order(spec: str, values: dict) -> int | None:
    """The low-pass filter's order from the spec (None: the derivative order asked for)."""
    if "order" not in values:
        return None
    try:
        order = int(values["order"])
    except ValueError:
        raise ValueError(f"driver spec {spec!r}: order={values['order']!r} is not an integer") from None
    if order < 1:
        raise ValueError(f"driver spec {spec!r}: order={order} must be >= 1")
    return order
