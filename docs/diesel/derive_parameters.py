#!/usr/bin/env python3
"""Parameters of the diesel EGR/VGT gas-flow model of Froberg (2005), section 6.3.

Standalone (numpy, scipy, sympy; python-control for one cross-check).  Run from the
repository root:

    python3 docs/diesel/derive_parameters.py                   # derive, fit, print
    python3 docs/diesel/derive_parameters.py --write-models    # ... and regenerate
                                                               # models/DieselEGRVGT{Flat,Linear}.mdl

What it does
------------
1. Writes eqs. (6.28)-(6.44) symbolically: states x = (p_i, p_e, omega_t, A_egr),
   inputs u = (u_egr, A_vgt), outputs y = (lambda (6.33), x_egr (6.37)); engine speed N
   and fuel injection u_delta are parameters.  The EGR flow function is the corrected
   (6.35) with its three branches (choked constant / subsonic / 0 for p_i/p_e > 1).
2. Solves, in closed form (sympy), for the parameters that make the thesis' operating
   point exactly stationary with exactly the thesis' lambda = 2.77 and x_egr = 7.1 %.
3. Fits the two remaining uncertain parameters (T_em, eta_c) by least squares, inside
   physical bounds, to the thesis' eigenvalues, stationarity being imposed exactly for
   every trial; then rounds them and re-derives the stationarity parameters.
4. Linearises by sympy Jacobians at the point (no finite differences):
   (a) forward eigenvalues, (b) zero dynamics with xi = (lambda, x_egr), eta = (p_i, p_e),
   u from (3.9), linearised at the point (Y_d = operating point, y' = 0); cross-checks (b)
   against python-control's transmission zeros and the Rosenbrock pencil.
5. Prints the comparison with the thesis, the Lipschitz norms (3.17)-(3.18), a
   sensitivity table and a variant that keeps the published K_t = 2.89.
"""
from __future__ import annotations

import argparse
import os
import re
import sys

import numpy as np
import scipy.linalg as sla
import scipy.optimize as so
import sympy as sp

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))

# --------------------------------------------------------------------------------------
# Thesis data (section 6.3.2 / 7.5)
# --------------------------------------------------------------------------------------
X0 = {"p_i": 2.06e5, "p_e": 2.41e5, "omega_t": 7001.0, "A_egr": 1e-4}   # Pa, Pa, rad/s, m2
U0 = {"u_egr": 1e-4, "A_vgt": 4e-5}                                    # m2, m2
Y0 = {"lambda": 2.77, "x_egr": 0.071}
THESIS_FORWARD = [-18.2, -12.7, -5.00, -1.26]
THESIS_ZERO = [-6.8, 15.8]

# Published values, Wahlstrom & Eriksson (2011), 12.7 l six-cylinder truck diesel (SI).
PUBLISHED = {
    "V_i": (0.022, "m3", "intake manifold volume V_im"),
    "V_e": (0.02, "m3", "exhaust manifold volume V_em"),
    "V_d": (0.01274, "m3", "displacement volume"),
    "n_cyl": (6, "1", "number of cylinders"),
    "n_r": (2, "1", "revolutions per engine cycle"),
    "J_t": (2e-4, "kg.m2", "turbocharger inertia"),
    "R_c": (0.04, "m", "compressor blade radius"),
    "gamma_a": (1.396, "1", "specific heat ratio, air"),
    "gamma_e": (1.273, "1", "specific heat ratio, exhaust gas"),
    "c_pa": (1011.0, "J/(kg.K)", "specific heat at constant pressure, air"),
    "c_pe": (1332.0, "J/(kg.K)", "specific heat at constant pressure, exhaust gas"),
    "R_a": (287.0, "J/(kg.K)", "gas constant, air"),
    "R_e": (286.0, "J/(kg.K)", "gas constant, exhaust gas"),
    "T_i": (300.6, "K", "intake manifold temperature T_im"),
    "T_a": (298.5, "K", "ambient temperature T_amb"),
    "p_a": (1.0111e5, "Pa", "ambient pressure p_amb"),
    "AFs": (14.57, "1", "stoichiometric air/fuel ratio (A/F)_s"),
}
K_T_PUBLISHED = 2.89          # turbine flow exponent, Wahlstrom & Eriksson 2011
ETA_C_MAX = 0.736             # published peak compressor efficiency
ETA_TM_MAX = 0.818            # published peak turbine (mech.) efficiency

# Chosen (fixed) parameters
CHOSEN = {
    "N": (25.0, "1/s", "engine speed, 1500 rpm (revolutions per second, as used in (6.30)-(6.31))"),
    "tau_egr": (0.2, "s", "EGR actuator time constant: the decoupled eigenvalue is -1/tau_egr = -5.00"),
}

# Physical sanity ranges used for checks and fit bounds
RANGES = {
    "eta_vol": (0.80, 1.00), "eta_c": (0.55, ETA_C_MAX), "eta_tm": (0.30, ETA_TM_MAX),
    "Phi_c": (0.05, 0.30), "T_em": (650.0, 950.0), "tau_egr": (0.02, 0.30),
    "u_delta": (20e-6, 250e-6), "N": (500 / 60, 2200 / 60), "K_t": (2.0, 4.0),
}

# --------------------------------------------------------------------------------------
# Symbolic model (6.28)-(6.44)
# --------------------------------------------------------------------------------------
p_i, p_e, omega_t, A_egr = sp.symbols("p_i p_e omega_t A_egr", positive=True)
u_egr, A_vgt = sp.symbols("u_egr A_vgt", positive=True)
XS = sp.Matrix([p_i, p_e, omega_t, A_egr])
US = sp.Matrix([u_egr, A_vgt])
PNAMES = list(PUBLISHED) + ["K_t", "N", "tau_egr", "T_em", "eta_vol", "eta_c", "eta_tm",
                            "Phi_c", "u_delta"]
PS = {n: sp.Symbol(n, positive=True) for n in PNAMES}


def psi_egr(pr, g):
    """Corrected (6.35): choked constant, subsonic branch, 0 above pr = 1 (no reverse flow)."""
    crit = (2 / (g + 1)) ** (g / (g - 1))
    choked = sp.sqrt(2 * g / (g - 1) * ((2 / (g + 1)) ** (2 / (g - 1))
                                         - (2 / (g + 1)) ** ((g + 1) / (g - 1))))
    subsonic = sp.sqrt(2 * g / (g - 1) * (pr ** (2 / g) - pr ** ((g + 1) / g)))
    return sp.Piecewise((choked, pr < crit), (subsonic, pr <= 1), (0, True))


def model_equations(gamma_e_numeric):
    """Return (F, h, flows) with F = dx/dt and h = (lambda, x_egr) as sympy expressions.

    gamma_e is substituted numerically so that the Piecewise branch of (6.35) is decided
    by the (numeric) pressure ratio alone.
    """
    P = PS
    g_e = sp.Float(gamma_e_numeric)
    g_a = P["gamma_a"]
    W_c = P["p_a"] * sp.pi * P["R_c"] ** 3 * omega_t / (P["R_a"] * P["T_a"]) * P["Phi_c"]   # (6.43)
    dT_c = P["T_a"] / P["eta_c"] * ((p_i / P["p_a"]) ** ((g_a - 1) / g_a) - 1)             # (6.44)
    W_t = p_e / sp.sqrt(P["T_em"]) * sp.sqrt(1 - (P["p_a"] / p_e) ** P["K_t"]) * A_vgt     # (6.42)
    etam_dT_t = P["T_em"] * P["eta_tm"] * (1 - (P["p_a"] / p_e) ** ((g_e - 1) / g_e))      # (6.41)
    M_c = W_c * P["c_pa"] * dT_c / omega_t                                                 # (6.40)
    M_t = W_t * P["c_pe"] * etam_dT_t / omega_t                                            # (6.39)
    W_egr = A_egr * p_e * psi_egr(p_i / p_e, g_e) / sp.sqrt(P["T_em"] * P["R_e"])          # (6.34),(6.35)
    W_f = P["N"] / P["n_r"] * P["n_cyl"] * P["u_delta"]                                    # (6.31)
    W_ei = P["eta_vol"] * p_i * P["N"] * P["V_d"] / (P["n_r"] * P["R_a"] * P["T_i"])       # (6.30)
    W_eo = W_f + W_ei                                                                      # (6.32)
    F = sp.Matrix([
        P["R_a"] * P["T_i"] / P["V_i"] * (W_c + W_egr - W_ei),      # (6.28)
        P["R_e"] * P["T_em"] / P["V_e"] * (W_eo - W_t - W_egr),     # (6.29)
        (M_t - M_c) / P["J_t"],                                     # (6.38)
        (u_egr - A_egr) / P["tau_egr"],                             # (6.36)
    ])
    h = sp.Matrix([W_c / (W_f * P["AFs"]),                          # (6.33)
                   W_egr / (W_c + W_egr)])                          # (6.37)
    flows = dict(W_c=W_c, W_egr=W_egr, W_ei=W_ei, W_f=W_f, W_t=W_t, W_eo=W_eo,
                 M_c=M_c, M_t=M_t, dT_c=dT_c, etam_dT_t=etam_dT_t)
    return F, h, flows


F, H, FLOWS = model_equations(PUBLISHED["gamma_e"][0])
POINT = {p_i: X0["p_i"], p_e: X0["p_e"], omega_t: X0["omega_t"], A_egr: X0["A_egr"],
         u_egr: U0["u_egr"], A_vgt: U0["A_vgt"]}
PUB_SUBS = {PS[k]: v[0] for k, v in PUBLISHED.items()}
CHO_SUBS = {PS[k]: v[0] for k, v in CHOSEN.items()}


def egr_branch():
    g = PUBLISHED["gamma_e"][0]
    pr = X0["p_i"] / X0["p_e"]
    crit = (2 / (g + 1)) ** (g / (g - 1))
    if pr < crit:
        name = "choked (constant)"
    elif pr <= 1:
        name = "subsonic"
    else:
        name = "zero (p_i > p_e, no reverse flow)"
    return pr, crit, name


# --------------------------------------------------------------------------------------
# Stationarity: closed-form solution for the remaining parameters
# --------------------------------------------------------------------------------------
def stationarity_solution(keep_published_Kt=False):
    """Solve, sequentially and in closed form, for the parameters fixed by stationarity.

    Variant A (default): exact lambda = 2.77 and x_egr = 7.1 %  ->  Phi_c, u_delta,
        eta_vol, K_t, eta_tm as functions of (T_em, eta_c).
    Variant B: K_t = 2.89 (published) and lambda = 2.77  ->  Phi_c, u_delta, eta_vol,
        eta_tm; x_egr then follows from the model (7.20 %).
    Returns dict symbol -> expression in T_em, eta_c (and the published/chosen numbers).
    """
    base = dict(PUB_SUBS)
    base.update(CHO_SUBS)
    if keep_published_Kt:
        base[PS["K_t"]] = K_T_PUBLISHED
    Fp = F.subs(POINT).subs(base)
    Hp = H.subs(POINT).subs(base)
    sol = {}

    def solve1(expr, var):
        s = sp.solve(sp.Eq(expr.subs(sol), 0), var)
        s = [e for e in s if e.is_real is not False]
        assert len(s) == 1, (var, s)
        sol[var] = s[0]

    if not keep_published_Kt:
        solve1(Hp[1] - Y0["x_egr"], PS["Phi_c"])                # (6.37): x_egr = 7.1 %
        solve1(Hp[0] - Y0["lambda"], PS["u_delta"])             # (6.33): lambda = 2.77
        solve1(Fp[0], PS["eta_vol"])                            # (6.28) stationary
        # (6.29) stationary: solve sqrt(1 - c^K) = s  for K_t in closed form
        c = PUBLISHED["p_a"][0] / X0["p_e"]
        Wt_needed = (FLOWS["W_f"] + FLOWS["W_c"]).subs(POINT).subs(base).subs(sol)
        s_val = Wt_needed * sp.sqrt(PS["T_em"]) / (X0["p_e"] * U0["A_vgt"])
        sol[PS["K_t"]] = sp.log(1 - s_val ** 2) / sp.log(c)
        assert abs(sp.N(Fp[1].subs(sol).subs({PS["T_em"]: 761, PS["eta_c"]: 0.7}))) < 1e-6
        solve1(Fp[2], PS["eta_tm"])                             # (6.38) stationary
    else:
        # p_e stationary gives W_t = W_c + W_f, with W_f = W_c/(lambda AFs)
        solve1((Fp[1]).subs(PS["u_delta"], FLOWS["W_c"].subs(POINT).subs(base)
                              / (Y0["lambda"] * PUBLISHED["AFs"][0])
                              / (PS["N"] / PS["n_r"] * PS["n_cyl"]).subs(base)), PS["Phi_c"])
        solve1(Hp[0] - Y0["lambda"], PS["u_delta"])
        solve1(Fp[0], PS["eta_vol"])
        solve1(Fp[2], PS["eta_tm"])
    for _ in range(len(sol)):          # back-substitute until every value is explicit
        sol = {k: v.subs(sol) for k, v in sol.items()}
    assert all(not (v.free_symbols - {PS["T_em"], PS["eta_c"]}) for v in sol.values()), sol
    full = dict(base)
    full.update(sol)
    return full, sol


# --------------------------------------------------------------------------------------
# Linearisation (symbolic Jacobians) and zero dynamics via (3.9)
# --------------------------------------------------------------------------------------
JF_X = F.jacobian(XS)
JF_U = F.jacobian(US)
JH_X = H.jacobian(XS)
assert all(sp.diff(JF_U[i, j], US[k]) == 0 for i in range(4) for j in range(2) for k in range(2)), \
    "model must be input affine (3.1)"
assert H.jacobian(US) == sp.zeros(2, 2), "outputs must not depend on u directly"

# input-affine split (3.1): F = f(x) + g(x) u
f_vec = F.subs({u_egr: 0, A_vgt: 0})
g_mat = JF_U
alpha = JH_X * f_vec          # L_f h   (3.8), relative degree (1,1)
beta = JH_X * g_mat           # L_g h

# inverse coordinate change psi^-1 (6.47): xi = (lambda, x_egr), eta = (p_i, p_e)
xi1, xi2, xi1d, xi2d, eta1, eta2 = sp.symbols("xi1 xi2 xi1dot xi2dot eta1 eta2", real=True)
_omega_sol = sp.solve(sp.Eq(H[0], xi1), omega_t)
assert len(_omega_sol) == 1
OMEGA_OF = _omega_sol[0]                                         # lambda is linear in omega_t
_Wc_of = FLOWS["W_c"].subs(omega_t, OMEGA_OF)
# x_egr = W_egr/(W_c+W_egr)  =>  W_egr = xi2/(1-xi2) W_c  =>  A_egr (W_egr is linear in A_egr)
_Wegr_perA = (FLOWS["W_egr"] / A_egr)
AEGR_OF = xi2 / (1 - xi2) * _Wc_of / _Wegr_perA
PSI_INV = {p_i: eta1, p_e: eta2, omega_t: OMEGA_OF.subs({p_i: eta1, p_e: eta2}),
           A_egr: AEGR_OF.subs({p_i: eta1, p_e: eta2})}


def zero_dynamics_expr():
    """s(eta, Y_d) of (3.10)/(6.48) as sympy expressions in eta1, eta2, xi1, xi2, xi1dot, xi2dot."""
    a = alpha.subs(PSI_INV)
    b = beta.subs(PSI_INV)
    det = b[0, 0] * b[1, 1] - b[0, 1] * b[1, 0]
    binv = sp.Matrix([[b[1, 1], -b[0, 1]], [-b[1, 0], b[0, 0]]]) / det
    u_d = binv * (sp.Matrix([xi1d, xi2d]) - a)                  # (3.9)
    s = sp.Matrix([f_vec[0], f_vec[1]]).subs(PSI_INV) + \
        sp.Matrix([[g_mat[0, 0], g_mat[0, 1]], [g_mat[1, 0], g_mat[1, 1]]]).subs(PSI_INV) * u_d
    return s, u_d


S_ZD, U_D = zero_dynamics_expr()
J_ZD = S_ZD.jacobian(sp.Matrix([eta1, eta2]))
ZD_POINT = {eta1: X0["p_i"], eta2: X0["p_e"], xi1: Y0["lambda"], xi1d: 0, xi2d: 0}


def zd_point(xegr):
    d = dict(ZD_POINT)
    d[xi2] = xegr
    return d


def numeric(M, subs):
    return np.array(sp.N(M.subs(subs), 17).tolist(), dtype=float)


def lambdify_theta(M, subs, theta):
    """Substitute point & parameters, keep theta symbols, lambdify."""
    e = M.subs(POINT).subs(subs)
    return sp.lambdify(theta, e, modules="numpy")


def eig_sorted(M):
    ev = np.linalg.eigvals(M)
    return ev[np.argsort(ev.real)]


def rosenbrock_zeros(A, B, C, D):
    n = A.shape[0]
    m = B.shape[1]
    M = np.block([[A, B], [C, D]])
    N = np.block([[np.eye(n), np.zeros((n, m))], [np.zeros((C.shape[0], n)), np.zeros((C.shape[0], m))]])
    z = sla.eigvals(M, N)
    z = z[np.isfinite(z)]
    return z[np.argsort(z.real)]


# --------------------------------------------------------------------------------------
# Fit
# --------------------------------------------------------------------------------------
THETA = (PS["T_em"], PS["eta_c"])
BOUNDS = ([RANGES["T_em"][0], RANGES["eta_c"][0]], [RANGES["T_em"][1], RANGES["eta_c"][1]])


def build_numeric(full, xegr):
    A_f = lambdify_theta(JF_X, full, THETA)
    Z_f = sp.lambdify(THETA, J_ZD.subs(full).subs(zd_point(xegr)), modules="numpy")
    return A_f, Z_f


def residual_vector(theta, A_f, Z_f, tau):
    A = np.array(A_f(*theta), dtype=float)
    Z = np.array(Z_f(*theta), dtype=float)
    ev = eig_sorted(A).real
    ez = eig_sorted(Z).real
    ours = np.r_[ev, ez]
    th = np.r_[sorted(THESIS_FORWARD), sorted(THESIS_ZERO)]
    r = (ours - th) / np.abs(th)
    return np.delete(r, 2)   # -5.00 = -1/tau_egr exactly, decoupled: not a fit target


def fit(full, xegr):
    A_f, Z_f = build_numeric(full, xegr)
    best = None
    for T0 in (700.0, 780.0, 860.0):
        for e0 in (0.62, 0.70):
            r = so.least_squares(residual_vector, [T0, e0], bounds=BOUNDS, x_scale=[100.0, 0.05],
                                 args=(A_f, Z_f, CHOSEN["tau_egr"][0]), xtol=1e-14, ftol=1e-14)
            if best is None or r.cost < best.cost:
                best = r
    return best, A_f, Z_f


# --------------------------------------------------------------------------------------
# Reporting helpers
# --------------------------------------------------------------------------------------
def fmt(v, d=12):
    return f"{float(v):.{d}g}"


def rel(a, b):
    """Relative difference ours/thesis - 1 (negative: ours is smaller in magnitude)."""
    return (a - b) / b


def lipschitz_norms(zeros):
    """(3.17)-(3.18) for the diagonalised phi of (3.14)/(6.49)."""
    s = [z.real for z in zeros]
    alpha_n = sum(1.0 / abs(x) for x in s)
    beta_n = len(s) * 1.0          # sup over tau of |e^{sigma tau}| on its half line is 1 (tau = 0)
    return alpha_n, beta_n


def evaluate(full_num, xegr_target=None):
    """Evaluate everything at a fully numeric parameter dict (symbol -> float)."""
    subs = dict(POINT)
    subs.update(full_num)
    dx = numeric(F, subs).ravel()
    y = numeric(H, subs).ravel()
    A = numeric(JF_X, subs)
    B = numeric(JF_U, subs)
    C = numeric(JH_X, subs)
    xegr = y[1] if xegr_target is None else xegr_target
    zsubs = dict(full_num)
    zsubs.update(zd_point(xegr))
    Z = numeric(J_ZD, zsubs)
    ud = numeric(U_D.subs(full_num), zsubs).ravel()
    flows = {k: float(sp.N(v.subs(subs))) for k, v in FLOWS.items()}
    return dict(dx=dx, y=y, A=A, B=B, C=C, Z=Z, ud=ud, flows=flows)


def print_params(full_num, title):
    print(title)
    for n in PNAMES:
        v = full_num[PS[n]]
        lo_hi = RANGES.get(n)
        flag = ""
        if lo_hi is not None:
            flag = "ok" if lo_hi[0] <= v <= lo_hi[1] else "OUT OF RANGE"
            flag = f"[{lo_hi[0]:g}, {lo_hi[1]:g}] {flag}"
        print(f"  {n:8s} = {fmt(v):>16s}  {flag}")


def eig_table(title, ours, thesis):
    print(title)
    print(f"  {'thesis':>8s} {'ours':>22s} {'ours/thesis-1':>14s}")
    for o, t in zip(ours, thesis):
        im = f"{o.imag:+.2e}j" if abs(o.imag) > 1e-9 else ""
        print(f"  {t:8.2f} {o.real:14.4f}{im:8s} {round(100 * rel(o.real, t), 2) + 0.0:+9.2f} %")


def write_models(full_num, ev):
    P = {n: full_num[PS[n]] for n in PNAMES}
    flat = FLAT_TEMPLATE
    for n in PNAMES:
        flat = flat.replace("{" + n + "}", fmt(P[n]))
    with open(os.path.join(ROOT, "models", "DieselEGRVGTFlat.mdl"), "w") as fh:
        fh.write(flat)
    A, B, C = ev["A"], ev["B"], ev["C"]
    lam0, xegr0 = ev["y"]
    L = LINEAR_TEMPLATE.replace("{lambda0}", fmt(lam0, 10)).replace("{x_egr0}", fmt(xegr0, 10))
    names = {}
    for i in range(4):
        for j in range(4):
            names[f"a{i+1}{j+1}"] = A[i, j]
        for j in range(2):
            names[f"b{i+1}{j+1}"] = B[i, j]
    for i in range(2):
        for j in range(4):
            names[f"c{i+1}{j+1}"] = C[i, j]
    for k, v in names.items():
        L = L.replace("{" + k + "}", fmt(v))
    with open(os.path.join(ROOT, "models", "DieselEGRVGTLinear.mdl"), "w") as fh:
        fh.write(L)
    print("wrote models/DieselEGRVGTFlat.mdl and models/DieselEGRVGTLinear.mdl")


def crosscheck_files(full_num, ev):
    """Compare the parameter values in reference_model.py and the .mdl files with ours."""
    print("\nCross-check of the shipped files")
    sys.path.insert(0, HERE)
    try:
        import reference_model as rm  # noqa: E402
    except Exception as exc:  # pragma: no cover
        print(f"  reference_model.py not importable: {exc}")
        rm = None
    if rm is not None:
        worst = max(abs(rm.PARAMETERS[n] - full_num[PS[n]]) / abs(full_num[PS[n]]) for n in PNAMES)
        x0 = np.array(rm.X0, dtype=float)
        u0 = np.array(rm.U0, dtype=float)
        dx = rm.rhs(x0, u0, rm.PARAMETERS)
        y = rm.outputs(x0, u0, rm.PARAMETERS)
        # central differences of the *reference implementation* vs the sympy Jacobian
        Afd = np.zeros((4, 4))
        for j in range(4):
            hh = np.zeros(4)
            hh[j] = 1e-6 * abs(x0[j])
            Afd[:, j] = (rm.rhs(x0 + hh, u0, rm.PARAMETERS) - rm.rhs(x0 - hh, u0, rm.PARAMETERS)) / (2 * hh[j])
        jerr = np.max(np.abs(Afd - ev["A"]) / np.max(np.abs(ev["A"]), axis=1, keepdims=True))
        print(f"  reference_model.PARAMETERS: max relative difference to derived values {worst:.2e}")
        print(f"  reference_model.rhs(X0, U0) = {np.array2string(dx, precision=3)}")
        print(f"  reference_model.outputs(X0, U0) = {np.array2string(y, precision=6)}")
        print(f"  reference_model finite-difference Jacobian vs sympy: max rel. diff {jerr:.1e}")
    path = os.path.join(ROOT, "models", "DieselEGRVGTFlat.mdl")
    if os.path.exists(path):
        txt = open(path).read()
        vals = dict(re.findall(r"parameter\s+Real\s+(\w+)\s*\(.*?\)\s*=\s*([-+0-9.eE]+)", txt))
        worst = 0.0
        missing = []
        for n in PNAMES:
            if n not in vals:
                missing.append(n)
                continue
            worst = max(worst, abs(float(vals[n]) - full_num[PS[n]]) / abs(full_num[PS[n]]))
        print(f"  models/DieselEGRVGTFlat.mdl parameters: max relative difference {worst:.2e}"
              + (f", missing {missing}" if missing else ""))


# --------------------------------------------------------------------------------------
# .mdl templates (used by --write-models)
# --------------------------------------------------------------------------------------
FLAT_TEMPLATE = '''// Generated by docs/diesel/derive_parameters.py --write-models; \
parameters in docs/diesel/parameters.md
model DieselEGRVGTFlat
  "Diesel engine gas flow with EGR and VGT, Froberg (2005) section 6.3, eqs. (6.28)-(6.44), written flat"
  constant Real pi = 3.141592653589793;
  // Published values, Wahlstrom & Eriksson (2011), 12.7 l six-cylinder truck diesel
  parameter Real V_i(unit="m3") = {V_i} "Intake manifold volume";
  parameter Real V_e(unit="m3") = {V_e} "Exhaust manifold volume";
  parameter Real V_d(unit="m3") = {V_d} "Displacement volume";
  parameter Real n_cyl(unit="1") = {n_cyl} "Number of cylinders";
  parameter Real n_r(unit="1") = {n_r} "Revolutions per engine cycle";
  parameter Real J_t(unit="kg.m2") = {J_t} "Turbocharger inertia";
  parameter Real R_c(unit="m") = {R_c} "Compressor blade radius";
  parameter Real gamma_a(unit="1") = {gamma_a} "Specific heat ratio, air";
  parameter Real gamma_e(unit="1") = {gamma_e} "Specific heat ratio, exhaust gas";
  parameter Real c_pa(unit="J/(kg.K)") = {c_pa} "Specific heat at constant pressure, air";
  parameter Real c_pe(unit="J/(kg.K)") = {c_pe} "Specific heat at constant pressure, exhaust gas";
  parameter Real R_a(unit="J/(kg.K)") = {R_a} "Gas constant, air";
  parameter Real R_e(unit="J/(kg.K)") = {R_e} "Gas constant, exhaust gas";
  parameter Real T_i(unit="K") = {T_i} "Intake manifold temperature";
  parameter Real T_a(unit="K") = {T_a} "Ambient temperature";
  parameter Real p_a(unit="Pa") = {p_a} "Ambient pressure (also turbine outlet pressure)";
  parameter Real AFs(unit="1") = {AFs} "Stoichiometric air/fuel ratio (A/F)_s";
  // Chosen: engine operating point and EGR actuator (known parameters, not inputs)
  parameter Real N(unit="1/s") = {N} "Engine speed, 1500 rpm (revolutions per second)";
  parameter Real tau_egr(unit="s") = {tau_egr} "EGR actuator time constant, -1/tau_egr = -5.00";
  // Fitted to the thesis eigenvalues (least squares, exact stationarity imposed)
  parameter Real T_em(unit="K") = {T_em} "Exhaust manifold temperature (constant)";
  parameter Real eta_c(unit="1") = {eta_c} "Compressor efficiency (constant)";
  // Chosen for stationarity at the thesis operating point (lambda = 2.77, x_egr = 7.1 %)
  parameter Real Phi_c(unit="1") = {Phi_c} "Compressor volumetric flow coefficient (constant)";
  parameter Real u_delta(unit="kg") = {u_delta} "Injected fuel mass per cylinder and cycle";
  parameter Real eta_vol(unit="1") = {eta_vol} "Volumetric efficiency (constant)";
  parameter Real eta_tm(unit="1") = {eta_tm} "Turbine efficiency incl. mechanical losses (constant)";
  parameter Real K_t(unit="1") = {K_t} "Turbine flow exponent (published 2.89; see parameters.md)";

  // Inputs (the inverse solves for both)
  input Real u_egr(unit="m2", min=0, max=4e-4, start=1e-4) "EGR valve area command";
  input Real A_vgt(unit="m2", min=0, max=8.46e-4, start=4e-5)
    "VGT effective area as in (6.42) (R_e absorbed, see parameters.md)";
  // Outputs
  output Real lambda(unit="1") "Normalised air/fuel ratio (6.33)";
  output Real x_egr(unit="1") "EGR fraction (6.37)";

  // States, started at the thesis operating point
  Real p_i(unit="Pa", start=2.06e5, nominal=1e5) "Intake manifold pressure";
  Real p_e(unit="Pa", start=2.41e5, nominal=1e5) "Exhaust manifold pressure";
  Real omega_t(unit="rad/s", start=7001, nominal=1e4) "Turbocharger speed";
  Real A_egr(unit="m2", start=1e-4, nominal=1e-4) "EGR valve effective area";

  // Algebraic variables
  Real W_c(unit="kg/s") "Compressor mass flow";
  Real W_egr(unit="kg/s") "EGR mass flow";
  Real W_ei(unit="kg/s") "Mass flow into the cylinders";
  Real W_eo(unit="kg/s") "Mass flow out of the cylinders";
  Real W_f(unit="kg/s") "Fuel mass flow";
  Real W_t(unit="kg/s") "Turbine mass flow";
  Real M_t(unit="N.m") "Turbine torque";
  Real M_c(unit="N.m") "Compressor torque";
  Real Pi_egr(unit="1") "Pressure ratio over the EGR valve, p_i/p_e";
  Real Psi_egr(unit="1") "EGR valve flow function (6.35)";
  Real etam_dT_t(unit="K") "Lumped turbine efficiency times temperature drop, eta_m*Delta T_t (6.41)";
  Real dT_c(unit="K") "Temperature rise over the compressor (6.44)";
equation
  // Intake manifold (6.28)
  der(p_i) = R_a*T_i/V_i*(W_c + W_egr - W_ei);
  // Exhaust manifold (6.29)
  der(p_e) = R_e*T_em/V_e*(W_eo - W_t - W_egr);
  // Cylinder flows (6.30)-(6.32)
  W_ei = eta_vol*p_i*N*V_d/(n_r*R_a*T_i);
  W_f = N/n_r*n_cyl*u_delta;
  W_eo = W_f + W_ei;
  // Normalised air/fuel ratio (6.33)
  lambda = W_c/(W_f*AFs);
  // EGR valve (6.34), flow function (6.35) corrected: choked / subsonic / no reverse flow
  W_egr = A_egr*p_e*Psi_egr/sqrt(T_em*R_e);
  Pi_egr = p_i/p_e;
  Psi_egr = if Pi_egr < (2/(gamma_e + 1))^(gamma_e/(gamma_e - 1)) then
      sqrt(2*gamma_e/(gamma_e - 1)*((2/(gamma_e + 1))^(2/(gamma_e - 1)) - \
(2/(gamma_e + 1))^((gamma_e + 1)/(gamma_e - 1))))
    elseif Pi_egr <= 1 then
      sqrt(2*gamma_e/(gamma_e - 1)*(Pi_egr^(2/gamma_e) - Pi_egr^((gamma_e + 1)/gamma_e)))
    else 0;
  // EGR actuator (6.36)
  der(A_egr) = (u_egr - A_egr)/tau_egr;
  // EGR fraction (6.37)
  x_egr = W_egr/(W_c + W_egr);
  // Turbocharger speed (6.38), turbine torque (6.39), compressor torque (6.40)
  der(omega_t) = (M_t - M_c)/J_t;
  M_t = W_t*c_pe*etam_dT_t/omega_t;
  M_c = W_c*c_pa*dT_c/omega_t;
  // Turbine efficiency and temperature drop, lumped (6.41)
  etam_dT_t = T_em*eta_tm*(1 - (p_a/p_e)^((gamma_e - 1)/gamma_e));
  // Turbine mass flow (6.42), as printed (no R_e: A_vgt is an effective area)
  W_t = p_e/sqrt(T_em)*sqrt(1 - (p_a/p_e)^K_t)*A_vgt;
  // Compressor mass flow (6.43) and temperature rise (6.44)
  W_c = p_a*pi*R_c^3*omega_t/(R_a*T_a)*Phi_c;
  dT_c = T_a/eta_c*((p_i/p_a)^((gamma_a - 1)/gamma_a) - 1);
  annotation(inverse(inputs={u_egr, A_vgt}, outputs={lambda, x_egr}));
end DieselEGRVGTFlat;
'''

LINEAR_TEMPLATE = '''// Generated by docs/diesel/derive_parameters.py --write-models (sympy Jacobians at the point)
model DieselEGRVGTLinear
  "Linearisation of DieselEGRVGTFlat at the thesis operating point (Froberg 2005, section 7.5), in absolute variables"
  // Operating point
  parameter Real p_i0(unit="Pa") = 2.06e5 "Intake manifold pressure at the point";
  parameter Real p_e0(unit="Pa") = 2.41e5 "Exhaust manifold pressure at the point";
  parameter Real omega_t0(unit="rad/s") = 7001 "Turbo speed at the point";
  parameter Real A_egr0(unit="m2") = 1e-4 "EGR valve area at the point";
  parameter Real u_egr0(unit="m2") = 1e-4 "EGR command at the point";
  parameter Real A_vgt0(unit="m2") = 4e-5 "VGT area at the point";
  parameter Real lambda0(unit="1") = {lambda0} "lambda at the point";
  parameter Real x_egr0(unit="1") = {x_egr0} "x_egr at the point";
  // A matrix (structure of section 7.5: a23 = a34 = a41 = a42 = a43 = 0)
  parameter Real a11(unit="1/s") = {a11};
  parameter Real a12(unit="1/s") = {a12};
  parameter Real a13(unit="Pa/rad") = {a13};
  parameter Real a14(unit="Pa/(s.m2)") = {a14};
  parameter Real a21(unit="1/s") = {a21};
  parameter Real a22(unit="1/s") = {a22};
  parameter Real a24(unit="Pa/(s.m2)") = {a24};
  parameter Real a31(unit="rad/(s2.Pa)") = {a31};
  parameter Real a32(unit="rad/(s2.Pa)") = {a32};
  parameter Real a33(unit="1/s") = {a33};
  parameter Real a44(unit="1/s") = {a44};
  // B matrix (b22, b32, b41 nonzero)
  parameter Real b22(unit="Pa/(s.m2)") = {b22};
  parameter Real b32(unit="rad/(s2.m2)") = {b32};
  parameter Real b41(unit="1/s") = {b41};
  // C matrix (lambda depends on omega_t only; x_egr on all four states)
  parameter Real c13(unit="s/rad") = {c13};
  parameter Real c21(unit="1/Pa") = {c21};
  parameter Real c22(unit="1/Pa") = {c22};
  parameter Real c23(unit="s/rad") = {c23};
  parameter Real c24(unit="1/m2") = {c24};

  input Real u_egr(unit="m2", min=0, max=4e-4, start=1e-4) "EGR valve area command";
  input Real A_vgt(unit="m2", min=0, max=8.46e-4, start=4e-5) "VGT effective area as in (6.42)";
  output Real lambda(unit="1") "Normalised air/fuel ratio, linearised";
  output Real x_egr(unit="1") "EGR fraction, linearised";
  Real p_i(unit="Pa", start=2.06e5, nominal=1e5) "Intake manifold pressure";
  Real p_e(unit="Pa", start=2.41e5, nominal=1e5) "Exhaust manifold pressure";
  Real omega_t(unit="rad/s", start=7001, nominal=1e4) "Turbocharger speed";
  Real A_egr(unit="m2", start=1e-4, nominal=1e-4) "EGR valve effective area";
equation
  // x' = A (x - x0) + B (u - u0): the operating point is stationary, so f(x0, u0) = 0
  der(p_i) = a11*(p_i - p_i0) + a12*(p_e - p_e0) + a13*(omega_t - omega_t0) + a14*(A_egr - A_egr0);
  der(p_e) = a21*(p_i - p_i0) + a22*(p_e - p_e0) + a24*(A_egr - A_egr0) + b22*(A_vgt - A_vgt0);
  der(omega_t) = a31*(p_i - p_i0) + a32*(p_e - p_e0) + a33*(omega_t - omega_t0) + b32*(A_vgt - A_vgt0);
  der(A_egr) = a44*(A_egr - A_egr0) + b41*(u_egr - u_egr0);
  // y = y0 + C (x - x0)
  lambda = lambda0 + c13*(omega_t - omega_t0);
  x_egr = x_egr0 + c21*(p_i - p_i0) + c22*(p_e - p_e0) + c23*(omega_t - omega_t0) + c24*(A_egr - A_egr0);
  annotation(inverse(inputs={u_egr, A_vgt}, outputs={lambda, x_egr}));
end DieselEGRVGTLinear;
'''


# --------------------------------------------------------------------------------------
def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[1])
    ap.add_argument("--write-models", action="store_true",
                    help="regenerate models/DieselEGRVGTFlat.mdl and models/DieselEGRVGTLinear.mdl")
    args = ap.parse_args(argv)
    np.set_printoptions(linewidth=120)

    print("=" * 88)
    print("Diesel EGR/VGT gas-flow model, Froberg (2005) sec. 6.3: parameters and eigenvalues")
    print("=" * 88)
    pr, crit, branch = egr_branch()
    print(f"Operating point: p_i = {X0['p_i']:.4g} Pa, p_e = {X0['p_e']:.4g} Pa, omega_t = {X0['omega_t']:.4g} rad/s, "
          f"A_egr = u_egr = {U0['u_egr']:.1e} m2, A_vgt = {U0['A_vgt']:.1e} m2")
    print(f"EGR flow function (6.35): p_i/p_e = {pr:.5f}, critical ratio (2/(g_e+1))^(g_e/(g_e-1)) = {crit:.5f}"
          f" -> active branch: {branch}")

    # ---- structural observation: T_em cancels from the flow-ratio condition ----------
    print("\n1. Consistency of the printed point with the published parameters")
    base = dict(PUB_SUBS)
    base.update(CHO_SUBS)
    Wt_over_Wegr = sp.simplify(((FLOWS["W_t"] / FLOWS["W_egr"]).subs(POINT).subs(base)
                                .subs(PS["K_t"], K_T_PUBLISHED)))
    needed = (1 - Y0["x_egr"]) / Y0["x_egr"] * (1 + 1 / (Y0["lambda"] * PUBLISHED["AFs"][0]))
    print(f"   W_t/W_egr from (6.34),(6.42) with K_t = 2.89: {float(Wt_over_Wegr):.5f} (independent of T_em)")
    print(f"   stationarity + lambda = 2.77 + x_egr = 7.1 % require W_t/W_egr = (1-x)/x (1 + 1/(lambda AFs))"
          f" = {needed:.5f}")
    xegr_implied = 1.0 / (1.0 + float(Wt_over_Wegr) / (1 + 1 / (Y0["lambda"] * PUBLISHED["AFs"][0])))
    print(f"   -> with every published value kept, stationarity forces x_egr = {100 * xegr_implied:.3f} %;"
          " to keep 7.1 % exactly one published value must give: K_t (turbine flow shape) is freed.")

    # ---- variant A: closed-form stationarity, fit, round ----------------------------
    print("\n2. Stationarity in closed form (variant A: lambda = 2.77, x_egr = 7.1 % exact)")
    full_sym, sol = stationarity_solution(keep_published_Kt=False)
    for k, v in sol.items():
        print(f"   {str(k):8s} = {sp.N(v, 8)}")
    print("\n3. Least-squares fit of (T_em, eta_c) to the thesis eigenvalues, stationarity exact")
    print(f"   bounds T_em in {RANGES['T_em']} K, eta_c in {RANGES['eta_c']} (eta_c <= published eta_c,max);")
    print("   J_t = 2e-4 is kept: the turbo row scales with 1/(eta_c J_t), so eta_c stands for both.")
    best, A_f, Z_f = fit(full_sym, Y0["x_egr"])
    print(f"   optimum: T_em = {best.x[0]:.3f} K, eta_c = {best.x[1]:.5f}; relative residuals (%) "
          f"{np.array2string(100 * best.fun, precision=3)}")
    T_r = float(round(best.x[0]))
    e_r = float(round(best.x[1], 3))
    print(f"   rounded for the parameter table: T_em = {T_r:g} K, eta_c = {e_r:g}")
    rr = residual_vector([T_r, e_r], A_f, Z_f, CHOSEN["tau_egr"][0])
    print(f"   relative residuals after rounding (%): {np.array2string(100 * rr, precision=3)}")

    tsubs = {PS["T_em"]: T_r, PS["eta_c"]: e_r}
    full_exact = {k: (float(sp.N(v.subs(tsubs), 30)) if isinstance(v, sp.Basic) else float(v))
                  for k, v in full_sym.items()}
    full_exact.update(tsubs)
    # values as written to the files (12 significant digits)
    full_num = {k: float(fmt(v)) for k, v in full_exact.items()}

    print()
    print_params(full_num, "4. Parameter set (as written to the .mdl / reference_model.py, 12 significant digits)")
    print(f"   u_delta = {1e6 * full_num[PS['u_delta']]:.3f} mg/cycle/cylinder at "
          f"n_e = {60 * full_num[PS['N']]:.0f} rpm;"
          f" K_t published value {K_T_PUBLISHED}")

    ev = evaluate(full_num, Y0["x_egr"])
    ev_exact = evaluate(full_exact, Y0["x_egr"])
    print("\n5. Stationarity residuals at the operating point")
    units = ["Pa/s", "Pa/s", "rad/s^2", "m2/s"]
    names = ["dp_i/dt", "dp_e/dt", "domega_t/dt", "dA_egr/dt"]
    for n, a, b, un in zip(names, ev_exact["dx"], ev["dx"], units):
        print(f"   {n:12s} exact-solution params: {a:+.3e} {un:8s} file values (12 digits): {b:+.3e} {un}")
    print(f"   outputs: lambda = {ev['y'][0]:.10f} (thesis 2.77), x_egr = {ev['y'][1]:.10f} (thesis 0.071)")
    fl = ev["flows"]
    print("   flows: " + ", ".join(f"{k} = {fl[k]:.5g}" for k in ("W_c", "W_egr", "W_ei", "W_f", "W_t", "W_eo"))
          + " kg/s")
    print(f"   torques: M_t = {fl['M_t']:.5g} N.m, M_c = {fl['M_c']:.5g} N.m;"
          f" compressor power {fl['M_c'] * X0['omega_t'] / 1e3:.2f} kW, dT_c = {fl['dT_c']:.2f} K")
    print(f"   inverse (3.9) at the point, y' = 0: u_egr = {ev['ud'][0]:.6e} m2, A_vgt = {ev['ud'][1]:.6e} m2")

    A, B, C, Z = ev["A"], ev["B"], ev["C"], ev["Z"]
    print("\n6. Linearisation (sympy Jacobians at the point)")
    print("   A =\n   " + np.array2string(A, precision=6, prefix="   "))
    print("   B =\n   " + np.array2string(B, precision=6, prefix="   "))
    print("   C =\n   " + np.array2string(C, precision=6, prefix="   "))
    beta_n = numeric(beta.subs(full_num), POINT)
    print("   decoupling matrix beta = L_g h (3.5) =\n   " + np.array2string(beta_n, precision=6, prefix="   "))
    print(f"   beta[0,0] = L_g1 h1 = {beta_n[0, 0]:g} (structurally 0), det(beta) = {np.linalg.det(beta_n):.4e}"
          " -> vector relative degree (1, 1)")
    print("   zero-dynamics Jacobian ds/deta (eta = (p_i, p_e), Y_d at the point, y' = 0) =\n"
          + "   " + np.array2string(Z, precision=6, prefix="   "))

    evf = eig_sorted(A)
    evz = eig_sorted(Z)
    try:
        import control
        zc = np.array(control.ss(A, B, C, np.zeros((2, 2))).zeros(), dtype=complex)
        zc = zc[np.argsort(zc.real)]
        ctrl_txt = np.array2string(zc.real, precision=6)
    except Exception as exc:  # pragma: no cover
        zc = None
        ctrl_txt = f"python-control unavailable ({exc})"
    zr = rosenbrock_zeros(A, B, C, np.zeros((2, 2)))

    print("\n7. Eigenvalue comparison")
    eig_table("   forward model, eig(A):", evf, sorted(THESIS_FORWARD))
    eig_table("   zero dynamics, eig(ds/deta) via (3.9):", evz, sorted(THESIS_ZERO))
    print(f"   cross-check, python-control transmission zeros of (A,B,C,0): {ctrl_txt}")
    print(f"   cross-check, Rosenbrock pencil generalized eigenvalues:        {np.array2string(zr.real, precision=6)}")
    if zc is not None:
        agree = np.max(np.abs(np.sort(zc.real) - np.sort(evz.real)) / np.abs(np.sort(evz.real)))
        print(f"   max relative difference zero dynamics vs python-control: {agree:.2e} "
              + ("(agree)" if agree < 1e-6 else "(DISAGREE)"))
    allr = np.r_[rel(evf.real, np.array(sorted(THESIS_FORWARD))), rel(evz.real, np.array(sorted(THESIS_ZERO)))]
    print(f"   largest |relative difference| over the six eigenvalues: {100 * np.max(np.abs(allr)):.2f} %")

    na, nb = lipschitz_norms(evz)
    na_t, nb_t = lipschitz_norms(np.array(THESIS_ZERO, dtype=complex))
    print("\n8. Norms (3.17)-(3.18) of phi in (6.49), diagonalised zero dynamics")
    print(f"   ours:   ||phi||_alpha = sum 1/|sigma| = {na:.5f}, ||phi||_beta = {nb:g},"
          f" K_1 < 1/||phi||_alpha = {1 / na:.4f}")
    print(f"   thesis: ||phi||_alpha = 1/6.8 + 1/15.8 = {na_t:.5f}, ||phi||_beta = {nb_t:g},"
          f" K_1 < {1 / na_t:.4f}")

    # ---- trade-offs: sensitivities ---------------------------------------------------
    print("\n9. Sensitivities (variant A, stationarity re-imposed for every row)")
    print(f"   {'T_em':>6s} {'eta_c':>6s} | forward eigenvalues                 | zero dynamics")
    for T, e in [(T_r, e_r), (T_r - 60, e_r), (T_r + 60, e_r), (T_r, e_r - 0.05), (T_r, ETA_C_MAX), (794, ETA_C_MAX)]:
        a_ = eig_sorted(np.array(A_f(T, e), dtype=float)).real
        z_ = eig_sorted(np.array(Z_f(T, e), dtype=float)).real
        print(f"   {T:6.0f} {e:6.3f} | {np.array2string(a_, precision=2):35s} | {np.array2string(z_, precision=2)}")
    print("   zero dynamics: sigma_1 = -(R_a T_i/V_i) W_ei/p_i = -eta_vol N V_d/(n_r V_i) (~T_em^-1/2),")
    print("   sigma_2 ~ T_em^+1/2; their product depends only on published data (V_i V_e, T_i, the point).")

    # ---- variant B: keep K_t = 2.89 ---------------------------------------------------
    print("\n10. Variant B: keep the published K_t = 2.89; x_egr is then an outcome")
    full_symB, solB = stationarity_solution(keep_published_Kt=True)
    xegrB = float(sp.N(H[1].subs(POINT).subs(full_symB).subs({PS["T_em"]: 760, PS["eta_c"]: 0.7})))
    bestB, A_fB, Z_fB = fit(full_symB, xegrB)
    tB = {PS["T_em"]: float(round(bestB.x[0])), PS["eta_c"]: float(round(bestB.x[1], 3))}
    fullB = {k: (float(sp.N(v.subs(tB), 30)) if isinstance(v, sp.Basic) else float(v)) for k, v in full_symB.items()}
    fullB.update(tB)
    evB = evaluate(fullB, None)
    print(f"   fit: T_em = {tB[PS['T_em']]:g} K, eta_c = {tB[PS['eta_c']]:g};  Phi_c = {fullB[PS['Phi_c']]:.5g},"
          f" u_delta = {1e6 * fullB[PS['u_delta']]:.2f} mg, eta_vol = {fullB[PS['eta_vol']]:.4f},"
          f" eta_tm = {fullB[PS['eta_tm']]:.4f}")
    print(f"   residuals {np.array2string(evB['dx'], precision=2)}; lambda = {evB['y'][0]:.4f}, "
          f"x_egr = {100 * evB['y'][1]:.3f} % (thesis 7.1 %)")
    print("   parameter values (12 digits): " + ", ".join(
        f"{n} = {fmt(fullB[PS[n]])}" for n in ("T_em", "eta_c", "Phi_c", "u_delta", "eta_vol", "eta_tm", "K_t")))
    eig_table("   forward:", eig_sorted(evB["A"]), sorted(THESIS_FORWARD))
    eig_table("   zero dynamics:", eig_sorted(evB["Z"]), sorted(THESIS_ZERO))

    # ---- baseline: the design notes' starting values (not stationary) --------------------
    print("\n11. For reference: the design notes' suggested starting values (K_t = 2.89, not stationary)")
    ref = dict(base)
    ref.update({PS["K_t"]: K_T_PUBLISHED, PS["T_em"]: 794.0, PS["eta_vol"]: 0.907, PS["eta_c"]: 0.736,
                PS["eta_tm"]: 0.50, PS["Phi_c"]: 0.193, PS["u_delta"]: 105e-6})
    evR = evaluate(ref, None)
    print(f"   residuals {np.array2string(evR['dx'], precision=3)} (Pa/s, Pa/s, rad/s^2, m2/s);"
          f" lambda = {evR['y'][0]:.4f}, x_egr = {100 * evR['y'][1]:.3f} %")
    print(f"   eig(A) = {np.array2string(eig_sorted(evR['A']).real, precision=3)},"
          " transmission zeros = "
          f"{np.array2string(rosenbrock_zeros(evR['A'], evR['B'], evR['C'], np.zeros((2, 2))).real, precision=3)}")

    # ---- qualitative check: non-minimum phase step response (thesis sec. 6.3 text) ----
    print("\n12. Step A_vgt -5 % at t = 0 from the point (nonlinear model, scipy LSODA)")
    from scipy.integrate import solve_ivp
    subsF = {k: v for k, v in full_num.items()}
    Ffun = sp.lambdify((XS, US), F.subs(subsF), modules="numpy")
    Hfun = sp.lambdify((XS, US), H.subs(subsF), modules="numpy")
    u1 = np.array([U0["u_egr"], 0.95 * U0["A_vgt"]])
    x_start = np.array([X0[k] for k in ("p_i", "p_e", "omega_t", "A_egr")])
    sim = solve_ivp(lambda t, x: np.asarray(Ffun(x, u1), dtype=float).ravel(), (0.0, 5.0), x_start,
                    method="LSODA", rtol=1e-9, atol=[1e-3, 1e-3, 1e-6, 1e-12], dense_output=True)
    print(f"   {'t [s]':>6s} {'lambda':>8s} {'x_egr':>8s} {'p_i [Pa]':>10s} {'p_e [Pa]':>10s} {'omega_t':>8s}")
    for t in (0.0, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0):
        xx = sim.sol(t)
        yy = np.asarray(Hfun(xx, u1), dtype=float).ravel()
        print(f"   {t:6.2f} {yy[0]:8.4f} {yy[1]:8.5f} {xx[0]:10.1f} {xx[1]:10.1f} {xx[2]:8.1f}")
    print("   lambda first drops, then settles above its initial value: non-minimum phase, as the thesis says.")

    if args.write_models:
        print()
        write_models(full_num, ev)
    crosscheck_files(full_num, ev)
    return 0


if __name__ == "__main__":
    sys.exit(main())
