"""Section 7.3 of the thesis: forward vs inverse runs of the basic powertrain, first 200 s of NEDC.

Figures like 7.1-7.3 (each solver with its default step) and 7.4-7.6 (a maximum step of 1 s):
speed, effective throttle area A_eff and intake manifold pressure p_i. Drivers as in section 7.1:
forward PID Kp = 8e-5, Ki = 1e-6, Kd = 0; inverse implicit driver a = 5. Writes docs/sec_7_3.md.
"""
from __future__ import annotations

import numpy as np

import _common as C
from mdlsim.stdlib.drivers import PIDDriver
from mdlsim.stdlib.simulation import run_cycle

T_END = 200.0
KP, KI = 8e-5, 1e-6
A = 5
U_MIN_FREE = -5e-3     # brake-free forward PID, as in table_5_1.py


def figure(fwd, inv, cycle, title, name, inv_marker):
    fig, axes = C.new_figure(3, height=2.3)
    ax = axes[:, 0]
    tc, vc = cycle.t, cycle.v
    m = tc <= T_END
    ax[0].plot(tc[m], vc[m] * 3.6, color="0.6", lw=3, label="NEDC")
    for res, label, style in ((fwd, "forward (PID)", dict(color="C0", lw=1.2)),
                              (inv, "inverse (a = 5)", dict(color="C3", lw=1.2, ls="--", **inv_marker))):
        ax[0].plot(res.t, res["v"] * 3.6, label=label, **style)
        ax[1].plot(res.t, res["A_eff"] * 1e4, label=label, **style)
        ax[2].plot(res.t, res["p_i"] / 1e3, label=label, **style)
    ax[0].set_ylabel("speed [km/h]")
    ax[1].set_ylabel("A_eff [cm²]")
    ax[2].set_ylabel("p_i [kPa]")
    ax[2].set_xlabel("time [s]")
    ax[0].legend(loc="upper left", fontsize=8)
    ax[0].set_title(title, fontsize=10)
    for a in ax:
        a.grid(alpha=0.3)
        a.set_xlim(0, T_END)
    return C.save(fig, name)


def main():
    fw = C.load("BasicPowertrain", "forward")
    inv = C.load("BasicPowertrain", "inverse")
    drv = PIDDriver(kp=KP, ki=KI, kd=0.0, u_min=U_MIN_FREE)
    rows, figs = [], []
    for case, inv_dt, fw_opts, title, name in (
            ("default step", T_END / 50, {},
             "Default steps: forward LSODA adaptive, inverse on T/50 = 4 s (Simulink's default)",
             "sec_7_3_default_step.png"),
            ("max step 1 s", 1.0, {"max_step": 1.0},
             "Maximum step 1 s: forward LSODA max_step = 1 s, inverse on a 1 s grid",
             "sec_7_3_max_step_1s.png")):
        f = run_cycle(fw, "NEDC", driver=drv, t_end=T_END, dt=0.1, **fw_opts)
        i = run_cycle(inv, "NEDC", driver=f"smooth:a={A}", t_end=T_END, dt=inv_dt)
        figs.append(figure(f.result, i.result, f.cycle, title, name,
                           dict(marker="o", ms=3) if inv_dt > 1.5 else {}))
        for run, kind in ((f, "forward"), (i, "inverse")):
            s = run.summary
            rows.append([case, kind, run.driver if kind == "inverse" else f"PID Kp={KP:g}, Ki={KI:g}",
                         f"{len(run.result.t)}", f"{s.steps}", f"{s.wall_time:.3f}",
                         f"{s.tracking_rms:.3f}", f"{s.tracking_max * 3.6:.2f}",
                         f"{run.result['A_eff'].min():.3g} … {run.result['A_eff'].max():.3g}",
                         f"{run.result['p_i'].min() / 1e3:.1f} … {run.result['p_i'].max() / 1e3:.1f}"])
        if case == "max step 1 s":
            # how close the two are on the common 1-s grid
            tt = i.result.t
            dv = np.max(np.abs(np.interp(tt, f.result.t, f.result["v"]) - i.result["v"]))
            dp = np.max(np.abs(np.interp(tt, f.result.t, f.result["p_i"]) - i.result["p_i"]))
            close = (dv, dp)

    text = f"""# Section 7.3 reproduced: forward vs inverse, basic powertrain, first 200 s of NEDC

{C.provenance()}

Model `models/BasicPowertrain.mdl` with the chapter 9 parameters (r = 0.3 m, m = 1700 kg,
γ = {fw.PARAMETERS['gamma']:g}), the NEDC gear schedule, drivers of section 7.1: forward PID
Kp = {KP:g}, Ki = {KI:g}, Kd = 0 (brake-free: A_eff may go down to {U_MIN_FREE:g} m², as the inverse
does where the cycle decelerates faster than the road load allows; see `table_5_1.md`), inverse
implicit driver a = {A}.

The inverse model has no zero dynamics: it is algebraic, exact at every sample whatever the step.
Simulink's default step for it was the simulation time over 50 (4 s here); we evaluate it on the
same 4-s grid in the first figure (markers) and on a 1-s grid in the second. The forward model is
integrated by LSODA (rtol 1e-6), with its own step control in the first figure and
`max_step=1.0` in the second; its output is sampled every 0.1 s.

## Figures 7.1–7.3 (default steps)

![default steps]({C.rel(figs[0])})

## Figures 7.4–7.6 (maximum step 1 s)

![max step 1 s]({C.rel(figs[1])})

## Runs

{C.table(["case", "run", "driver", "samples", "solver steps", "wall time (s)", "tracking RMS (m/s)",
          "max abs(v − v_c) (km/h)", "A_eff range (m²)", "p_i range (kPa)"], rows)}

With the 1-s step both methods give qualitatively the same trajectories (as in the thesis):
on the common 1-s grid the largest difference is {close[0] * 3.6:.2f} km/h in speed and
{close[1] / 1e3:.1f} kPa in p_i; they differ where the drivers differ (the PID lags and overshoots,
the implicit driver anticipates the cycle by up to a = {A} s). With the default steps the inverse
trajectory is only as fine as its grid (4 s), but every sample on it is exact, as the thesis notes;
the forward solver's own step control gives it a fine trajectory at the price of its steps. The
inverse p_i goes below 0 where the cycle decelerates faster than engine drag allows: the model has
no brake, so the inverse asks the engine for a negative torque that only a negative manifold
pressure gives (the thesis' model has the same property; see the infeasible stretches in the summary
of `mdlc simulate`).
"""
    C.write_page("sec_7_3", text)


if __name__ == "__main__":
    main()
