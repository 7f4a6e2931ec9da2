"""The diesel model's eigenvalues beside the thesis' (section 7.6: forward -18.2, -12.7, -5.00, -1.26;
zero dynamics +15.8, -6.8), from `mdlc info --json` of models/DieselEGRVGT.mdl and of its forward
linearisation models/DieselEGRVGTLinear.mdl. Writes docs/diesel_eigenvalues.md.
"""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np

import _common as C

THESIS_FORWARD = (-18.2, -12.7, -5.00, -1.26)
THESIS_ZD = (-6.8, 15.8)


def info(name: str) -> dict:
    out = subprocess.run([sys.executable, "-m", "mdlsim.compiler.cli", "info", C.model(name), "--json"],
                         cwd=C.ROOT, capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(f"mdlc info {name}.mdl failed: {out.stderr.strip()}")
    return json.loads(out.stdout)


def zd_eigs(d: dict) -> np.ndarray:
    return np.sort(np.array([complex(re, im) for re, im in d["zero_dynamics_eigenvalues"]]).real)


def linear_A(d: dict) -> np.ndarray:
    p = d["parameters"]
    get = lambda k: float(p.get(k, 0.0) if not isinstance(p.get(k), dict) else p[k].get("value", 0.0))  # noqa: E731
    A = np.zeros((4, 4))
    for i in range(4):
        for j in range(4):
            A[i, j] = get(f"a{i + 1}{j + 1}")
    return A


def numerical_jacobian(name: str) -> np.ndarray:
    """∂f/∂x of the generated forward module at its start values (central differences)."""
    fw = C.load(name, "forward")
    P = fw.parameters(None)
    x0 = np.asarray(fw.initial_state(None), dtype=float)
    u0 = list(fw.INPUT_START)
    nominal = np.asarray(getattr(fw, "NOMINAL", np.ones(len(x0))), dtype=float)
    J = np.zeros((len(x0), len(x0)))
    for j in range(len(x0)):
        h = 1e-6 * max(abs(x0[j]), nominal[j])
        xp, xm = x0.copy(), x0.copy()
        xp[j] += h
        xm[j] -= h
        fp = np.asarray(fw._rhs_s(0.0, xp.tolist(), u0, (), P, None), dtype=float)
        fm = np.asarray(fw._rhs_s(0.0, xm.tolist(), u0, (), P, None), dtype=float)
        J[:, j] = (fp - fm) / (2 * h)
    f0 = np.asarray(fw._rhs_s(0.0, x0.tolist(), u0, (), P, None), dtype=float)
    return J, f0, x0


def main():
    nl = info("DieselEGRVGT")
    lin = info("DieselEGRVGTLinear")
    zd_nl, zd_lin = zd_eigs(nl), zd_eigs(lin)
    fw_lin = np.sort(np.linalg.eigvals(linear_A(lin)).real)
    J, f0, x0 = numerical_jacobian("DieselEGRVGT")
    fw_num = np.sort(np.linalg.eigvals(J).real)

    rows = []
    for k, th in enumerate(sorted(THESIS_FORWARD)):
        rows.append(["forward", f"{th:+.2f}", f"{fw_lin[k]:+.4f}", f"{100 * (fw_lin[k] / th - 1):+.2f} %",
                     f"{fw_num[k]:+.4f}"])
    for k, th in enumerate(sorted(THESIS_ZD)):
        rows.append(["zero dynamics", f"{th:+.2f}", f"{zd_nl[k]:+.4f}", f"{100 * (zd_nl[k] / th - 1):+.2f} %",
                     f"{zd_lin[k]:+.4f} (linearised model)"])
    text = f"""# Diesel EGR/VGT model: eigenvalues beside the thesis'

{C.provenance()}

At the operating point p_i = 2.06e5 Pa, p_e = 2.41e5 Pa, ω_t = 7001 rad/s, A_egr = u_egr = 1e-4 m²,
A_vgt = 4e-5 m² (λ = 2.77, x_egr = 7.1 %), with the parameters of `diesel/parameters.md`.

- **Forward**: eigenvalues of the A matrix of `models/DieselEGRVGTLinear.mdl` (its parameters
  a11 … a44 as reported by `mdlc info --json`), and, as a cross-check, of a central-difference
  Jacobian of the generated forward module of `models/DieselEGRVGT.mdl` at its start values
  (there |f(x0, u0)| = {np.max(np.abs(f0) / np.maximum(np.abs(x0), 1e-12)):.1g} relative: the point is stationary).
- **Zero dynamics**: `zero_dynamics_eigenvalues` of `mdlc info --json` for
  `models/DieselEGRVGT.mdl` (class `{nl['zero_dynamics_class']}`, η = {', '.join(nl['eta'])}),
  and the same for the linearised model.

{C.table(["", "thesis", "ours", "ours/thesis − 1", "cross-check"], rows)}

One unstable zero-dynamics eigenvalue: the model is non-minimum phase, as in the thesis. The
thesis states the Lipschitz bound of (3.15) as K_1 < 1/(1/6.8 + 1/15.8) = 4.75; ours is
1/(1/{abs(zd_nl[0]):.4g} + 1/{abs(zd_nl[1]):.4g}) = {1 / (1 / abs(zd_nl[0]) + 1 / abs(zd_nl[1])):.3g}.
"""
    C.write_page("diesel_eigenvalues", text)
    return fw_lin, zd_nl


if __name__ == "__main__":
    main()
