"""numba kernels of :mod:`mdlsim.stdlib.fastode` (imported only when a compiled run is asked for).

One generic integrator, compiled once for every model: the model's functions come in as numba
first-class function values (``FunctionType``), so the integrator does not depend on the model and
its machine code is cached next to this file (``cache=True``) and loaded by the next process.

Methods (``opts[0]``):

* 0 — RODAS4 (Hairer & Wanner, *Solving ODEs II*, sec. IV.7, the coefficients of ``rodas.f``):
  a 6-stage, L-stable, stiffly accurate Rosenbrock method of order 4 with an embedded order-3
  solution for the error estimate and a continuous order-3 extension for dense output. Needs the
  Jacobian (analytic ``_jacobian_n``; with a PID driver augmented by the control law) and ∂f/∂t
  (a forward difference: the inputs are tabulated in time).
* 1 — DOPRI5 (Dormand & Prince 5(4), the tableau of scipy's ``RK45``, quartic dense output).
* 2 — DOPRI5 that switches to RODAS4 where the problem is stiff (Hairer's stiffness test of
  ``dopri5.f``: h·ρ estimated from the last two stages beyond 3.25 fifteen times; or 8 of 20
  attempts rejected) and back where RODAS4's step sizes would be stable for DOPRI5 (h·ρ(J) < 2
  for 20 steps, ρ by power iteration on the Jacobian it has anyway).

All share the rest: inputs interpolated linearly on the grid (or computed by the PID law from
the plant outputs), held known inputs constant per segment, output on the grid from the dense
output, event conditions frozen during a step and, when a condition changes over a step, the
switching time located on the dense output (Illinois' regula falsi, bracketed) to ``event_tol``,
the step stopped there, the condition flipped, and the integration restarted just past it.

The hot helpers are inlined (``inline='always'``): a compiled call with a dozen array arguments
and function values costs about as much as a model evaluation; the step loop hands few arrays to
helpers (see "the integrator" below). The first import compiles the module (a minute or so on one
core); numba's cache next to this file makes later imports a load (bench/results/forward.md).

The model functions take float64 arrays ``(t, x, u, w, P, mode, frozen)`` (see the generated
module's ``_rhs_n``); every array passed to them is C-contiguous.
"""
from __future__ import annotations

import math
import warnings

import numpy as np
from numba import njit
from numba import types as T
from numba.core.errors import NumbaExperimentalFeatureWarning

from . import turns
from .forward_problem import CRAWL_FRACTION, CRAWL_STEPS

# first-class function values are "experimental" in numba; they are what lets one compiled
# integrator serve every model
warnings.filterwarnings("ignore", category=NumbaExperimentalFeatureWarning, module=__name__)

F8 = T.float64
A1 = T.float64[::1]
A2 = T.float64[:, ::1]
B1 = T.boolean[::1]
I1 = T.int64[::1]

SIG_RHS = A1(F8, A1, A1, A1, A1, B1, T.boolean)       # _rhs_n and _outputs_n
SIG_JAC = A2(F8, A1, A1, A1, A1, B1, T.boolean)       # _jacobian_n
SIG_CROSS = A1(F8, A1, A1, A1, A1)                    # _crossings_n
SIG_MODES = B1(F8, A1, A1, A1, A1)                    # _modes_n

# indices into the statistics array
(ST_STEPS, ST_REJECTED, ST_RHS, ST_JAC, ST_EVENTS, ST_SEGMENTS, ST_LU, ST_ROOT, ST_JAC_FALLBACK, ST_SWITCHES,
 ST_IMPLICIT, ST_EXACT_GRID) = range(12)
N_STATS = 16
# status codes
OK, E_STEP, E_CHATTER, E_EVENTS, E_NONFINITE, E_MAXSTEPS, E_SINGULAR, E_CRAWL = range(8)
#: where ``info`` keeps the time and the step count at the start of the crawl check's window
INFO_CRAWL_T, INFO_CRAWL_STEPS = 4, 5

# ---------------------------------------------------------------------------------- RODAS4
_G = 0.25
_C2, _C3, _C4 = 0.386, 0.21, 0.63
_D1, _D2, _D3, _D4 = 0.25, -0.1043, 0.1035, -0.3620000000000023e-01
_A21 = 0.1544000000000000e+01
_A31, _A32 = 0.9466785280815826, 0.2557011698983284
_A41, _A42, _A43 = 0.3314825187068521e+01, 0.2896124015972201e+01, 0.9986419139977817
_A51, _A52, _A53, _A54 = 0.1221224509226641e+01, 0.6019134481288629e+01, 0.1253708332932087e+02, -0.6878860361058950
_C21 = -0.5668800000000000e+01
_C31, _C32 = -0.2430093356833875e+01, -0.2063599157091915
_C41, _C42, _C43 = -0.1073529058151375, -0.9594562251023355e+01, -0.2047028614809616e+02
_C51, _C52, _C53, _C54 = (0.7496443313967647e+01, -0.1024680431464352e+02, -0.3399990352819905e+02,
                          0.1170890893206160e+02)
_C61, _C62, _C63, _C64, _C65 = (0.8083246795921522e+01, -0.7981132988064893e+01, -0.3152159432874371e+02,
                                0.1631930543123136e+02, -0.6058818238834054e+01)
_H21, _H22, _H23, _H24, _H25 = (0.1012623508344586e+02, -0.7487995877610167e+01, -0.3480091861555747e+02,
                                -0.7992771707568823e+01, 0.1025137723295662e+01)
_H31, _H32, _H33, _H34, _H35 = (-0.6762803392801253, 0.6087714651680015e+01, 0.1643084320892478e+02,
                                0.2476722511418386e+02, -0.6594389125716872e+01)

# ---------------------------------------------------------------------------------- DOPRI5
_DP_C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0])
_DP_A = np.array([
    [0.0, 0.0, 0.0, 0.0, 0.0],
    [1 / 5, 0.0, 0.0, 0.0, 0.0],
    [3 / 40, 9 / 40, 0.0, 0.0, 0.0],
    [44 / 45, -56 / 15, 32 / 9, 0.0, 0.0],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0.0],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656]])
_DP_B = np.array([35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84])
_DP_E = np.array([-71 / 57600, 0.0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40])
_DP_P = np.array([
    (1.0, -2.8535800653862835, 3.0717434641059005, -1.1270175653862835),
    (0.0, 0.0, 0.0, 0.0),
    (0.0, 4.023133379230305, -6.249321565289, 2.675424484351598),
    (0.0, -3.7324019615885042, 10.068970589843675, -5.685526961588504),
    (0.0, 2.5548038301849423, -6.399112377351017, 3.5219323679207912),
    (0.0, -1.3744241142186024, 3.272657752246729, -1.7672812570757455),
    (0.0, 1.3824689317781436, -3.764937863556287, 2.382468931778144)])


# RODAS4 as tables (stage s's argument y + Σ A[s, j] k_j at t + c[s] h; its right-hand side
# f + h D[s] ∂f/∂t + Σ G[s, j] k_j / h; y1 = y + Σ B[j] k_j; the error estimate is k_6)
_RA = np.zeros((6, 6))
_RA[1, 0] = _A21
_RA[2, :2] = (_A31, _A32)
_RA[3, :3] = (_A41, _A42, _A43)
_RA[4, :4] = (_A51, _A52, _A53, _A54)
_RA[5, :5] = (_A51, _A52, _A53, _A54, 1.0)
_RG = np.zeros((6, 6))
_RG[1, 0] = _C21
_RG[2, :2] = (_C31, _C32)
_RG[3, :3] = (_C41, _C42, _C43)
_RG[4, :4] = (_C51, _C52, _C53, _C54)
_RG[5, :5] = (_C61, _C62, _C63, _C64, _C65)
_RC = np.array([0.0, _C2, _C3, _C4, 1.0, 1.0])
_RD = np.array([_D1, _D2, _D3, _D4, 0.0, 0.0])
_RB = np.array([_A51, _A52, _A53, _A54, 1.0, 1.0])
_RH = np.array([[_H21, _H22, _H23, _H24, _H25, 0.0], [_H31, _H32, _H33, _H34, _H35, 0.0]])
# DOPRI5's stage 7 is the solution itself (FSAL): its argument row is B
_DPA7 = np.zeros((7, 6))
_DPA7[:6, :5] = _DP_A
_DPA7[6, :6] = _DP_B
_DPC7 = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0])

# The context tuple every helper takes (one object instead of a dozen arrays: calls between
# compiled functions are cheap only with few arguments, and the hot ones are inlined):
#   C = (tg, U, pid, ref_t, ref_v, ref_off, u_start, hints, P, n_x, xb, zb, u, stats)
# tg, U: the grid and the tabulated inputs (n_u, len(tg)); pid: one row per PID
# [kp, ki, kd, tf, lo, hi, output row, input row, state offset], its reference ref_t/ref_v
# [ref_off[j]:ref_off[j+1]]; u_start: INPUT_START (the outputs the PID reads are evaluated at
# it, as in the scipy path); hints: interpolation search positions; P: the parameters; n_x: the
# plant's states (then the driver's); xb, zb, u: scratch for x, z and u; stats: counters.


# ================================================================================== helpers

@njit(inline='always')
def _interp(tt, vv, lo, hi, t, hints, j):
    """np.interp(t, tt[lo:hi], vv[lo:hi]) with a search that starts where the last one ended."""
    if t <= tt[lo]:
        return vv[lo]
    if t >= tt[hi - 1]:
        return vv[hi - 1]
    k = hints[j]
    if k < lo or k > hi - 2:
        k = lo
    while k < hi - 2 and tt[k + 1] <= t:
        k += 1
    while k > lo and tt[k] > t:
        k -= 1
    hints[j] = k
    return vv[k] + (vv[k + 1] - vv[k]) * ((t - tt[k]) / (tt[k + 1] - tt[k]))


@njit(inline='always')
def _all_finite(a):
    for v in a.ravel():
        if not math.isfinite(v):
            return False
    return True


@njit(inline='always')
def _wnorm(e, y0, y1, rtol, atol):
    """RMS norm of e scaled by atol + rtol·max(|y0|, |y1|) (Hairer; scipy's solve_ivp)."""
    n = e.shape[0]
    acc = 0.0
    for i in range(n):
        sk = atol[i] + rtol * max(abs(y0[i]), abs(y1[i]))
        acc += (e[i] / sk) ** 2
    return math.sqrt(acc / n)


@njit
def _lu(a, piv):
    """In-place LU with partial pivoting; False when singular."""
    n = a.shape[0]
    for k in range(n):
        p = k
        big = abs(a[k, k])
        for i in range(k + 1, n):
            if abs(a[i, k]) > big:
                big = abs(a[i, k])
                p = i
        piv[k] = p
        if big == 0.0 or not math.isfinite(big):
            return False
        if p != k:
            for j in range(n):
                tmp = a[k, j]
                a[k, j] = a[p, j]
                a[p, j] = tmp
        inv = 1.0 / a[k, k]
        for i in range(k + 1, n):
            a[i, k] *= inv
            f = a[i, k]
            if f != 0.0:
                for j in range(k + 1, n):
                    a[i, j] -= f * a[k, j]
    return True


@njit(inline='always')
def _solve(a, piv, b):
    n = a.shape[0]
    for k in range(n):
        p = piv[k]
        if p != k:
            tmp = b[k]
            b[k] = b[p]
            b[p] = tmp
    for i in range(n):
        acc = b[i]
        for j in range(i):
            acc -= a[i, j] * b[j]
        b[i] = acc
    for i in range(n - 1, -1, -1):
        acc = b[i]
        for j in range(i + 1, n):
            acc -= a[i, j] * b[j]
        b[i] = acc / a[i, i]


@njit(inline='always')
def _dense(Q, theta, out):
    """out = Q[0] + θ Q[1] + θ² Q[2] + θ³ Q[3] + θ⁴ Q[4] (the step's interpolant)."""
    n = out.shape[0]
    for i in range(n):
        out[i] = Q[0, i] + theta * (Q[1, i] + theta * (Q[2, i] + theta * (Q[3, i] + theta * Q[4, i])))


# ================================================================================== the system

@njit(inline='always')
def _inputs(outs, t, s, w, mode, frozen, C):
    """Split s into x and z (C's xb, zb) and put the plant inputs at (t, x, z) into C's u:
    tabulated (linear on the grid) or the PID law (4.1) on the plant's outputs."""
    tg, U, pid, ref_t, ref_v, ref_off, u_start, hints, P, n_x, xb, zb, u, stats = C
    for i in range(n_x):
        xb[i] = s[i]
    for i in range(zb.shape[0]):
        zb[i] = s[n_x + i]
    n_pid = pid.shape[0]
    if n_pid == 0:
        for k in range(u.shape[0]):
            u[k] = _interp(tg, U[k], 0, tg.shape[0], t, hints, 0)
        return
    y = outs(t, xb, u_start, w, P, mode, frozen)
    for k in range(u.shape[0]):
        u[k] = u_start[k]
    for j in range(n_pid):
        kp, ki, kd, tf, lo, hi = pid[j, 0], pid[j, 1], pid[j, 2], pid[j, 3], pid[j, 4], pid[j, 5]
        yi, ui, off = int(pid[j, 6]), int(pid[j, 7]), int(pid[j, 8])
        r = _interp(ref_t, ref_v, ref_off[j], ref_off[j + 1], t, hints, 1 + j)
        e = r - y[yi]
        raw = kp * e + ki * zb[off]
        if kd != 0.0:
            raw += kd * (e - zb[off + 1]) / tf
        u[ui] = min(max(raw, lo), hi)


@njit
def _inputs_call(outs, t, s, w, mode, frozen, C):
    _inputs(outs, t, s, w, mode, frozen, C)


@njit(inline='always')
def _F(M, t, s, seg, frozen, C, ds):
    """ds = the right-hand side of the plant (and of the driver's states) at (t, s)."""
    rhs, outs = M[0], M[1]
    w, mode = seg
    tg, U, pid, ref_t, ref_v, ref_off, u_start, hints, P, n_x, xb, zb, u, stats = C
    _inputs(outs, t, s, w, mode, frozen, C)
    dx = rhs(t, xb, u, w, P, mode, frozen)
    stats[ST_RHS] += 1
    if frozen and not _all_finite(dx):
        # a trial point beyond a switching surface, outside the frozen branch's domain: the
        # branch that holds there (the event logic stops at the surface)
        dx = rhs(t, xb, u, w, P, mode, False)
        stats[ST_RHS] += 1
    for i in range(n_x):
        ds[i] = dx[i]
    n_pid = pid.shape[0]
    if n_pid:
        # the driver's states: ∫e (held while the output saturates and e pushes further out) and
        # the filtered error of the derivative term, as BoundPID.state_derivative
        y = outs(t, xb, u, w, P, mode, frozen)
        for j in range(n_pid):
            kp, ki, kd, tf, lo, hi = pid[j, 0], pid[j, 1], pid[j, 2], pid[j, 3], pid[j, 4], pid[j, 5]
            yi, off = int(pid[j, 6]), int(pid[j, 8])
            r = _interp(ref_t, ref_v, ref_off[j], ref_off[j + 1], t, hints, 1 + j)
            e = r - y[yi]
            raw = kp * e + ki * zb[off]
            if kd != 0.0:
                raw += kd * (e - zb[off + 1]) / tf
            push = ki * e
            clamp = (raw > hi and push > 0.0) or (raw < lo and push < 0.0)
            ds[n_x + off] = 0.0 if clamp else e
            if kd != 0.0:
                ds[n_x + off + 1] = (e - zb[off + 1]) / tf


@njit
def _F_call(M, t, s, seg, frozen, C, ds):
    _F(M, t, s, seg, frozen, C, ds)


@njit
def _jacobian(M, t, s, seg, C, scales, out):
    """RODAS4's matrices at (t, s), ``out = (J, fx, f0, f1)``: J = ∂F/∂s, the model's analytic
    ∂f/∂x, with a PID driver the chain rule through the control law (∂f/∂u and ∂y/∂x by forward
    differences, the law's own derivatives exact); fx = ∂F/∂t by a forward difference from f0 =
    F(t, s) (f1 scratch). ``scales``: (the inputs' scales, the states' scales) of the differences."""
    J, fx, f0, f1 = out
    w, mode = seg
    n_x = C[9]
    n_s = s.shape[0]
    _inputs(M[1], t, s, w, mode, True, C)
    Jx = _plant_jacobian(M, t, seg, C, scales[1])
    for i in range(n_s):
        for j in range(n_s):
            J[i, j] = 0.0
    for i in range(n_x):
        for j in range(n_x):
            J[i, j] = Jx[i, j]
    if C[2].shape[0] != 0:
        f_u = _input_differences(M, t, seg, C, scales[0])
        y0, y_x = _output_differences(M, t, seg, C, scales[1])
        u_s = _control_law(t, C, y0, y_x, J)
        for i in range(n_x):
            for c in range(n_s):
                acc = 0.0
                for k in range(f_u.shape[1]):
                    acc += f_u[i, k] * u_s[k, c]
                J[i, c] += acc
    dt = 1.4901161193847656e-08 * max(abs(t), 1e-3)
    _F((M[0], M[1]), t + dt, s, seg, True, C, f1)
    for i in range(n_s):
        fx[i] = (f1[i] - f0[i]) / dt


@njit(inline='always')
def _plant_jacobian(M, t, seg, C, x_scale):
    """∂f/∂x at (t, x, u) (C's xb, u): analytic, frozen or else unfrozen; where neither is finite,
    forward differences of the plant."""
    rhs, jac = M[0], M[2]
    w, mode = seg
    P, n_x, xb, u, stats = C[8], C[9], C[10], C[12], C[13]
    Jx = jac(t, xb, u, w, P, mode, True)
    stats[ST_JAC] += 1
    if not _all_finite(Jx):
        Jx = jac(t, xb, u, w, P, mode, False)
        stats[ST_JAC] += 1
    if _all_finite(Jx):
        return Jx
    # no usable analytic Jacobian here: forward differences of the plant
    stats[ST_JAC_FALLBACK] += 1
    Jx = np.empty((n_x, n_x))
    fx0 = rhs(t, xb, u, w, P, mode, True)
    for j in range(n_x):
        d = 1.4901161193847656e-08 * max(abs(xb[j]), x_scale[j])
        xj = xb[j]
        xb[j] = xj + d
        fp = rhs(t, xb, u, w, P, mode, True)
        xb[j] = xj
        for i in range(n_x):
            Jx[i, j] = (fp[i] - fx0[i]) / d
    stats[ST_RHS] += n_x + 1
    return Jx


@njit(inline='always')
def _input_differences(M, t, seg, C, u_scale):
    """∂f/∂u (n_x, n_u) at (t, x, u) by forward differences."""
    rhs = M[0]
    w, mode = seg
    P, n_x, xb, u, stats = C[8], C[9], C[10], C[12], C[13]
    n_u = u.shape[0]
    f_u = np.zeros((n_x, n_u))
    fb = rhs(t, xb, u, w, P, mode, True)
    stats[ST_RHS] += 1
    for k in range(n_u):
        d = 1.4901161193847656e-08 * max(abs(u[k]), u_scale[k])
        uk = u[k]
        u[k] = uk + d
        fp = rhs(t, xb, u, w, P, mode, True)
        stats[ST_RHS] += 1
        u[k] = uk
        for i in range(n_x):
            f_u[i, k] = (fp[i] - fb[i]) / d
    return f_u


@njit(inline='always')
def _output_differences(M, t, seg, C, x_scale):
    """``(y0, ∂y/∂x)``: the outputs at (t, x) and their derivatives by forward differences (at
    u_start, as the control law reads them)."""
    outs = M[1]
    w, mode = seg
    u_start, P, n_x, xb = C[6], C[8], C[9], C[10]
    y0 = outs(t, xb, u_start, w, P, mode, True)
    n_y = y0.shape[0]
    y_x = np.zeros((n_y, n_x))
    for j in range(n_x):
        d = 1.4901161193847656e-08 * max(abs(xb[j]), x_scale[j])
        xj = xb[j]
        xb[j] = xj + d
        yp = outs(t, xb, u_start, w, P, mode, True)
        xb[j] = xj
        for i in range(n_y):
            y_x[i, j] = (yp[i] - y0[i]) / d
    return y0, y_x


@njit(inline='always')
def _control_law(t, C, y0, y_x, J):
    """∂u/∂s (n_u, n_s) of the control law u_ui = clip(kp e + ki z_off + kd (e − z_off+1)/tf),
    e = r − y_yi, and the driver's rows of J (its states' derivatives)."""
    pid, ref_t, ref_v, ref_off, hints, n_x, zb, u = C[2], C[3], C[4], C[5], C[7], C[9], C[11], C[12]
    u_s = np.zeros((u.shape[0], J.shape[0]))
    for j in range(pid.shape[0]):
        kp, ki, kd, tf, lo, hi = pid[j, 0], pid[j, 1], pid[j, 2], pid[j, 3], pid[j, 4], pid[j, 5]
        yi, ui, off = int(pid[j, 6]), int(pid[j, 7]), int(pid[j, 8])
        r = _interp(ref_t, ref_v, ref_off[j], ref_off[j + 1], t, hints, 1 + j)
        e = r - y0[yi]
        raw = kp * e + ki * zb[off]
        gain = kp
        if kd != 0.0:
            raw += kd * (e - zb[off + 1]) / tf
            gain = kp + kd / tf
        if lo < raw < hi:
            for c in range(n_x):
                u_s[ui, c] = -gain * y_x[yi, c]
            u_s[ui, n_x + off] = ki
            if kd != 0.0:
                u_s[ui, n_x + off + 1] = -kd / tf
        push = ki * e
        clamp = (raw > hi and push > 0.0) or (raw < lo and push < 0.0)
        if not clamp:
            for c in range(n_x):
                J[n_x + off, c] = -y_x[yi, c]
        if kd != 0.0:
            for c in range(n_x):
                J[n_x + off + 1, c] = -y_x[yi, c] / tf
            J[n_x + off + 1, n_x + off + 1] = -1.0 / tf
    return u_s


# ================================================================================== the steps

@njit(inline='always')
def _rodas_attempt(M, t, h, seg, C, R, tol):
    s, f0, fx, J, E, piv, K, yn, ds, Q = R
    rtol, atol = tol
    """One RODAS4 step of size h from (t, s); fills yn and the interpolant Q; returns the error
    norm (inf when the step cannot be taken: singular matrix, non-finite stages)."""
    stats = C[13]
    n = s.shape[0]
    fac = 1.0 / (h * _G)
    for i in range(n):
        for j in range(n):
            E[i, j] = -J[i, j]
        E[i, i] += fac
    stats[ST_LU] += 1
    if not _lu(E, piv):
        return math.inf
    for st in range(6):
        if st == 0:
            for i in range(n):
                ds[i] = f0[i]
        else:
            for i in range(n):
                acc = s[i]
                for j in range(st):
                    acc += _RA[st, j] * K[j, i]
                yn[i] = acc
            _F(M, t + _RC[st] * h, yn, seg, True, C, ds)
        for i in range(n):
            acc = 0.0
            for j in range(st):
                acc += _RG[st, j] * K[j, i]
            K[st, i] = ds[i] + h * _RD[st] * fx[i] + acc / h
        _solve(E, piv, K[st])
    for i in range(n):
        acc = s[i]
        for j in range(6):
            acc += _RB[j] * K[j, i]
        yn[i] = acc
    if not _all_finite(yn):
        return math.inf
    err = _wnorm(K[5], s, yn, rtol, atol)
    _rodas_interpolant(s, yn, K, Q)
    return err if math.isfinite(err) else math.inf


@njit(inline='always')
def _rodas_interpolant(s, yn, K, Q):
    """RODAS4's continuous extension y(θ) = (1−θ) y0 + θ (y1 + (1−θ)(c3 + θ c4)), as a polynomial
    in θ (Q's rows: its coefficients)."""
    for i in range(s.shape[0]):
        c3 = 0.0
        c4 = 0.0
        for j in range(5):
            c3 += _RH[0, j] * K[j, i]
            c4 += _RH[1, j] * K[j, i]
        Q[0, i] = s[i]
        Q[1, i] = yn[i] - s[i] + c3
        Q[2, i] = c4 - c3
        Q[3, i] = -c4
        Q[4, i] = 0.0


@njit(inline='always')
def _dopri_attempt(M, t, h, seg, C, D, tol):
    s, f0, K, yn, ds, Q, ysti, aux = D
    rtol, atol = tol
    """One DOPRI5 step (f0 = F(t, s)); fills yn, K[6] = F(t+h, yn), Q and aux[0] = h·ρ (an estimate
    of the step size times the Jacobian's spectral radius, Hairer's stiffness test in dopri5.f:
    stages 6 and 7 are both at t + h); returns the error norm."""
    n = s.shape[0]
    for i in range(n):
        K[0, i] = f0[i]
    for st in range(1, 7):
        for i in range(n):
            acc = 0.0
            for j in range(st):
                acc += _DPA7[st, j] * K[j, i]
            yn[i] = s[i] + h * acc
        if st == 5:
            for i in range(n):
                ysti[i] = yn[i]
        if st == 6 and not _all_finite(yn):
            return math.inf
        _F(M, t + _DPC7[st] * h, yn, seg, True, C, ds)
        for i in range(n):
            K[st, i] = ds[i]
    num, den = 0.0, 0.0
    for i in range(n):
        num += (K[6, i] - K[5, i]) ** 2
        den += (yn[i] - ysti[i]) ** 2
    aux[0] = h * math.sqrt(num / den) if den > 0.0 else 0.0
    for i in range(n):
        acc = 0.0
        for j in range(7):
            acc += _DP_E[j] * K[j, i]
        ysti[i] = h * acc
    err = _wnorm(ysti, s, yn, rtol, atol)
    for i in range(n):
        Q[0, i] = s[i]
        for c in range(4):
            acc = 0.0
            for j in range(7):
                acc += K[j, i] * _DP_P[j, c]
            Q[c + 1, i] = h * acc
    return err if math.isfinite(err) else math.inf


@njit
def _rodas_call(M, t, h, seg, C, R, tol):
    """_rodas_attempt, not inlined (for the rare extra steps that compute grid points)."""
    return _rodas_attempt(M, t, h, seg, C, R, tol)


@njit
def _spectral_radius(J, v, tmp):
    """|λ|max of J by a few power iterations from the last estimate's vector (a heuristic: for a
    complex pair the iterates wander, the magnitude stays about right)."""
    n = J.shape[0]
    rho = 0.0
    for it in range(4):
        nrm = 0.0
        for i in range(n):
            acc = 0.0
            for j in range(n):
                acc += J[i, j] * v[j]
            tmp[i] = acc
            nrm += acc * acc
        nrm = math.sqrt(nrm)
        if nrm == 0.0 or not math.isfinite(nrm):
            for i in range(n):
                v[i] = 1.0 / math.sqrt(n)
            return 0.0
        rho = max(rho, nrm)
        for i in range(n):
            v[i] = tmp[i] / nrm
    return rho


# ================================================================================== events

@njit
def _condition_and_crossing(M, seg, C, k, t, s):
    """(condition k at (t, s) differs from its frozen value, crossing function k there)."""
    outs, cross, modes = M[1], M[3], M[4]
    w, mode = seg
    _inputs(outs, t, s, w, mode, True, C)
    P, xb, u = C[8], C[10], C[12]
    now = modes(t, xb, u, w, P)
    g = cross(t, xb, u, w, P)[k]
    return now[k] != mode[k], g


@njit
def _locate(M, seg, C, k, step, buf, tol):
    """The switching time of condition k inside the step ``step = (t0, h, Q, top)`` from t0 to t0 + h
    (Q: its interpolant; the condition holds its frozen value at θ = 0 and not at θ = top):
    Illinois' regula falsi on the crossing function along the dense output, the bracket kept by
    the condition's own value, bisection when the secant stalls. Returns θ_hi, the smallest θ
    found where the condition has changed (within tol of the root)."""
    t0, h, Q, top = step
    stats = C[13]
    lo, hi = 0.0, top
    _dense(Q, lo, buf)
    _, g_lo = _condition_and_crossing(M, seg, C, k, t0, buf)
    _dense(Q, hi, buf)
    _, g_hi = _condition_and_crossing(M, seg, C, k, t0 + hi * h, buf)
    stats[ST_ROOT] += 2
    side = 0
    for it in range(200):
        if (hi - lo) * h <= tol:
            break
        width = hi - lo
        if math.isfinite(g_lo) and math.isfinite(g_hi) and g_hi != g_lo and (g_lo < 0.0) != (g_hi < 0.0):
            th = hi - g_hi * (hi - lo) / (g_hi - g_lo)
        else:
            th = 0.5 * (lo + hi)
        margin = 1e-3 * width             # strictly inside, a little away from the ends
        if not (lo + margin < th < hi - margin):
            th = min(max(th, lo + margin), hi - margin)
        if it % 6 == 5:                   # convergence guaranteed even for nasty crossings
            th = 0.5 * (lo + hi)
        _dense(Q, th, buf)
        changed, g = _condition_and_crossing(M, seg, C, k, t0 + th * h, buf)
        stats[ST_ROOT] += 1
        if changed:
            hi, g_hi = th, g
            if side == 1:
                g_lo *= 0.5               # Illinois: halve the stale end's value
            side = 1
        else:
            lo, g_lo = th, g
            if side == -1:
                g_hi *= 0.5
            side = -1
    return hi


# ================================================================================== pairs of crossings
# A switching function that reaches zero and turns back inside one step leaves its condition
# unchanged at both ends (module turns). After each step the switching functions at its end go
# into a short history; where every one is clear of zero by it (forward_turns' rule), that is
# all; else the cubic Hermite interpolant of each (values and slopes by differences on the
# step's interpolant) shows where it turns towards zero, and the function on the interpolant
# there, or its extreme by golden section, decides.

_side = njit(inline='always')(turns.side)
_hermite = njit(inline='always')(turns.hermite)
_turn = njit(turns.turn)
_needs_search = njit(inline='always')(turns.needs_search)
#: forward_turns.CLEAR, forward_turns.HISTORY
_CLEAR, _HISTORY = 4.0, 4
#: the steps (of the current size) before the end of a clear time whose ends are kept, so that the
#: steps after it have their polynomial through the kept ends
_KEEP = 4.0

# The check's state is one array (pair_state), n switching functions wide plus a column of times
# (column n), so that the step loop binds one array (numba counts the references of every array
# a function or a tuple binds, on every step; seven arrays cost about a tenth of the Diesel's run):
#   rows 0 .. _HISTORY - 1: the kept step ends, the oldest first (time -inf: none kept there);
#   _UNTIL: the time up to which each switching function is clear of zero (-inf: not known);
#   _SLOPES_AT, _SLOPES: the functions and their slopes at the last step end where the Hermite
#   slopes were taken, its time in column n of _SLOPES_AT.
_UNTIL, _SLOPES_AT, _SLOPES = _HISTORY, _HISTORY + 1, _HISTORY + 2


def pair_state(n_ev: int):
    """The array of the check for n_ev conditions (the layout above): nothing kept yet."""
    state = np.zeros((_SLOPES + 1, n_ev + 1))
    state[:, n_ev] = -math.inf
    state[_UNTIL, :n_ev] = -math.inf
    return state


_pair_state = njit(pair_state)


@njit(inline='always')
def _time_column(state) -> int:
    """The column of the times in pair_state's array (the number of switching functions)."""
    return state.shape[1] - 1


@njit
def _crossings_at(M, seg, C, t, s):
    """Every switching function at (t, s) (the conditions frozen at seg's mode)."""
    w, mode = seg
    _inputs(M[1], t, s, w, mode, True, C)
    return M[3](t, C[10], C[12], w, C[8])


@njit
def _turn_ends(M, seg, C, step, buf, state):
    """(g0, d0, g1, d1): the switching functions and their θ-derivatives (differences on the
    interpolant) at both ends of ``step = (t0, h, Q, t1)``; those of the last such end (rows
    _SLOPES_AT and _SLOPES of ``state``) reused where this step starts there, this step's end kept
    there."""
    t0, h, Q, t1 = step
    n = _time_column(state)
    eps = turns.DIFFERENCE
    C[13][ST_ROOT] += 2
    if state[_SLOPES_AT, n] == t0:
        g0, d0 = state[_SLOPES_AT, :n].copy(), state[_SLOPES, :n].copy()
    else:
        _dense(Q, 0.0, buf)
        g0 = _crossings_at(M, seg, C, t0, buf)
        _dense(Q, eps, buf)
        d0 = (_crossings_at(M, seg, C, t0 + eps * h, buf) - g0) / eps
        C[13][ST_ROOT] += 2
    _dense(Q, 1.0, buf)
    g1 = _crossings_at(M, seg, C, t1, buf)
    _dense(Q, 1.0 - eps, buf)
    d1 = (g1 - _crossings_at(M, seg, C, t1 - eps * h, buf)) / eps
    for k in range(n):
        state[_SLOPES_AT, k] = g1[k]
        state[_SLOPES, k] = d1[k]
    state[_SLOPES_AT, n] = t1
    return g0, d0, g1, d1


@njit
def _golden_k(M, seg, C, step, buf, which, bracket):
    """(θ, σ·g_k(θ)) at the minimum of σ·g_k (``which = (k, σ)``) on the bracket (lo, hi) of the
    step's interpolant by golden section, stopping early where it reaches zero or below."""
    t0, h, Q, _ = step
    k, sg = which
    lo, hi = bracket
    c = hi - turns.GOLDEN * (hi - lo)
    d = lo + turns.GOLDEN * (hi - lo)
    _dense(Q, c, buf)
    fc = sg * _crossings_at(M, seg, C, t0 + c * h, buf)[k]
    _dense(Q, d, buf)
    fd = sg * _crossings_at(M, seg, C, t0 + d * h, buf)[k]
    C[13][ST_ROOT] += 2
    for _ in range(turns.GOLDEN_ITERATIONS):
        if fc <= 0.0 or fd <= 0.0:
            break
        C[13][ST_ROOT] += 1
        if fc < fd:
            hi, d, fd = d, c, fc
            c = hi - turns.GOLDEN * (hi - lo)
            _dense(Q, c, buf)
            fc = sg * _crossings_at(M, seg, C, t0 + c * h, buf)[k]
        else:
            lo, c, fc = c, d, fd
            d = lo + turns.GOLDEN * (hi - lo)
            _dense(Q, d, buf)
            fd = sg * _crossings_at(M, seg, C, t0 + d * h, buf)[k]
    return (c, fc) if fc <= fd else (d, fd)


@njit(inline='always')
def _keep(state, t1, g1):
    """Keep (t1, g1) as the last of the kept step ends in ``state``, the oldest dropped."""
    n = _time_column(state)
    for j in range(_HISTORY - 1):
        for k in range(n + 1):
            state[j, k] = state[j + 1, k]
    for k in range(n):
        state[_HISTORY - 1, k] = g1[k]
    state[_HISTORY - 1, n] = t1


@njit(inline='always')
def _forget_ends(state):
    """No step end kept (a restart, or steps skipped: the ends before the gap do not count)."""
    n = _time_column(state)
    for j in range(_HISTORY):
        state[j, n] = -math.inf


@njit(inline='always')
def _is_clear(state, k, t1) -> bool:
    """Whether switching function k is clear of zero over the step ending at t1 (by the kept ends)."""
    return t1 <= state[_UNTIL, k]


@njit(inline='always')
def _screen(state, t1, g1, h):
    """Keep (t1, g1) in ``state`` (the last _HISTORY step ends) and extend the time each switching
    function is clear of zero (row _UNTIL) where their values there show it clear over the step
    of length h ending at t1 (forward_turns' rule); whether all are."""
    n = _time_column(state)
    _keep(state, t1, g1)
    every = True
    for k in range(n):
        if _is_clear(state, k, t1):
            continue
        if state[0, n] > -math.inf and t1 - state[0, n] >= 2.0 * h:
            lo, hi, rate = state[0, k], state[0, k], 0.0
            for j in range(1, _HISTORY):
                lo = min(lo, state[j, k])
                hi = max(hi, state[j, k])
                rate = max(rate, abs(state[j, k] - state[j - 1, k]) / (state[j, n] - state[j - 1, n]))
            near = lo if lo > 0.0 else -hi
            if near > _CLEAR * (hi - lo) and math.isfinite(near):
                state[_UNTIL, k] = t1 + (near / (_CLEAR * rate) if rate > 0.0 else math.inf)
                continue
        every = False
    return every


@njit(inline='always')
def _kept_ends(state, t0, t1) -> int:
    """How many of the kept step ends (the last ones, up to _HISTORY) the polynomial of a step
    (t0, t1) goes through: all that are known where the last two are t0 and t1, else 0."""
    n = _time_column(state)
    if state[_HISTORY - 1, n] != t1 or state[_HISTORY - 2, n] != t0:
        return 0
    m = 0
    for j in range(_HISTORY):
        if state[j, n] > -math.inf:
            m += 1
    return m


@njit(inline='always')
def _history_turn(state, m, step, k, sg):
    """``(θ, lo, hi, p(θ), error)``: the turn of σ·p towards zero inside the step ``(t0, h)``, p
    the polynomial through switching function k's values at the last ``m`` (3 or 4) kept step ends
    (the last two at θ = 0 and 1; Newton's divided differences), error its difference there from
    the one through all but the oldest of them; θ = -1.0 where it has none (the arithmetic of
    forward_turns._interpolated_turn, on scalars)."""
    n = _time_column(state)
    t0, h = step
    j = _HISTORY - m
    x0, y0 = (state[j, n] - t0) / h, state[j, k]
    x1, y1 = (state[j + 1, n] - t0) / h, state[j + 1, k]
    x2, y2 = (state[j + 2, n] - t0) / h, state[j + 2, k]
    f01, f12 = (y1 - y0) / (x1 - x0), (y2 - y1) / (x2 - x1)
    f012 = (f12 - f01) / (x2 - x0)
    if m < 4:
        # the quadratic y0 + (θ - x0) (f01 + (θ - x1) f012): its vertex, a minimum of σ·p
        if f012 == 0.0:
            return -1.0, 0.0, 1.0, 0.0, 0.0
        th = 0.5 * (x0 + x1) - f01 / (2.0 * f012)
        if not (0.0 < th < 1.0 and sg * f012 > 0.0):
            return -1.0, 0.0, 1.0, 0.0, 0.0
        value = y0 + (th - x0) * (f01 + (th - x1) * f012)
        return th, 0.0, 1.0, value, abs(value - (y1 + (th - x1) * f12))
    x3, y3 = (state[j + 3, n] - t0) / h, state[j + 3, k]
    f23 = (y3 - y2) / (x3 - x2)
    f123 = (f23 - f12) / (x3 - x1)
    f0123 = (f123 - f012) / (x3 - x0)
    d0 = _newton_slope((x0, x1, x2), (f01, f012, f0123), 0.0)
    d1 = _newton_slope((x0, x1, x2), (f01, f012, f0123), 1.0)
    th, lo, hi = _turn(y2, d0, y3, d1)     # the cubic is its own Hermite interpolant
    if th < 0.0:
        return -1.0, 0.0, 1.0, 0.0, 0.0
    value = y0 + (th - x0) * (f01 + (th - x1) * (f012 + (th - x2) * f0123))
    lower = y1 + (th - x1) * (f12 + (th - x2) * f123)
    return th, lo, hi, value, abs(value - lower)


@njit(inline='always')
def _newton_slope(xs, fs, th):
    """p'(θ) of the cubic y0 + (θ - x0) (f1 + (θ - x1) (f2 + (θ - x2) f3)) (Horner)."""
    x0, x1, x2 = xs
    f1, f2, f3 = fs
    q, dq = f3, 0.0
    dq = dq * (th - x2) + q
    q = q * (th - x2) + f2
    dq = dq * (th - x1) + q
    q = q * (th - x1) + f1
    return dq * (th - x0) + q


@njit
def _reaches(M, seg, C, step, buf, target, best):
    """The earlier of ``best`` and θ where switching function k on side σ, turning towards zero at
    θ in the bracket (lo, hi) with the value ``predicted`` there (``target = (k, σ, θ, lo, hi,
    predicted)``) inside ``step = (t0, h, Q, t1)``, reaches zero on the step's interpolant with its
    condition changed: the function there, or its extreme by golden section where the
    prediction's error leaves it open."""
    t0, h, Q, _ = step
    k, sg, th, lo, hi, predicted = target
    _dense(Q, th, buf)
    value = sg * _crossings_at(M, seg, C, t0 + th * h, buf)[k]
    C[13][ST_ROOT] += 1
    if value > 0.0:
        if not _needs_search(sg, sg * value, predicted):
            return best
        th, value = _golden_k(M, seg, C, step, buf, (k, sg), (lo, hi))
    if not value <= 0.0 or th >= best:
        return best
    _dense(Q, th, buf)
    changed, _ = _condition_and_crossing(M, seg, C, k, t0 + th * h, buf)
    return th if changed else best


@njit(inline='always')
def _open_turn(state, m, step, k):
    """``(σ, θ, lo, hi, predicted)`` of switching function k from the polynomial through the last
    ``m`` kept step ends of ``step = (t0, h, t1)``; σ = 0.0 where that rules a crossing inside the
    step out (clear of zero, not finite, no turn towards zero, or the turn on the safe side by more
    than SAFETY times its error: the scipy side's rule)."""
    t0, h, t1 = step
    if _is_clear(state, k, t1):
        return 0.0, -1.0, 0.0, 1.0, 0.0
    for j in range(_HISTORY - m, _HISTORY):
        if not math.isfinite(state[j, k]):
            return 0.0, -1.0, 0.0, 1.0, 0.0
    sg = _side(state[_HISTORY - 2, k], state[_HISTORY - 1, k])
    if sg == 0.0:
        return 0.0, -1.0, 0.0, 1.0, 0.0
    th, lo, hi, predicted, error = _history_turn(state, m, (t0, h), k, sg)
    if th < 0.0 or sg * predicted > turns.SAFETY * error:
        return 0.0, -1.0, 0.0, 1.0, 0.0
    return sg, th, lo, hi, predicted


@njit(inline='always')
def _all_ruled_out(state, step) -> bool:
    """Whether three or more step ends are kept for ``step = (t0, h, t1)`` and the polynomial
    through them rules a crossing out for every switching function (no model evaluation)."""
    t0, h, t1 = step
    m = _kept_ends(state, t0, t1)
    if m < 3:
        return False
    for k in range(_time_column(state)):
        if _open_turn(state, m, step, k)[0] != 0.0:
            return False
    return True


@njit
def _turned_kept(M, seg, C, step, buf, state):
    """_turned from the polynomial through the kept step ends (three or more, the last two at
    the step's ends): no model evaluation where it rules a crossing out (no turn towards zero, or
    the turn on the safe side by more than SAFETY times its error; the scipy side's rule)."""
    t0, h, Q, t1 = step
    m = _kept_ends(state, t0, t1)
    best = 2.0
    for k in range(_time_column(state)):
        sg, th, lo, hi, predicted = _open_turn(state, m, (t0, h, t1), k)
        if sg != 0.0:
            best = _reaches(M, seg, C, step, buf, (k, sg, th, lo, hi, predicted), best)
    return best


@njit
def _turned(M, seg, C, step, buf, state):
    """θ in (0, 1) where a switching function that turns inside ``step = (t0, h, Q, t1)`` reaches
    zero with its condition changed, the earliest (2.0: none); a function clear of zero over the
    step (:func:`_is_clear`) is not checked. Where three step ends or more are kept, the
    polynomial through them predicts the turn (:func:`_turned_kept`); else the cubic Hermite
    interpolant with slopes by differences on the step's interpolant. ``state``: pair_state's
    array."""
    t0, h, Q, t1 = step
    if _kept_ends(state, t0, t1) >= 3:
        return _turned_kept(M, seg, C, step, buf, state)
    g0, d0, g1, d1 = _turn_ends(M, seg, C, step, buf, state)
    best = 2.0
    for k in range(g0.shape[0]):
        if _is_clear(state, k, t1) or not (math.isfinite(g0[k]) and math.isfinite(d0[k])
                                           and math.isfinite(g1[k]) and math.isfinite(d1[k])):
            continue
        th, lo, hi = _turn(g0[k], d0[k], g1[k], d1[k])
        if th < 0.0:
            continue
        sg = _side(g0[k], g1[k])
        predicted = _hermite(g0[k], d0[k], g1[k], d1[k], th)
        best = _reaches(M, seg, C, step, buf, (k, sg, th, lo, hi, predicted), best)
    return best


@njit(inline='always')
def _pair_due(t_new, h, until) -> bool:
    """Whether the step of h ending at t_new, its conditions unchanged at the end, goes to
    :func:`_pair_step`: it ends past the time every switching function was clear of zero until, or
    within _KEEP steps of it, and it is not too short to check."""
    return t_new + _KEEP * h > until and h > turns.SHORTEST_STEP * max(1.0, abs(t_new))


@njit(inline='always')
def _pair_step(state, step, g1, until):
    """``(open, until)`` after the step ``(t, h, t_new)`` whose end leaves every condition unchanged
    (g1: the switching functions there), where every switching function was clear of zero until
    ``until`` (-inf: not known), and t_new is past it or within _KEEP steps of it. Within: g1 kept
    in pair_state's array ``state`` (the steps after the clear time have their polynomial through
    the kept ends; no history there costs the slopes by differences, 2-4 evaluations, on two
    steps). Past: g1 kept and screened, ``open`` whether a pair of crossings inside the step is
    still possible (:func:`_pair_located` decides), the new until (the earliest time a function
    could reach zero; -inf where that is not known).
    Inlined in the step loop, and it binds only the two arrays it works on (no tuples of them)."""
    t, h, t_new = step
    n = _time_column(state)
    gap = state[_HISTORY - 1, n] != t             # (a restart, or steps skipped: no history)
    if gap:
        _forget_ends(state)
    if t_new <= until:
        _keep(state, t_new, g1)
        return False, until
    if gap:
        for k in range(n):
            state[_UNTIL, k] = -math.inf
    if _screen(state, t_new, g1, h):
        first = math.inf
        for k in range(n):
            first = min(first, state[_UNTIL, k])
        return False, first
    return not _all_ruled_out(state, (t, h, t_new)), -math.inf


@njit
def _pair_located(M, seg, C, step, buf, state, tol):
    """θ of the first switching time of a pair of crossings inside ``step = (t, h, Q, t_new)``
    that the screening left open (2.0: none): the turns checked on the step's interpolant, the
    first crossing located as for a changed condition."""
    t, h, Q, t_new = step
    w, mode = seg
    top = _turned(M, seg, C, step, buf, state)
    if top >= 1.0:
        return 2.0
    _dense(Q, top, buf)
    _inputs(M[1], t + top * h, buf, w, mode, True, C)
    now = M[4](t + top * h, C[10], C[12], w, C[8])
    th_ev = 2.0
    for k in range(mode.shape[0]):
        if now[k] != mode[k]:
            th_ev = min(th_ev, _locate(M, seg, C, k, (t, h, Q, top), buf, tol))
    return th_ev


# ================================================================================== the integrator

# The integrator's pieces take the model's functions M (all five, or (rhs, outs)), the context C,
# the segment's ``(w, mode)`` and tuples of the loop's arrays. The step loop (_segment) keeps its
# arrays as plain local variables and hands few of them to helpers: every array (and every
# array of a tuple) that a helper binds costs atomic reference counts that numba's pruning does
# not remove, on every step; so the steps' array work stays in the loop and the helpers it calls
# on every step take scalars. The tuples:
#   V = (s, yn, ds, f0, fx, f1, buf, ytmp, ym): the state and the steps' vectors (f0 = F(t, s);
#       fx = ∂F/∂t; f1 = F at the step's end where it is known)
#   Wm = (J, E, piv, K, Q, E2, K2, Q2, aux, v_pow, tmp_pow): ∂F/∂s, the iteration matrix and its
#       pivots, the stages and the interpolant; those of the extra RODAS4 steps for grid points;
#       aux[0]: h·ρ of the last DOPRI5 step; the power iteration's vectors
#   run = (rtol, atol, scales, opts, X, info, recent): tolerances, the differences' scales, the
#       options row, the states on the grid, the error info, the times of the last events
#   sw = (cur, n_stiff, n_nonstiff, n_easy, n_att, n_rej): the method of the next step (0 RODAS4,
#       1 DOPRI5) and the stiffness detection's counters (method 2; DOPRI5 attempts and
#       rejections counted in windows of 20)

#: the events remembered for the chattering test: 51 within 1e-6 s (relative) is chattering
N_RECENT = 51


@njit(inline="always")
def _halt(t, h, steps, max_steps, info, run_span):
    """OK, or why the run stops before the step from ``t`` of ``h``: too many steps, a step below
    the resolution of t, or a crawl (CRAWL_STEPS steps since the window ``info`` keeps that
    advanced less than CRAWL_FRACTION of the run's span ``run_span``; else the window moves on)."""
    if steps >= max_steps or h <= 1e-14 * max(1.0, abs(t)):
        info[0], info[2] = t, (info[2] if steps >= max_steps else h)
        return E_MAXSTEPS if steps >= max_steps else E_STEP
    if steps - info[INFO_CRAWL_STEPS] >= CRAWL_STEPS:
        if t - info[INFO_CRAWL_T] < CRAWL_FRACTION * run_span:
            info[0], info[2], info[3] = t, h, t - info[INFO_CRAWL_T]
            return E_CRAWL
        info[INFO_CRAWL_T], info[INFO_CRAWL_STEPS] = t, steps
    return OK


@njit
def _segment(M, w, C, span, arrays, run, carry):
    """The steps over the segment ``span = (a, b)`` with the held known inputs w: ``(status,
    carry)`` (see :func:`integrate`)."""
    a, b = span
    s, yn, ds, f0, fx, f1, buf, ytmp, ym = arrays[0]
    J, E, piv, K, Q, E2, K2, Q2, aux, v_pow, tmp_pow = arrays[1]
    rtol, atol, scales, opts, X, info, recent = run
    h, steps, ig, ik, n_recent, sw, mode = carry
    rhs, outs, tg, P, xb, u, stats = M[0], M[1], C[0], C[8], C[10], C[12], C[13]
    method, h_max, max_steps = int(opts[0]), opts[1], int(opts[3])
    run_span = tg[tg.shape[0] - 1] - tg[0]
    snap = C[2].shape[0] == 0 and C[6].shape[0] > 0 and opts[6] != 0.0
    stats[ST_SEGMENTS] += 1
    mode, h = _segment_start(M, (w, mode), C, span, (s, ds, f0, buf, ytmp), (rtol, atol), (h, sw[0]))
    pairs = _pair_state(mode.shape[0])
    pair_until = -math.inf                         # (every switching function is clear of zero until then)
    need_jac, rejected, h_acc, err_acc = True, False, 0.0, 0.0
    t = a
    while t < b and b - t > 1e-13 * max(1.0, abs(b)):      # (within that of b, the state at t is at b)
        h_prop = min(h, h_max)
        h, last, cut, ik = _step_size(t, h_prop, b, tg, ik, snap)
        halt = _halt(t, h, steps, max_steps, info, run_span)
        if halt != OK:
            return halt, carry
        cur = sw[0]
        if cur == 0 and need_jac:
            _jacobian((rhs, outs, M[2]), t, s, (w, mode), C, scales, (J, fx, f0, f1))
            need_jac = False
        err = (_rodas_attempt((rhs, outs), t, h, (w, mode), C, (s, f0, fx, J, E, piv, K, yn, ds, Q), (rtol, atol))
               if cur == 0 else
               _dopri_attempt((rhs, outs), t, h, (w, mode), C, (s, f0, K, yn, ds, Q, ytmp, aux), (rtol, atol)))
        if not (err <= 1.0):
            h, sw, switched = _rejected(err, h, sw, method, aux[0], stats)
            rejected, need_jac = True, need_jac or switched
            h_acc = 0.0 if switched else h_acc
            continue
        steps += 1
        stats[ST_STEPS] += 1
        t_new = b if last else t + h
        th_ev = 2.0                                # (θ of the first switching time inside the step; none)
        if mode.shape[0]:                          # (a changed condition, or a pair of crossings inside)
            ev_tol = opts[5] * max(1.0, abs(t_new))
            _inputs(outs, t_new, yn, w, mode, True, C)
            now = M[4](t_new, xb, u, w, P)
            if not _same_modes(now, mode):
                th_ev = _first_switch(M, (w, mode), C, (t, h, Q, now), buf, ev_tol)
            elif _pair_due(t_new, h, pair_until):
                opened, pair_until = _pair_step(pairs, (t, h, t_new), M[3](t_new, xb, u, w, P), pair_until)
                th_ev = _pair_located(M, (w, mode), C, (t, h, Q, t_new), buf, pairs, ev_tol) if opened else th_ev
        t_end = t + th_ev * h if th_ev < 1.0 else t_new
        have_f1 = cur == 0 and th_ev > 1.0
        if have_f1:
            _F((rhs, outs), t_new, yn, (w, mode), True, C, f1)
        if cur == 0 and ig < tg.shape[0] and tg[ig] < t_end and h * _spectral_radius(J, v_pow, tmp_pow) > opts[7]:
            ig = _checked_grid((rhs, outs), (w, mode), C, (t, h, t_end, have_f1, ig),
                               (s, yn, ds, f0, fx, f1, buf, ym, J, E2, piv, K2, Q, Q2), (rtol, atol), X)
        while ig < tg.shape[0] and tg[ig] <= t_end:  # (the grid points in the step from its interpolant)
            _dense(Q, min((tg[ig] - t) / h, 1.0), buf)
            X[:, ig] = buf
            ig += 1
        h_next = _proposal(err, h, cur, (h_acc, err_acc), rejected)
        h_acc, err_acc, rejected, need_jac = h, max(1e-2, err), False, True
        stats[ST_IMPLICIT] += 1 if cur == 0 else 0
        rho = _spectral_radius(J, v_pow, tmp_pow) if method == 2 and cur == 0 else 0.0
        sw, h_next, switched, aux[0] = _switch_after_step(sw, h_next, aux[0], (method, rho))
        stats[ST_SWITCHES] += 1 if switched else 0
        h_acc = 0.0 if switched and sw[0] == 0 else h_acc          # (RODAS4's step-size controller afresh)
        if th_ev <= 1.0:
            status, n_recent = _restart(M, (w, mode), C, t_end, (Q, s, f0), (th_ev, opts, info, recent, n_recent))
            if status != OK:
                return status, carry
            t, h, h_acc, pair_until = t_end, h_next, 0.0, -math.inf
            continue
        t = t_new
        known_f0 = cur == 1 or have_f1             # (f0 at the new point: DOPRI5's last stage, or f1)
        for i in range(s.shape[0]):
            s[i] = yn[i]
            f0[i] = (K[6, i] if cur == 1 else f1[i]) if known_f0 else f0[i]
        if not known_f0:
            _F_call((rhs, outs), t, s, (w, mode), True, C, f0)
        h = max(h_next, h_prop) if (last or cut) else h_next   # (a step cut short says little about the next)
    return OK, (h, steps, ig, ik, n_recent, sw, mode)


@njit(inline='always')
def _segment_start(M, seg, C, span, vecs, tol, hc):
    """``(mode, h)`` at the start of the segment ``span = (a, b)``: the conditions there (from the
    unfrozen model: ``seg``'s mode is the last segment's), f0 = F(a, s), and, where ``hc = (h,
    cur)`` has no step size yet, the first one (Hairer & Wanner I, II.4; scipy's
    select_initial_step) for the order of the method ``cur``. ``vecs = (s, ds, f0, buf, ytmp)``."""
    a, b = span
    rtol, atol = tol
    h, cur = hc
    s, ds, f0, buf, ytmp = vecs
    outs, modes = M[1], M[4]
    P, xb, u = C[8], C[10], C[12]
    w = seg[0]
    _inputs_call(outs, a, s, w, seg[1], False, C)
    mode = modes(a, xb, u, w, P)
    _F_call((M[0], outs), a, s, (w, mode), True, C, f0)
    if not (h <= 0.0):
        return mode, h
    order = 4.0 if cur == 0 else 5.0
    d0 = _wnorm(s, s, s, rtol, atol)
    d1 = _wnorm(f0, s, s, rtol, atol)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    h0 = min(h0, b - a)
    for i in range(s.shape[0]):
        ytmp[i] = s[i] + h0 * f0[i]
    _F_call((M[0], outs), a + h0, ytmp, (w, mode), True, C, ds)
    for i in range(s.shape[0]):
        buf[i] = (ds[i] - f0[i]) / h0
    d2 = _wnorm(buf, s, s, rtol, atol)
    if max(d1, d2) <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / order)
    return mode, min(100.0 * h0, h1)


@njit(inline='always')
def _step_size(t, h, b, tg, ik, snap):
    """``(h, last, cut, ik)``: the step from t of at most h, to b where it (nearly) reaches it
    (``last``); with tabulated inputs (``snap``) ended on the last grid sample it reaches, or on
    the next one when that is only a little further (``cut``: the inputs kink at every sample, and
    no short step should straddle a kink); ``ik``: the first sample past t, carried along."""
    if t + 1.01 * h >= b:
        return b - t, True, False, ik
    if snap:
        n_g = tg.shape[0]
        while ik < n_g - 1 and tg[ik] <= t + 1e-13 * max(1.0, abs(t)):
            ik += 1
        j = ik
        while j < n_g - 1 and tg[j + 1] <= t + h:
            j += 1
        if tg[j] <= t + 1.1 * h and tg[j] < b:
            return tg[j] - t, False, True, ik
    return h, False, False, ik


@njit(inline='always')
def _stiff_step(sw):
    """``(sw, switched)`` after a DOPRI5 step held down by stability (Hairer's test): the 15th in
    a row switches to RODAS4."""
    cur, n_stiff, n_nonstiff, n_easy, n_att, n_rej = sw
    n_stiff += 1
    if n_stiff >= 15:
        return (0, 0, 0, 0, n_att, n_rej), True
    return (cur, n_stiff, 0, n_easy, n_att, n_rej), False


@njit(inline='always')
def _rejected(err, h, sw, method, h_rho, stats):
    """``(h, sw, switched)`` after a rejected attempt of size h (error norm err): the smaller step
    (a non-finite attempt shrinks hard), and for DOPRI5 under method 2 the stiffness detection (a
    rejection beyond DOPRI5's stability boundary, h_rho > 3.25, or 8 of 20 attempts rejected,
    counts as a stiff step). Counts the rejection and a switch in ``stats``."""
    stats[ST_REJECTED] += 1
    cur, n_stiff, n_nonstiff, n_easy, n_att, n_rej = sw
    if math.isfinite(err):
        h *= max(0.2, 0.9 * err ** (-1.0 / (4.0 if cur == 0 else 5.0)))
    else:
        h *= 0.25
    if not (method == 2 and cur == 1):
        return h, sw, False
    n_rej += 1
    n_att += 1
    if n_att >= 20:
        if n_rej >= 8:
            n_stiff = 15                      # many rejections: the explicit steps hover at a stability boundary
        n_att, n_rej = 0, 0
    sw = (cur, n_stiff, n_nonstiff, n_easy, n_att, n_rej)
    if h_rho > 3.25 or n_stiff >= 15:
        sw, switched = _stiff_step(sw)
        if switched:
            stats[ST_SWITCHES] += 1
        return h, sw, switched
    return h, sw, False


@njit(inline='always')
def _switch_after_step(sw, h_next, h_rho, how):
    """``(sw, h_next, switched, h_rho)`` after an accepted step of the method ``how = (method, ρ)``
    (nothing changes but under method 2): DOPRI5 while h·ρ stays
    inside its stability region, RODAS4 where the step size is held down by stability (Hairer's
    test in dopri5.f on h_rho, DOPRI5's estimate of h·ρ, and frequent rejections), back to DOPRI5
    when RODAS4's steps would be stable for it (h·ρ(J) < 2 for 20 steps; ρ by power iteration,
    computed by the caller after a RODAS4 step). h_rho is returned as the window's test left it."""
    method, rho = how
    if method != 2:
        return sw, h_next, False, h_rho
    cur, n_stiff, n_nonstiff, n_easy, n_att, n_rej = sw
    if cur == 1:
        n_att += 1
        if n_att >= 20:
            if n_rej >= 8:
                n_stiff = 14                  # and this step counts as the 15th stiff one
                h_rho = 4.0
            n_att, n_rej = 0, 0
        if h_rho > 3.25:
            sw, switched = _stiff_step((cur, n_stiff, n_nonstiff, n_easy, n_att, n_rej))
            return sw, h_next, switched, h_rho
        n_nonstiff += 1
        if n_nonstiff >= 6:
            n_stiff = 0
        return (cur, n_stiff, n_nonstiff, n_easy, n_att, n_rej), h_next, False, h_rho
    if not (h_next * rho < 2.0):
        return (cur, n_stiff, n_nonstiff, 0, n_att, n_rej), h_next, False, h_rho
    n_easy += 1
    if n_easy < 20:
        return (cur, n_stiff, n_nonstiff, n_easy, n_att, n_rej), h_next, False, h_rho
    if rho > 0.0:
        h_next = min(h_next, 2.5 / rho)
    return (1, 0, 0, 0, 0, 0), h_next, True, h_rho


@njit(inline='always')
def _proposal(err, h, cur, acc, rejected):
    """The size of the step after an accepted one of size h and error norm err (Gustafsson's
    predictive controller for RODAS, as rodas.f, from the last accepted step ``acc = (h_acc,
    err_acc)``; not above h after a rejection)."""
    h_acc, err_acc = acc
    fac = min(6.0, max(0.2, 0.9 * max(err, 1e-10) ** (-1.0 / (4.0 if cur == 0 else 5.0))))
    if cur == 0 and h_acc > 0.0 and not rejected:
        facg = (h_acc / h) * (max(err, 1e-10) ** 2 / max(err_acc, 1e-10)) ** 0.25 / 0.9
        facg = min(6.0, max(0.2, 1.0 / facg))
        fac = min(fac, facg)
    h_next = h * fac
    if rejected:
        h_next = min(h_next, h)
    return h_next


@njit(inline='always')
def _same_modes(now, mode) -> bool:
    """now == mode, element by element (np.array_equal makes a temporary array on every step)."""
    for k in range(mode.shape[0]):
        if now[k] != mode[k]:
            return False
    return True


@njit
def _first_switch(M, seg, C, step, buf, tol):
    """θ in (0, 1] of the earliest switching time inside the step ``step = (t, h, Q, now)`` (Q: its
    interpolant, now: the conditions at its end) of the frozen conditions that no longer hold at
    its end (located to ``tol``)."""
    t, h, Q, now = step
    mode = seg[1]
    th_ev = 2.0
    for k in range(mode.shape[0]):
        if now[k] != mode[k]:
            th = _locate(M, seg, C, k, (t, h, Q, 1.0), buf, tol)
            if th < th_ev:
                th_ev = th
    return th_ev


@njit
def _checked_grid(M, seg, C, step, arrays, tol, X):
    """The grid points inside a RODAS4 step much longer than the stiff time scales (``step = (t, h,
    t_end, have_f1, ig)``, from ig on): where its interpolant fails the check
    (:func:`_interpolant_fails`), each point before its end by a RODAS4 step of its own into X;
    returns the next grid index (the rest comes from the interpolant). ``arrays = (s, yn, ds, f0,
    fx, f1, buf, ym, J, E2, piv, K2, Q, Q2)``."""
    t, h, t_end, have_f1, ig = step
    s, yn, ds, f0, fx, f1, buf, ym, J, E2, piv, K2, Q, Q2 = arrays
    if _interpolant_fails(M, seg, C, (t, h, have_f1), (s, yn, ds, f0, fx, f1, buf, ym), (J, E2, piv, K2, Q, Q2), tol):
        ig = _grid_by_steps(M, seg, C, (t, h, t_end, ig), (s, ds, f0, fx, buf), (J, E2, piv, K2, Q, Q2),
                            (tol[0], tol[1], X))
    return ig


@njit
def _interpolant_fails(M, seg, C, step, vecs, mats, tol):
    """Whether RODAS4's continuous extension fails on the step ``step = (t, h, have_f1)``. It is
    of order 3 for non-stiff components only: on a step much longer than the stiff time scales
    (h·ρ(J) above the options' threshold) it can be off by far more than the tolerance
    (Prothero-Robinson with h·λ = −800: 1e-3 at rtol 1e-6). It is checked at the middle of the
    step, first against the cubic Hermite interpolant (y0, y1, f0, f1: f1 is the next step's f0
    anyway), and only where the two disagree against the method itself (a step of h/2 from the
    same point, Jacobian and ∂f/∂t). ``vecs = (s, yn, ds, f0, fx, f1, buf, ym)``, ``mats = (J, E2,
    piv, K2, Q, Q2)``."""
    t, h, have_f1 = step
    rtol, atol = tol
    s, yn, ds, f0, fx, f1, buf, ym = vecs
    J, E2, piv, K2, Q, Q2 = mats
    suspect = True
    _dense(Q, 0.5, buf)
    if have_f1:
        for i in range(s.shape[0]):
            ym[i] = 0.5 * (s[i] + yn[i]) + 0.125 * h * (f0[i] - f1[i]) - buf[i]
        suspect = _wnorm(ym, s, yn, rtol, atol) > 0.5
    if not suspect:
        return False
    _rodas_call(M, t, 0.5 * h, seg, C, (s, f0, fx, J, E2, piv, K2, ym, ds, Q2), tol)
    for i in range(s.shape[0]):
        buf[i] -= ym[i]
    if _wnorm(buf, s, ym, rtol, atol) > 0.5:
        C[13][ST_EXACT_GRID] += 1
        return True
    return False


@njit
def _grid_by_steps(M, seg, C, step, vecs, mats, run):
    """The grid points inside the step ``step = (t, h, t_end, ig)`` (before its end) where RODAS4's
    interpolant failed its check, each by a RODAS4 step of its own from t, into ``run``'s X; returns
    the next grid index. ``vecs = (s, ds, f0, fx, buf)``, ``mats = (J, E2, piv, K2, Q, Q2)``."""
    t, h, t_end, ig = step
    rtol, atol, X = run
    s, ds, f0, fx, buf = vecs
    J, E2, piv, K2, Q, Q2 = mats
    tg = C[0]
    while ig < tg.shape[0] and tg[ig] <= t_end:
        th = (tg[ig] - t) / h
        if th >= 1.0:
            break                             # (the step's end: from the interpolant)
        _rodas_call(M, t, th * h, seg, C, (s, f0, fx, J, E2, piv, K2, buf, ds, Q2), (rtol, atol))
        for i in range(s.shape[0]):
            X[i, ig] = buf[i]
        ig += 1
    return ig


@njit
def _restart(M, seg, C, t, arrays, events):
    """Stop a step at the switching time t (θ = ``events[0]`` on its interpolant Q: s there), flip
    the condition(s) of ``seg``'s mode that changed and restart: f0 = F(t, s) (``arrays = (Q, s,
    f0)``). ``(status, n_recent)``: OK, or a non-finite state, too many events, chattering
    (``events = (θ, opts, info, recent, n_recent)``: the options, the error info, the times of the
    last events and their count)."""
    th, opts, info, recent, n_recent = events
    Q, s, f0 = arrays
    w, mode = seg
    _dense(Q, th, s)
    if not _all_finite(s):
        info[0] = t
        return E_NONFINITE, n_recent
    _inputs(M[1], t, s, w, mode, True, C)
    now = M[4](t, C[10], C[12], w, C[8])
    stats = C[13]
    fired = -1
    for k in range(mode.shape[0]):
        if now[k] != mode[k]:
            fired = k
            mode[k] = now[k]
    if fired < 0:
        info[0] = t
        return E_STEP, n_recent              # cannot happen: the bracket ends where it changed
    stats[ST_EVENTS] += 1
    if stats[ST_EVENTS] > int(opts[2]):
        info[0], info[1] = t, fired
        return E_EVENTS, n_recent
    recent[n_recent % N_RECENT] = t
    n_recent += 1
    if n_recent >= N_RECENT and t - recent[n_recent % N_RECENT] < 1e-6 * max(1.0, abs(t)):
        info[0], info[1] = t, fired
        return E_CHATTER, n_recent
    _F_call((M[0], M[1]), t, s, seg, True, C, f0)
    return OK, n_recent


def kernel_signature():
    """The explicit signature of :func:`integrate` (its function arguments as FunctionType)."""
    fr, fj = T.FunctionType(SIG_RHS), T.FunctionType(SIG_JAC)
    fc, fm = T.FunctionType(SIG_CROSS), T.FunctionType(SIG_MODES)
    problem = T.Tuple((A1, A2, A1, A2, A1, A1, T.int64, A2, A1, A1, I1, A1, A1, A1, F8, A1, A1))
    return T.int64(fr, fr, fj, fc, fm, problem, T.Tuple((A2, I1, A1)))


@njit(kernel_signature(), cache=True, nogil=True)     # (threads of a sweep run in parallel)
def integrate(rhs, outs, jac, cross, modes, problem, out):
    """Integrate over the segments ``cuts`` (held known inputs ``Wseg[k]`` on segment k) and write
    the states on the grid ``tg`` into ``X``; returns a status code (OK or an error; ``info``
    says when, and which condition). ``problem = (tg, U, cuts, Wseg, P, y0, n_x, pid, ref_t, ref_v,
    ref_off, u_start, u_scale, x_scale, rtol, atol, opts)``, ``out = (X, stats, info)``.

    ``opts``: [method (0 RODAS4, 1 DOPRI5, 2 DOPRI5 switching to RODAS4 where stiff), largest
    step, most events, most steps, first step (0: estimated), event time tolerance (relative to
    max(1, |t|)), end steps on the grid samples (tabulated inputs kink there), h·ρ above which
    RODAS4's interpolant is checked (inf: never)]."""
    tg, U, cuts, Wseg, P, y0, n_x, pid, ref_t, ref_v, ref_off, u_start, u_scale, x_scale, rtol, atol, opts = problem
    X, stats, info = out
    n_s = y0.shape[0]
    C = (tg, U, pid, ref_t, ref_v, ref_off, u_start, np.zeros(1 + pid.shape[0], dtype=np.int64), P, n_x,
         np.empty(n_x), np.empty(n_s - n_x), np.empty(u_start.shape[0]), stats)
    V = (y0.copy(), np.empty(n_s), np.empty(n_s), np.empty(n_s), np.empty(n_s), np.empty(n_s), np.empty(n_s),
         np.empty(n_s), np.empty(n_s))
    Wm = (np.zeros((n_s, n_s)), np.zeros((n_s, n_s)), np.zeros(n_s, dtype=np.int64), np.zeros((7, n_s)),
          np.zeros((5, n_s)), np.zeros((n_s, n_s)), np.zeros((7, n_s)), np.zeros((5, n_s)), np.zeros(1),
          np.full(n_s, 1.0 / math.sqrt(n_s)), np.empty(n_s))
    for i in range(n_s):
        X[i, 0] = y0[i]
    run = (rtol, atol, (u_scale, x_scale), opts, X, info, np.full(N_RECENT, -math.inf))
    # carried from segment to segment: h, steps, the next grid point, the next sample, the events
    # so far, the method switching's state sw, the conditions (none before the first segment)
    i0 = np.int64(0)                               # (typed as the carry _segment returns: one compile)
    carry = (opts[4], i0, i0 + 1, i0, i0, (i0 if int(opts[0]) == 0 else i0 + 1, i0, i0, i0, i0, i0),
             np.zeros(0, dtype=np.bool_))
    for k in range(cuts.shape[0] - 1):
        status, carry = _segment((rhs, outs, jac, cross, modes), Wseg[k], C, (cuts[k], cuts[k + 1]), (V, Wm), run,
                                 carry)
        if status != OK:
            return status
    s = V[0]
    for ig in range(carry[2], tg.shape[0]):        # (grid points within rounding of the end)
        for i in range(n_s):
            X[i, ig] = s[i]
    info[2] = carry[0]
    return OK
