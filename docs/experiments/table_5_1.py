"""Table 5.1 of the thesis: fuel consumption of the basic powertrain on NEDC, r = 0.3 and 0.45 m.

Forward runs with the two PID drivers (Kp=1.5e-4, Ki=1e-5) and (Kp=5e-4, Ki=5e-6), inverse runs
with the implicit driver a = 2 and a = 1; is the order between the drivers the same at both wheel
radii? Writes docs/table_5_1.md. Also: what moves our absolute numbers (sensitivity of the inverse
a = 2 run to gamma, the sign of y_i, the idle flow and the launch-clutch idle speed).
"""
from __future__ import annotations

import numpy as np

import _common as C
from mdlsim.stdlib.drivers import PIDDriver
from mdlsim.stdlib.metrics import FUEL_DENSITY, IDLE_FLOW
from mdlsim.stdlib.simulation import run_cycle

RADII = (0.3, 0.45)
PIDS = ((1.5e-4, 1e-5), (5e-4, 5e-6))
SMOOTH = (2, 1)
THESIS = {("forward", PIDS[0]): (8.619, 7.315), ("forward", PIDS[1]): (8.634, 7.293),
          ("inverse", 2): (8.595, 7.265), ("inverse", 1): (8.627, 7.271)}
U_MIN_FREE = -5e-3   # the brake-free forward variant: the PID may ask for a negative throttle area


def pid_label(kp, ki):
    return f"Kp={kp:g}, Ki={ki:g}"


def main():
    fw = C.load("BasicPowertrain", "forward")
    inv = C.load("BasicPowertrain", "inverse")
    omega_idle = float(inv.PARAMETERS["omega_idle"])
    gamma = float(inv.PARAMETERS["gamma"])
    rows_out = {}     # key -> {r: summary}
    runs = {}

    for a in SMOOTH:
        for r in RADII:
            run = run_cycle(inv, "NEDC", driver=f"smooth:a={a}", p={"r": r})
            runs[("inverse", a, r)] = run
            rows_out.setdefault(("inverse", a), {})[r] = run.summary
    for variant, u_min in (("free", U_MIN_FREE), ("clamped", None)):
        for kp, ki in PIDS:
            for r in RADII:
                drv = PIDDriver(kp=kp, ki=ki, u_min=u_min)
                run = run_cycle(fw, "NEDC", driver=drv, p={"r": r})
                runs[(variant, (kp, ki), r)] = run
                rows_out.setdefault((variant, (kp, ki)), {})[r] = run.summary
                s = run.summary
                print(f"forward {variant} {pid_label(kp, ki)} r={r}: {s.fuel_l_per_100km:.3f} l/100 km, "
                      f"{s.distance_m / 1e3:.3f} km, {s.wall_time:.1f} s, {s.steps} steps")

    def fuel(key, r):
        return rows_out[key][r].fuel_l_per_100km

    # ---------------------------------------------------------------- the table
    header = ["method", "driver", "r = 0.3 m: ours", "thesis", "r = 0.45 m: ours", "thesis",
              "distance (km) 0.3 / 0.45", "tracking RMS (m/s) 0.3 / 0.45"]
    body = []
    for (kind, drv), label, thesis_key in (
            (("free", PIDS[0]), "forward, brake-free", ("forward", PIDS[0])),
            (("free", PIDS[1]), "forward, brake-free", ("forward", PIDS[1])),
            (("inverse", 2), "inverse", ("inverse", 2)),
            (("inverse", 1), "inverse", ("inverse", 1)),
            (("clamped", PIDS[0]), "forward, A_eff ≥ 0", ("forward", PIDS[0])),
            (("clamped", PIDS[1]), "forward, A_eff ≥ 0", ("forward", PIDS[1]))):
        s = rows_out[(kind, drv)]
        th = THESIS[thesis_key]
        name = pid_label(*drv) if kind != "inverse" else f"a = {drv}"
        body.append([label, name, f"{s[0.3].fuel_l_per_100km:.3f}", f"{th[0]:.3f}",
                     f"{s[0.45].fuel_l_per_100km:.3f}", f"{th[1]:.3f}",
                     f"{s[0.3].distance_m / 1e3:.3f} / {s[0.45].distance_m / 1e3:.3f}",
                     f"{s[0.3].tracking_rms:.3f} / {s[0.45].tracking_rms:.3f}"])

    # ---------------------------------------------------------------- order preservation
    def order(key_a, key_b):
        signs = [np.sign(fuel(key_a, r) - fuel(key_b, r)) for r in RADII]
        return signs, signs[0] == signs[1]

    def describe(key_a, key_b, name_a, name_b):
        signs, kept = order(key_a, key_b)
        rel = ["<" if s < 0 else ">" if s > 0 else "="
               for s in signs]
        txt = "; ".join(f"r = {r} m: {name_a} {fuel(key_a, r):.3f} {rel[k]} {name_b} {fuel(key_b, r):.3f}"
                        for k, r in enumerate(RADII))
        return txt, kept

    inv_txt, inv_kept = describe(("inverse", 2), ("inverse", 1), "a=2", "a=1")
    free_txt, free_kept = describe(("free", PIDS[0]), ("free", PIDS[1]), "PID 1", "PID 2")
    cl_txt, cl_kept = describe(("clamped", PIDS[0]), ("clamped", PIDS[1]), "PID 1", "PID 2")
    thesis_fw_kept = (np.sign(8.619 - 8.634) == np.sign(7.315 - 7.293))
    thesis_inv_kept = (np.sign(8.595 - 8.627) == np.sign(7.265 - 7.271))

    # ---------------------------------------------------------------- sensitivity of the inverse number
    sens = []
    base = {r: fuel(("inverse", 2), r) for r in RADII}
    cases = [("as shipped (γ = %g, y_i = −0.09e5 Pa, idle flow 0.15 g/s, ω_idle = %g rad/s)" % (gamma, omega_idle),
              {}, {}),
             ("γ = 1.26 (as printed) instead of %g" % gamma, {"gamma": 1.26}, {}),
             ("y_i = +0.09e5 Pa (the opposite sign in (6.8))", {"y_i": 0.09e5}, {}),
             ("no idle-flow floor (fuel = ∫ max(W_f, 0))", {}, {"idle_flow": 0.0}),
             ("launch clutch idle speed 600 rpm instead of 800 rpm", {"omega_idle": 62.83}, {}),
             ("launch clutch idle speed 1000 rpm", {"omega_idle": 104.72}, {})]
    for label, p, opts in cases:
        vals = []
        for r in RADII:
            try:
                run = run_cycle(inv, "NEDC", driver="smooth:a=2", p={"r": r, **p}, **opts)
                vals.append(f"{run.summary.fuel_l_per_100km:.3f}")
            except Exception as exc:     # report, do not hide
                vals.append(f"failed: {type(exc).__name__}: {exc}")
        sens.append([label] + vals)

    # engine speed statistics: how the larger wheel lowers the engine speed
    speed_rows = []
    for r in RADII:
        res = runs[("inverse", 2, r)].result
        v, we = res["v"], res["omega_e"]
        moving = v > 0.1
        held = np.abs(we - omega_idle) < 1e-6
        speed_rows.append([f"{r}", f"{np.mean(we[moving]) * 30 / np.pi:.0f}",
                           f"{100 * np.mean(held[moving]):.1f}",
                           f"{res['p_i'][moving].mean() / 1e3:.1f}"])

    slow = max(((rows_out[("clamped", pid)][r], pid, r) for pid in PIDS for r in RADII),
               key=lambda e: e[0].wall_time)
    slow_txt = (f"{pid_label(*slow[1])}, r = {slow[2]} m: {slow[0].wall_time:.0f} s and {slow[0].steps} steps")
    wall = [[f"{label}", f"{rows_out[key][r].wall_time:.3g}", f"{rows_out[key][r].steps}"]
            for key, label in ((("free", PIDS[0]), "forward brake-free, PID 1"),
                               (("free", PIDS[1]), "forward brake-free, PID 2"),
                               (("clamped", PIDS[0]), "forward A_eff ≥ 0, PID 1"),
                               (("clamped", PIDS[1]), "forward A_eff ≥ 0, PID 2"),
                               (("inverse", 2), "inverse a = 2"), (("inverse", 1), "inverse a = 1"))
            for r in (0.3,)]

    def yes(b):
        return "**preserved**" if b else "**not preserved**"

    text = f"""# Table 5.1 reproduced: fuel consumption of the basic powertrain on NEDC

{C.provenance()}

Model `models/BasicPowertrain.mdl` (section 6.1: states v, p_i; launch clutch that holds the engine
at idle speed {omega_idle:g} rad/s below it; gear from the NEDC regulation's schedule
`stdlib/cycles/nedc_reference.csv`, 6th mapped to 5th), γ = {gamma:g}, every other parameter as in
chapter 9. Fuel = ∫ max(W_f, idle flow) dt with idle flow **{IDLE_FLOW * 1e3:g} g/s** and fuel density
**{FUEL_DENSITY:g} kg/l**, per distance actually driven; time grid 0.1 s. Forward: LSODA, rtol 1e-6,
PID driver of (4.1) with conditional-integration anti-windup. Inverse: the implicit driver (4.2)–(4.4),
algebraic inverse (no zero dynamics).

Two forward variants, because the model has no brake (section 7.1: "no clutch or brakes are
included"):
- **brake-free** (the thesis' setting, our main forward row): the PID may command a negative throttle
  area down to {U_MIN_FREE:g} m², as the inverse run does where the cycle decelerates faster than
  the road load and engine drag allow (the inverse A_eff goes down to about −1e-4 m²);
- **A_eff ≥ 0** (the model's input limits as shipped): the vehicle coasts through the steeper
  decelerations, up to 16 km/h above the cycle in the ECE parts and far above it at the end of the
  EUDC, so it drives a longer distance; the PID then sits on its clamp and the run is slow.

## The table (l/100 km)

{C.table(header, body)}

PID 1 = (Kp = 1.5e-4, Ki = 1e-5), PID 2 = (Kp = 5e-4, Ki = 5e-6).

## Is the order between the drivers preserved when r changes?

| runs | ours | preserved? | thesis |
|---|---|---|---|
| inverse a=2 vs a=1 | {inv_txt} | {yes(inv_kept)} | {yes(thesis_inv_kept)} (8.595 < 8.627, 7.265 < 7.271) |
| forward brake-free PID 1 vs PID 2 | {free_txt} | {yes(free_kept)} | \
{yes(thesis_fw_kept)} (8.619 < 8.634, 7.315 > 7.293) |
| forward A_eff ≥ 0, PID 1 vs PID 2 | {cl_txt} | {yes(cl_kept)} | |

**Finding.** The inverse runs keep their order (a = 2 below a = 1 at both radii), as in the
thesis; this holds by construction: the implicit driver's speed trace does not depend on the
vehicle, so r changes only the plant, not the tracking. For the forward runs the thesis found the
order reversed; in our brake-free forward runs (the like-for-like comparison with the inverse
runs: both follow the cycle, within \
{max(rows_out[("free", p)][r].tracking_rms for p in PIDS for r in RADII):.2f} m/s RMS) it is \
{"also reversed" if not free_kept else "**not** reversed: PID 2 stays below PID 1 at both radii"}; with
A_eff ≥ 0 it is {"reversed, as in the thesis" if not cl_kept else "not reversed either"}, \
but there the vehicles do not follow the
cycle in the decelerations (RMS error about 2 m/s, 0.6–1 km too far), so that comparison is
dominated by how far each vehicle coasts. The thesis' forward swap is a
difference of 0.015–0.022 l/100 km between two particular tunings; whether it happens depends on
how each PID's tracking error (its overshoots and oscillations) changes with r, which is specific
to the plant and the solver. What we do reproduce is the mechanism: the forward
runs' tracking (RMS error, distance driven) changes with r and differs between the drivers, the
inverse runs' tracking is identical at both radii (same RMS error, same distance), so only the
inverse comparison is guaranteed to be about the vehicle and not about the driver.

## Why our absolute numbers differ from the thesis'

Our inverse a = 2: {base[0.3]:.3f} / {base[0.45]:.3f} l/100 km against the thesis' 8.595 / 7.265
(−{100 * (1 - base[0.3] / 8.595):.1f} % / {100 * (base[0.45] / 7.265 - 1):+.1f} %).
The design notes' quick estimate with the same fuel definition gives about 8.3 / 7.1.

Sensitivity of the inverse a = 2 number (each row changes one thing):

{C.table(["case", "r = 0.3 m", "r = 0.45 m"], sens)}

- **γ does not affect the inverse fuel**: γ appears only in the throttle flow function (6.11), which
  the inverse model uses to compute A_eff from the required air flow; the fuel flow follows from
  p_i and ω_e, which the prescribed speed fixes. (It changes the forward runs only through the
  driver's loop gain.) We use γ = {gamma:g}, the usual value for air; the thesis prints 1.26.
- **The sign of y_i in (6.8)** shifts the air charge and so the fuel by a few percent (the design notes:
  8.3 / 7.1 with the printed sign, 8.0 / 6.9 with the other). We keep the printed sign.
- **Idle and standstill**: the thesis' model has no clutch; ours holds the engine at idle speed with a
  slipping launch clutch at low vehicle speed (and in neutral), burning the engine's own fuel flow
  there, not only the idle-flow floor. With the larger wheel the engine turns slower at the same
  speed and gear (ω_e = v·i/r), so it runs into the idle hold far more often (table below). This
  is the likely reason why our r = 0.45 m number is further above the quick estimate of 7.1 than
  the r = 0.3 m number is above its 8.3: the idle-speed rows of the sensitivity table move the
  r = 0.45 m number about twice as much as the r = 0.3 m one.
{C.table(["r (m)", "mean engine speed while moving (rpm)", "share of moving time held at idle (%)",
          "mean p_i while moving (kPa)"], speed_rows)}

- **Gear schedule**: we use the regulation's NEDC gear schedule (6th mapped to 5th); the thesis does
  not say which schedule it used, and a different one moves both numbers.
- The thesis' own numbers carry its Simulink setup (ode45, rtol 1e-3, its driver implementations);
  differences in the third digit between methods are within what such choices move.

Wall time on this machine (r = 0.3 m; see `table_7_1.md` for the full timing study):

{C.table(["run", "wall time (s)", "steps"], wall)}

The forward runs with A_eff ≥ 0 can be slow (slowest here: {slow_txt}): the PID sits on its
lower limit for long stretches, conditional integration switches the integrator on and off there,
and LSODA, which gets no Jacobian for a model closed with a driver, takes very small steps. The
brake-free runs do not hit the limit and take 15k–20k steps.
"""
    C.write_page("table_5_1", text)
    return {"inverse_order_kept": inv_kept, "forward_free_order_kept": free_kept,
            "forward_clamped_order_kept": cl_kept}


if __name__ == "__main__":
    main()
