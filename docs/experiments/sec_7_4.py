"""Section 7.4 of the thesis: result dependency on parameters, flexible powertrain.

The same drivers (forward PID Kp = 8e-5, Ki = 1e-6; inverse implicit driver a = 5) on a 1700 kg
vehicle with a 2.3 l engine and on a 1100 kg vehicle with a 1.6 l engine (parameters m and V_d of
models/FlexPowertrain.mdl), NEDC. The inverse runs' tracking deviation v - v_cycle must be
identical in both (asserted here to 1e-12), the forward runs' not. Figure like 7.12, and one like
7.7-7.11 (all states) for the 1700 kg vehicle. Writes docs/sec_7_4.md.
"""
from __future__ import annotations

import numpy as np

import _common as C
from mdlsim.stdlib.drivers import PIDDriver
from mdlsim.stdlib.simulation import run_cycle

KP, KI = 8e-5, 1e-6
A = 5
U_MIN_FREE = -5e-3         # brake-free forward PID, as in table_5_1.py
VEHICLES = (("1700 kg, 2.3 l", {"m": 1700.0, "V_d": 2.3e-3}),
            ("1100 kg, 1.6 l", {"m": 1100.0, "V_d": 1.6e-3}))
WINDOW = (0.0, 200.0)      # the part of NEDC drawn (the runs cover the whole cycle)
TOL = 1e-12


def main():
    fw = C.load("FlexPowertrain", "forward")
    inv = C.load("FlexPowertrain", "inverse")
    drv = PIDDriver(kp=KP, ki=KI, u_min=U_MIN_FREE)
    runs = {}
    for label, p in VEHICLES:
        runs[("inverse", label)] = run_cycle(inv, "NEDC", driver=f"smooth:a={A}", p=p)
        # a consistent start: the inverse run's state at t = 0 (omega_e = v i / r = 0 at standstill,
        # the shaft torsion at its static value); the module's start values have omega_e = 228 rad/s
        x0 = np.asarray(runs[("inverse", label)].result.x)[:, 0]
        runs[("forward", label)] = run_cycle(fw, "NEDC", driver=drv, p=p, x0=x0)
        print(label, "done")
    cyc = runs[("inverse", VEHICLES[0][0])].cycle

    def dev(run):
        return run.result["v"] - cyc.speed(run.result.t)

    inv_a, inv_b = (dev(runs[("inverse", lab)]) for lab, _ in VEHICLES)
    fw_a, fw_b = (dev(runs[("forward", lab)]) for lab, _ in VEHICLES)
    inv_diff = float(np.max(np.abs(inv_a - inv_b)))
    fw_diff = float(np.max(np.abs(fw_a - fw_b)))
    assert inv_diff <= TOL, f"the inverse deviations differ by {inv_diff:g} m/s (> {TOL:g})"

    # ---------------------------------------------------------------- Figure 7.12
    fig, axes = C.new_figure(2, 2, height=2.6, width=11)
    for col, (label, _) in enumerate(VEHICLES):
        top, bottom = axes[0, col], axes[1, col]
        f, i = runs[("forward", label)].result, runs[("inverse", label)].result
        m = (cyc.t >= WINDOW[0]) & (cyc.t <= WINDOW[1])
        top.plot(cyc.t[m], cyc.v[m] * 3.6, color="0.6", lw=3, label="NEDC")
        for res, name, style in ((f, "forward (PID)", dict(color="C0")),
                                 (i, "inverse (a = 5)", dict(color="C3", ls="--"))):
            w = (res.t >= WINDOW[0]) & (res.t <= WINDOW[1])
            top.plot(res.t[w], res["v"][w] * 3.6, label=name, lw=1.1, **style)
            bottom.plot(res.t[w], (res["v"][w] - cyc.speed(res.t[w])) * 3.6, label=name, lw=1.1, **style)
        top.set_title(label, fontsize=10)
        top.set_ylabel("speed [km/h]")
        bottom.set_ylabel("v − v_cycle [km/h]")
        bottom.set_xlabel("time [s]")
        for a in (top, bottom):
            a.grid(alpha=0.3)
        top.legend(fontsize=8, loc="upper left")
    lo = min(axes[1, 0].get_ylim()[0], axes[1, 1].get_ylim()[0])
    hi = max(axes[1, 0].get_ylim()[1], axes[1, 1].get_ylim()[1])
    for col in range(2):
        axes[1, col].set_ylim(lo, hi)
    fig712 = C.save(fig, "sec_7_4_fig_7_12.png")

    # ---------------------------------------------------------------- Figures 7.7-7.11 (1700 kg)
    from mdlsim.stdlib.plotting import plot_runs
    lab = VEHICLES[0][0]
    fig77 = C.figure_path("sec_7_4_fig_7_7-7_11.png")
    plot_runs({"forward (PID)": runs[("forward", lab)].result, "inverse (a = 5)": runs[("inverse", lab)].result},
              cycle=cyc, variables=["A_eff", "omega_e", "theta_d", "p_i"], window=WINDOW, path=fig77,
              title=f"Flexible powertrain, {lab}, first 200 s of NEDC")
    print(f"wrote {C.os.path.relpath(fig77, C.ROOT)}")

    rows = []
    for (kind, label), run in runs.items():
        s = run.summary
        d = dev(run)
        rows.append([kind, label, f"{s.tracking_rms:.4f}", f"{np.max(np.abs(d)) * 3.6:.3f}",
                     f"{s.fuel_l_per_100km:.3f}", f"{s.distance_m / 1e3:.3f}",
                     f"{s.wall_time:.2f}", f"{s.steps}"])

    text = f"""# Section 7.4 reproduced: result dependency on parameters (flexible powertrain)

{C.provenance()}

Model `models/FlexPowertrain.mdl` (section 6.2: states v, ω_e, θ_d, p_i; relative degree 3, zero
dynamics η = p_i, stable). Two vehicles, the same drivers: forward PID Kp = {KP:g}, Ki = {KI:g},
Kd = 0 (brake-free, A_eff ≥ {U_MIN_FREE:g} m², see `table_5_1.md`), inverse implicit driver a = {A};
whole NEDC with the regulation's gear schedule, 0.1 s grid. The forward runs start from the
inverse run's state at t = 0 (v = 0, ω_e = 0, θ_d and p_i at their standstill values): the model
has no clutch, so at standstill the engine stands still too, and the module's start values
(ω_e = 228 rad/s with v set to 0 by `run_cycle`) would start with a large shaft oscillation.

## Finding

- **Inverse: the tracking deviation v − v_cycle is identical for both vehicles**: the largest
  difference between the two deviation traces over the whole NEDC is **{inv_diff:.3g} m/s** (the
  script asserts ≤ {TOL:g} m/s). The prescribed speed is the implicit driver's smoothing of the
  cycle, which does not depend on the vehicle; the inverse model returns exactly that speed.
- **Forward: it is not**: the same PID gives deviations that differ by up to
  **{fw_diff * 3.6:.2f} km/h** ({fw_diff:.3f} m/s) between the two vehicles, because the loop gain
  and the plant's dynamics change with mass and engine size. The forward speed also oscillates
  (the drive-shaft resonance, excited by the PID) in the standstill phases and after gear shifts,
  differently for the two vehicles; the thesis notes such small oscillations for the light
  vehicle. The inverse deviation is larger than the forward one in places: a = {A} s smooths the
  cycle's corners by up to ±3 km/h, by design and the same for every vehicle.

## Figure 7.12 (first 200 s; speeds top, deviations bottom)

![Figure 7.12]({C.rel(fig712)})

## Figures 7.7–7.11 (1700 kg / 2.3 l: speed, deviation, A_eff, ω_e, θ_d, p_i)

![Figures 7.7-7.11]({C.rel(fig77)})

## Runs (whole NEDC)

{C.table(["run", "vehicle", "tracking RMS (m/s)", "max abs(v − v_c) (km/h)", "fuel (l/100 km)",
          "distance (km)", "wall time (s)", "steps"], rows)}

Fuel with idle flow 0.15 g/s and density 0.745 kg/l (the thesis reports no fuel for this model).
"""
    C.write_page("sec_7_4", text)
    return inv_diff, fw_diff


if __name__ == "__main__":
    main()
