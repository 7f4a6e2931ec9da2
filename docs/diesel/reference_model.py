"""Plain numpy reference implementation of the diesel EGR/VGT gas-flow model.

Froberg (2005), section 6.3, eqs. (6.28)-(6.44), with the corrected EGR flow function
(6.35) (choked constant / subsonic / 0 for p_i/p_e > 1).  Same variable and parameter
names as models/DieselEGRVGTFlat.mdl; parameter values and their derivation in
docs/diesel/parameters.md (docs/diesel/derive_parameters.py).  SI units throughout.

    x = (p_i [Pa], p_e [Pa], omega_t [rad/s], A_egr [m2])
    u = (u_egr [m2], A_vgt [m2])           (A_vgt: effective area of (6.42), R_e absorbed)
    y = (lambda [-], x_egr [-])

``rhs(x, u, p)`` and ``outputs(x, u, p)`` accept x of shape (4,) or (4, n) and u of shape
(2,) or (2, n) (broadcasting like the compiler's generated code: variables along axis 0).
This module is meant as an independent reference for the compiler's output; it imports
numpy only.
"""
from __future__ import annotations

import numpy as np

MODEL = "DieselEGRVGTFlat"
STATES = ("p_i", "p_e", "omega_t", "A_egr")
INPUTS = ("u_egr", "A_vgt")
OUTPUTS = ("lambda", "x_egr")

# Thesis operating point (section 7.5); stationary with PARAMETERS.
X0 = (2.06e5, 2.41e5, 7001.0, 1e-4)
U0 = (1e-4, 4e-5)
Y0 = (2.77, 0.071)

# Variant A (the one in the .mdl): exact lambda = 2.77 and x_egr = 7.1 % at the point.
PARAMETERS = {
    # published, Wahlstrom & Eriksson (2011)
    "V_i": 0.022,             # m3
    "V_e": 0.02,              # m3
    "V_d": 0.01274,           # m3
    "n_cyl": 6.0,             # -
    "n_r": 2.0,               # -
    "J_t": 2e-4,              # kg m2
    "R_c": 0.04,              # m
    "gamma_a": 1.396,         # -
    "gamma_e": 1.273,         # -
    "c_pa": 1011.0,           # J/(kg K)
    "c_pe": 1332.0,           # J/(kg K)
    "R_a": 287.0,             # J/(kg K)
    "R_e": 286.0,             # J/(kg K)
    "T_i": 300.6,             # K
    "T_a": 298.5,             # K
    "p_a": 1.0111e5,          # Pa
    "AFs": 14.57,             # -
    # chosen
    "N": 25.0,                # 1/s (1500 rpm)
    "tau_egr": 0.2,           # s
    # fitted to the thesis eigenvalues
    "T_em": 761.0,            # K
    "eta_c": 0.644,           # -
    # chosen for stationarity
    "Phi_c": 0.199810425235,  # -
    "u_delta": 0.00010966684826,  # kg per cylinder and cycle (109.67 mg)
    "eta_vol": 0.939689651644,    # -
    "eta_tm": 0.593778936838,     # -
    "K_t": 3.39579483849,         # - (published 2.89, see parameters.md)
}

# Variant B: published K_t = 2.89 kept; stationary at the same states and inputs, but
# x_egr = 7.203 % there instead of the printed 7.1 %.  For sensitivity studies only.
PARAMETERS_PUBLISHED_KT = dict(PARAMETERS)
PARAMETERS_PUBLISHED_KT.update({
    "K_t": 2.89, "T_em": 735.0, "eta_c": 0.656, "Phi_c": 0.200190965892,
    "u_delta": 0.000109875709707, "eta_vol": 0.942522024123, "eta_tm": 0.603537324708,
})

# Eigenvalues at (X0, U0) with PARAMETERS, from sympy Jacobians (derive_parameters.py).
FORWARD_EIGENVALUES = (-18.1233, -12.7551, -5.0, -1.2437)
ZERO_DYNAMICS_EIGENVALUES = (-6.80207, 16.0886)      # eta = (p_i, p_e); also the transmission zeros
THESIS_FORWARD_EIGENVALUES = (-18.2, -12.7, -5.00, -1.26)
THESIS_ZERO_DYNAMICS_EIGENVALUES = (-6.8, 15.8)


def psi_egr(pr, gamma_e):
    """EGR valve flow function, corrected (6.35); vectorised, no warnings outside a branch."""
    pr = np.asarray(pr, dtype=float)
    g = gamma_e
    crit = (2.0 / (g + 1.0)) ** (g / (g - 1.0))
    choked = np.sqrt(2 * g / (g - 1) * ((2 / (g + 1)) ** (2 / (g - 1)) - (2 / (g + 1)) ** ((g + 1) / (g - 1))))
    prc = np.clip(pr, crit, 1.0)
    subsonic = np.sqrt(np.maximum(2 * g / (g - 1) * (prc ** (2 / g) - prc ** ((g + 1) / g)), 0.0))
    return np.where(pr < crit, choked, np.where(pr <= 1.0, subsonic, 0.0))


def flows(x, u, p=None):
    """All algebraic variables of the model as a dict of arrays."""
    p = PARAMETERS if p is None else p
    p_i, p_e, omega_t, A_egr = (np.asarray(v, dtype=float) for v in x)
    u_egr, A_vgt = (np.asarray(v, dtype=float) for v in u)
    W_c = p["p_a"] * np.pi * p["R_c"] ** 3 * omega_t / (p["R_a"] * p["T_a"]) * p["Phi_c"]   # (6.43)
    dT_c = p["T_a"] / p["eta_c"] * ((p_i / p["p_a"]) ** ((p["gamma_a"] - 1) / p["gamma_a"]) - 1)  # (6.44)
    W_t = p_e / np.sqrt(p["T_em"]) * np.sqrt(1 - (p["p_a"] / p_e) ** p["K_t"]) * A_vgt     # (6.42)
    etam_dT_t = p["T_em"] * p["eta_tm"] * (1 - (p["p_a"] / p_e) ** ((p["gamma_e"] - 1) / p["gamma_e"]))  # (6.41)
    M_t = W_t * p["c_pe"] * etam_dT_t / omega_t                                              # (6.39)
    M_c = W_c * p["c_pa"] * dT_c / omega_t                                                   # (6.40)
    Psi_egr = psi_egr(p_i / p_e, p["gamma_e"])                                               # (6.35)
    W_egr = A_egr * p_e * Psi_egr / np.sqrt(p["T_em"] * p["R_e"])                            # (6.34)
    W_ei = p["eta_vol"] * p_i * p["N"] * p["V_d"] / (p["n_r"] * p["R_a"] * p["T_i"])         # (6.30)
    W_f = p["N"] / p["n_r"] * p["n_cyl"] * p["u_delta"] * np.ones_like(p_i)                  # (6.31)
    W_eo = W_f + W_ei                                                                        # (6.32)
    return dict(W_c=W_c, dT_c=dT_c, W_t=W_t, etam_dT_t=etam_dT_t, M_t=M_t, M_c=M_c,
                Psi_egr=Psi_egr, W_egr=W_egr, W_ei=W_ei, W_f=W_f, W_eo=W_eo, u_egr=u_egr)


def rhs(x, u, p=None):
    """dx/dt = (dp_i/dt [Pa/s], dp_e/dt [Pa/s], domega_t/dt [rad/s2], dA_egr/dt [m2/s])."""
    p = PARAMETERS if p is None else p
    w = flows(x, u, p)
    A_egr = np.asarray(x[3], dtype=float)
    return np.array([
        p["R_a"] * p["T_i"] / p["V_i"] * (w["W_c"] + w["W_egr"] - w["W_ei"]),    # (6.28)
        p["R_e"] * p["T_em"] / p["V_e"] * (w["W_eo"] - w["W_t"] - w["W_egr"]),   # (6.29)
        (w["M_t"] - w["M_c"]) / p["J_t"],                                        # (6.38)
        (w["u_egr"] - A_egr) / p["tau_egr"],                                     # (6.36)
    ])


def outputs(x, u, p=None):
    """y = (lambda, x_egr)."""
    p = PARAMETERS if p is None else p
    w = flows(x, u, p)
    return np.array([
        w["W_c"] / (w["W_f"] * p["AFs"]),            # (6.33)
        w["W_egr"] / (w["W_c"] + w["W_egr"]),        # (6.37)
    ])


def linearize(x=X0, u=U0, p=None, rel_step=1e-6):
    """(A, B, C) by central differences of this implementation (for tests only; the
    documented values come from sympy Jacobians in derive_parameters.py)."""
    p = PARAMETERS if p is None else p
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    A = np.zeros((4, 4))
    C = np.zeros((2, 4))
    B = np.zeros((4, 2))
    for j in range(4):
        h = np.zeros(4)
        h[j] = rel_step * abs(x[j])
        A[:, j] = (rhs(x + h, u, p) - rhs(x - h, u, p)) / (2 * h[j])
        C[:, j] = (outputs(x + h, u, p) - outputs(x - h, u, p)) / (2 * h[j])
    for j in range(2):
        h = np.zeros(2)
        h[j] = rel_step * abs(u[j])
        B[:, j] = (rhs(x, u + h, p) - rhs(x, u - h, p)) / (2 * h[j])
    return A, B, C


if __name__ == "__main__":
    np.set_printoptions(precision=5, linewidth=120)
    print("rhs(X0, U0)     =", rhs(X0, U0))
    print("outputs(X0, U0) =", outputs(X0, U0))
    A, B, C = linearize()
    print("eig(A)          =", np.sort(np.linalg.eigvals(A).real))
