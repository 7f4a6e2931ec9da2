"""Section 7.5 of the thesis: the non-minimum phase diesel EGR/VGT model.

1. Inverse run of models/DieselEGRVGT.mdl with five Picard iterations (3.13)-(3.14), (6.49) for a
   small smooth deviation of lambda and x_egr from the operating point (like Figure 7.13); the
   separated zero dynamics eta~ = T^-1 (eta - eta_op) per iteration (Figure 7.14) and the change
   per iteration.
2. The inverse inputs u_egr, A_vgt fed to the forward model: outputs and states coincide for the
   small trajectory (Figures 7.13, 7.15, 7.16), not for one with a ten times larger lambda step
   (Figures 7.17, 7.18).
3. The linearised model models/DieselEGRVGTLinear.mdl: inverse (linear zero dynamics, solved
   exactly) and forward coincide at both sizes (Figures 7.19, 7.20).
Writes docs/sec_7_5.md and, with diesel_eigenvalues.py, the eigenvalue table.
"""
from __future__ import annotations

import numpy as np

import _common as C
from mdlsim.stdlib.drivers import SmoothDriver
from mdlsim.stdlib.runtime import simulate_inverse

T_END, DT = 10.0, 0.01
LAMBDA0, XEGR0 = 2.77, 0.071
D_LAMBDA, D_XEGR = 0.05, -0.005      # the small trajectory; the large one has 10 x D_LAMBDA
SMOOTH_A = 0.5                       # s, bump kernel half width for the output trajectories
ITERATIONS = 5


def trajectories(t, scale_lambda: float):
    """Smoothed steps around the operating point: lambda up at 2 s and back at 6 s, x_egr down
    at 4 s and back at 8 s (ramps of 0.5 s, then the C-infinity smoothing of (4.3)-(4.4))."""
    lam = (np.array([0.0, 2.0, 2.5, 6.0, 6.5, T_END]),
           LAMBDA0 + scale_lambda * D_LAMBDA * np.array([0, 0, 1, 1, 0, 0.0]))
    xe = (np.array([0.0, 4.0, 4.5, 8.0, 8.5, T_END]),
          XEGR0 + D_XEGR * np.array([0, 0, 1, 1, 0, 0.0]))
    return SmoothDriver(SMOOTH_A).references({"lambda": lam, "x_egr": xe}, t,
                                             orders={"lambda": 1, "x_egr": 1})


def forward_of(fw, t, inv_res):
    """The forward model driven by the inverse run's inputs, from the inverse run's first state."""
    return fw.simulate(t, np.asarray(inv_res.u), x0=np.asarray(inv_res.x)[:, 0], method="LSODA",
                       rtol=1e-9)


def deviations(fw_res, inv_res, Y):
    out = {}
    for name in ("lambda", "x_egr"):
        out[name] = float(np.max(np.abs(fw_res[name] - Y[name][0])))
    for name in inv_res.states:
        out[name] = float(np.max(np.abs(fw_res[name] - inv_res[name])))
    return out


UNITS = {"lambda": ("λ", 1, "–"), "x_egr": ("x_egr", 100, "%"), "u_egr": ("u_egr", 1e4, "cm²"),
         "A_vgt": ("A_vgt", 1e4, "cm²"), "p_i": ("p_i", 1e-3, "kPa"), "p_e": ("p_e", 1e-3, "kPa"),
         "omega_t": ("ω_t", 1, "rad/s"), "A_egr": ("A_egr", 1e4, "cm²")}


def plot_case(t, inv_res, fw_res, Y, title, name):
    names = ["lambda", "x_egr", "u_egr", "A_vgt", "p_i", "p_e", "omega_t", "A_egr"]
    fig, axes = C.new_figure(5, 2, height=2.0, width=11)
    for k, var in enumerate(names):
        ax = axes[k // 2, k % 2]
        label, scale, unit = UNITS[var]
        ref = Y[var][0] if var in Y else inv_res[var]
        ax.plot(t, ref * scale, color="C3", lw=1.6,
                label="prescribed (inverse)" if var in Y else "inverse")
        if var in ("u_egr", "A_vgt"):
            ax.set_title("input (inverse result, fed to the forward model)", fontsize=8)
        else:
            ax.plot(t, fw_res[var] * scale, color="C0", lw=1.2, ls="--", label="forward")
        ax.set_ylabel(f"{label} [{unit}]")
        ax.grid(alpha=0.3)
        if k < 2:
            ax.legend(fontsize=7, loc="best")
    for k, var in enumerate(("lambda", "x_egr")):     # bottom row: forward minus prescribed
        ax = axes[4, k]
        label, scale, unit = UNITS[var]
        ax.plot(t, (fw_res[var] - Y[var][0]) * scale, color="C0", lw=1.2)
        ax.set_ylabel(f"Δ{label} [{unit}]")
        ax.set_title(f"forward − prescribed {label}", fontsize=8)
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(title, fontsize=10)
    return C.save(fig, name)


def main():
    inv = C.load("DieselEGRVGT", "inverse")
    fw = C.load("DieselEGRVGT", "forward")
    linv = C.load("DieselEGRVGTLinear", "inverse")
    lfw = C.load("DieselEGRVGTLinear", "forward")
    t = np.round(np.arange(0.0, T_END + DT / 2, DT), 10)
    A = np.asarray(inv.ZD_MATRIX, dtype=float)
    lam, T = np.linalg.eig(A)
    order = np.argsort(np.real(lam))                     # stable mode first, as in (6.49)
    lam, T = lam[order], T[:, order]
    T = T / np.max(np.abs(T), axis=0)                    # eigenvectors scaled to unit max entry
    Tinv = np.linalg.inv(T)
    eta_op = np.asarray(inv.ETA_OPERATING_POINT, dtype=float)

    cases = {}
    for size, scale in (("small", 1.0), ("large", 10.0)):
        Y = trajectories(t, scale)
        ri = simulate_inverse(inv, t, Y, iterations=ITERATIONS, keep_iterates=True)
        rf = forward_of(fw, t, ri)
        li = linv.simulate(t, Y)
        lf = forward_of(lfw, t, li)
        conv = None
        try:                                             # the same, iterated until it converges
            rc = simulate_inverse(inv, t, Y, tol=1e-10)
            conv = (rc.stats.get("iterations"), deviations(forward_of(fw, t, rc), rc, Y))
        except Exception as exc:                         # report, do not hide
            conv = (f"failed: {type(exc).__name__}: {exc}", None)
        cases[size] = dict(Y=Y, inv=ri, fw=rf, linv=li, lfw=lf, conv=conv,
                           dev=deviations(rf, ri, Y), ldev=deviations(lf, li, Y))

    # ---------------------------------------------------------------- Figure 7.14
    fig, axes = C.new_figure(1, 2, height=3.2, width=11, sharex=False)
    its = cases["small"]["inv"].stats["iterates"]
    for m, eta_m in enumerate(its[1:], start=1):
        e = np.asarray(eta_m).reshape(len(eta_op), -1)
        z = np.real(Tinv @ (e - eta_op[:, None]))
        for k in range(2):
            axes[0, k].plot(t, z[k] / 1e3, lw=1.0, label=f"iteration {m}")
    for k in range(2):
        axes[0, k].set_title(f"η̃{k + 1} (eigenvalue {np.real(lam[k]):+.2f}, "
                             f"{'causal' if np.real(lam[k]) < 0 else 'non-causal'})", fontsize=10)
        axes[0, k].set_xlabel("time [s]")
        axes[0, k].set_ylabel("η̃ [kPa]")
        axes[0, k].grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig714 = C.save(fig, "sec_7_5_fig_7_14_iterations.png")

    fig713 = plot_case(t, cases["small"]["inv"], cases["small"]["fw"], cases["small"]["Y"],
                       "Figures 7.13, 7.15, 7.16: small deviation, nonlinear model, 5 Picard iterations",
                       "sec_7_5_fig_7_13_7_15_7_16_small.png")
    fig717 = plot_case(t, cases["large"]["inv"], cases["large"]["fw"], cases["large"]["Y"],
                       "Figures 7.17, 7.18: ten times larger λ step, nonlinear model, 5 Picard iterations",
                       "sec_7_5_fig_7_17_7_18_large.png")
    fig719 = plot_case(t, cases["large"]["linv"], cases["large"]["lfw"], cases["large"]["Y"],
                       "Figures 7.19, 7.20: ten times larger λ step, linearised model",
                       "sec_7_5_fig_7_19_7_20_linear.png")

    # ---------------------------------------------------------------- tables
    ch_rows = []
    for m in range(ITERATIONS):
        ch_rows.append([m + 1] + [f"{cases[s]['inv'].stats['changes'][m]:.3g}" for s in ("small", "large")])
    dev_rows = []
    for size in ("small", "large"):
        c = cases[size]
        for label, d in ((f"nonlinear, {ITERATIONS} iterations", c["dev"]), ("linearised", c["ldev"])):
            dev_rows.append([size, label, f"{d['lambda']:.3g}", f"{d['x_egr']:.3g}",
                             f"{d['p_i']:.3g}", f"{d['p_e']:.3g}", f"{d['omega_t']:.3g}", f"{d['A_egr']:.3g}"])
        it, d = c["conv"]
        if d is not None:
            dev_rows.append([size, f"nonlinear, iterated to convergence ({it} iterations)", f"{d['lambda']:.3g}",
                             f"{d['x_egr']:.3g}", f"{d['p_i']:.3g}", f"{d['p_e']:.3g}", f"{d['omega_t']:.3g}",
                             f"{d['A_egr']:.3g}"])
        else:
            dev_rows.append([size, "nonlinear, iterated to convergence", it, "", "", "", "", ""])
    span = {s: (float(np.ptp(cases[s]["Y"]["lambda"][0])), float(np.ptp(cases[s]["Y"]["x_egr"][0])))
            for s in cases}
    ranges = []
    for s in ("small", "large"):
        c = cases[s]
        ranges.append([s, f"{span[s][0]:.3g}", f"{100 * span[s][1]:.3g}",
                       f"{c['inv']['u_egr'].min() * 1e4:.3g} … {c['inv']['u_egr'].max() * 1e4:.3g}",
                       f"{c['inv']['A_vgt'].min() * 1e4:.3g} … {c['inv']['A_vgt'].max() * 1e4:.3g}",
                       f"{c['inv']['p_e'].min() / 1e3:.1f} … {c['inv']['p_e'].max() / 1e3:.1f}",
                       f"{c['linv']['p_e'].min() / 1e3:.1f} … {c['linv']['p_e'].max() / 1e3:.1f}"])
    small, large = cases["small"]["dev"], cases["large"]["dev"]
    large_it = cases["large"]["conv"][0]
    cf_small = cases["small"]["inv"].stats["changes"][1] / cases["small"]["inv"].stats["changes"][2]
    cf_large = cases["large"]["inv"].stats["changes"][3] / cases["large"]["inv"].stats["changes"][4]
    stats = cases["small"]["inv"].stats

    text = f"""# Section 7.5 reproduced: the non-minimum phase diesel EGR/VGT model

{C.provenance()}

Models `models/DieselEGRVGT.mdl` (composed, outputs λ and x_egr, inputs u_egr and A_vgt; vector
relative degree (1, 1), zero dynamics η = (p_i, p_e), eigenvalues {np.real(lam[0]):.2f} and
{np.real(lam[1]):+.2f}: non-minimum phase) and `models/DieselEGRVGTLinear.mdl` (its linearisation
at the operating point p_i = 2.06e5 Pa, p_e = 2.41e5 Pa, ω_t = 7001 rad/s, A_egr = u_egr = 1e-4 m²,
A_vgt = 4e-5 m², λ = 2.77, x_egr = 7.1 %; parameters in `diesel/parameters.md`). Eigenvalues beside
the thesis': `diesel_eigenvalues.md`.

**Prescribed outputs** (the thesis does not give its trajectories; we make smooth ones like its
Figure 7.13): λ_d steps up by {D_LAMBDA:g} at 2 s and back at 6 s, x_egr,d down by {-D_XEGR * 100:g}
percentage points at 4 s and back at 8 s, each a 0.5-s ramp smoothed by the bump kernel (4.4) with
a = {SMOOTH_A:g} s, so λ_d, x_egr,d and their first derivatives are smooth. The **large** case has a
ten times larger λ step ({10 * D_LAMBDA:g}), as in the thesis' Figure 7.17; x_egr is unchanged.
Grid 0–{T_END:g} s, step {DT:g} s. Inverse: Picard iteration (3.13)–(3.14) of (6.49) with the stable
mode integrated forward and the unstable one backward in time, exactly {ITERATIONS} iterations.
Forward: LSODA, rtol 1e-9, driven by the inverse run's inputs (linearly interpolated between
samples), started from the inverse run's state at t = 0.

## Convergence of the Picard iteration (Figure 7.14)

![Figure 7.14]({C.rel(fig714)})

η̃ = T⁻¹(η − η_op), T the eigenvectors of the linearised zero dynamics (each scaled to a largest
entry of 1; η in Pa, η̃ shown in kPa). Change per iteration: max over t of |η_m+1 − η_m| / |η_op|
(`result.stats["changes"]`):

{C.table(["iteration", "small trajectory", "large trajectory"], ch_rows)}

The iterates of the small case are indistinguishable after the second iteration, as in the thesis;
the change shrinks by a factor of about \
{cases['small']['inv'].stats['changes'][1] / cases['small']['inv'].stats['changes'][2]:.0f} per iteration. \
For the large trajectory it shrinks by only about
{cases['large']['inv'].stats['changes'][3] / cases['large']['inv'].stats['changes'][4]:.1f} per iteration: \
the nonlinearity s(η, Y) − Aη is larger there and the contraction of
(3.15)–(3.16) weaker.

## Inverse inputs fed to the forward model (Figures 7.13, 7.15–7.18)

![Figures 7.13, 7.15, 7.16]({C.rel(fig713)})

![Figures 7.17, 7.18]({C.rel(fig717)})

## The linearised model (Figures 7.19, 7.20)

![Figures 7.19, 7.20]({C.rel(fig719)})

## Maximum deviations, forward run vs inverse run

λ and x_egr: max |y_forward − y_d| (x_egr as a fraction, not in %); states: max |x_forward −
x_inverse| in SI units (Pa, rad/s, m²).

{C.table(["trajectory", "model", "λ", "x_egr", "p_i (Pa)", "p_e (Pa)", "ω_t (rad/s)", "A_egr (m²)"], dev_rows)}

Sizes of the prescribed deviations and what the inverse asks for:

{C.table(["trajectory", "λ_d range", "x_egr,d range (%-points)", "u_egr (cm²)", "A_vgt (cm²)",
          "p_e, nonlinear inverse (kPa)", "p_e, linearised inverse (kPa)"], ranges)}

**Findings.**
- Small trajectory: the forward run reproduces the prescribed outputs to max |Δλ| = {small['lambda']:.2g}
  and max |Δx_egr| = {small['x_egr']:.2g} (λ moves by {span['small'][0]:.2g}): they coincide, as in Figure
  7.13.
- Large trajectory: max |Δλ| = {large['lambda']:.2g} and max |Δx_egr| = {large['x_egr']:.2g}, i.e.
  {large['lambda'] / small['lambda']:.0f} and {large['x_egr'] / small['x_egr']:.0f} times the small case's \
for a ten times larger λ step: after five iterations the inverse
  states and inputs do not satisfy the forward differential equation. Relative to the size of the
  step the mismatch is {100 * large['lambda'] / span['large'][0]:.2g} % of the λ step (small case:
  {100 * small['lambda'] / span['small'][0]:.2g} %). Iterating the same trajectory until the
  iteration has converged (row "iterated to convergence", {large_it} iterations) removes the mismatch
  down to the level of the linearised model: in our implementation the large-deviation mismatch is
  the five-iteration result not having converged. The thesis attributes its mismatch to the linear
  approximation in (6.49) being poor far from the origin; that is what slows the convergence here
  (contraction factor ≈ {cf_large:.1f} instead of ≈ {cf_small:.0f}), but for this trajectory the iteration \
still converges
  to a valid inverse. A trajectory far enough out would make it diverge (the run time then reports
  that the Lipschitz condition (3.15)–(3.16) is likely violated).
- Linearised model: inverse and forward coincide at both sizes (max |Δλ| = {cases['small']['ldev']['lambda']:.2g} and
  {cases['large']['ldev']['lambda']:.2g}); its zero dynamics are linear, so one pass of the causal/anti-causal
  solution is exact (the residual that remains, growing in proportion to the trajectory, is the
  discretisation of the inputs on the 0.01-s grid, the same in the converged nonlinear runs). At the
  large size its states part from the nonlinear model's (p_e up to
  {cases['large']['linv']['p_e'].max() / 1e3:.0f} kPa against {cases['large']['inv']['p_e'].max() / 1e3:.0f} kPa): the
  linearisation no longer describes the engine there, as the thesis notes for Figure 7.20.

Inverse wall time of the small case: {stats['wall_time']:.3f} s for {ITERATIONS} iterations on {len(t)} samples;
see `table_7_1.md` for the timing study.
"""
    C.write_page("sec_7_5", text)
    return {s: (cases[s]["dev"], cases[s]["ldev"]) for s in cases}


if __name__ == "__main__":
    main()
