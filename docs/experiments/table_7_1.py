"""Table 7.1 analogue: wall time and solver steps, forward vs inverse, every model and cycle.

Basic and flexible powertrain on NEDC and FTP75 with the forward PID drivers of Table 7.2 and the
inverse drivers a = 1, 2, 5 of Table 7.3; the diesel model on the small-deviation trajectory of
section 7.5 (sec_7_5.py). One process, runs one after another, on this machine.
Writes docs/table_7_1.md.
"""
from __future__ import annotations

import numpy as np

import _common as C
from stdlib.drivers import PIDDriver
from stdlib.runtime import simulate_inverse
from stdlib.simulation import run_cycle

U_MIN_FREE = -5e-3
CYCLES = ("NEDC", "FTP75")
PIDS = {"Basic": ((6e-4, 1e-5), (1.5e-4, 1e-5), (8e-5, 1e-6)),
        "Flex": ((2e-4, 1e-5), (1.5e-4, 1e-5), (8e-5, 1e-6))}
SMOOTH = (1, 2, 5)
MODELS = {"Basic": "BasicPowertrain", "Flex": "FlexPowertrain"}
# the thesis' Table 7.1: (model, number, cycle) -> (seconds, steps, solver)
THESIS = {
    ("Basic", 1, "NEDC"): (31.4, 9033, "ode45"), ("Basic", 1, "FTP75"): (51.5, 14579, "ode45"),
    ("Basic", 2, "NEDC"): (22.5, 6682, "ode45"), ("Basic", 2, "FTP75"): (37.0, 10418, "ode45"),
    ("Basic", 3, "NEDC"): (18.2, 5512, "ode45"), ("Basic", 3, "FTP75"): (31.6, 9099, "ode45"),
    ("Basic", 4, "NEDC"): (0.31, 50, "ode45"), ("Basic", 4, "FTP75"): (0.071, 50, "ode45"),
    ("Basic", 5, "NEDC"): (0.064, 50, "ode45"), ("Basic", 5, "FTP75"): (0.070, 50, "ode45"),
    ("Basic", 6, "NEDC"): (0.033, 50, "ode45"), ("Basic", 6, "FTP75"): (0.069, 50, "ode45"),
    ("Flex", 1, "NEDC"): (551, 344448, "ode23tb"), ("Flex", 1, "FTP75"): (302, 130755, "ode45"),
    ("Flex", 2, "NEDC"): (429, 222700, "ode23tb"), ("Flex", 2, "FTP75"): (292, 125919, "ode45"),
    ("Flex", 3, "NEDC"): (365, 186025, "ode23tb"), ("Flex", 3, "FTP75"): (277, 120343, "ode45"),
    ("Flex", 4, "NEDC"): (80.9, 10206, "ode23tb"), ("Flex", 4, "FTP75"): (215, 26762, "ode23tb"),
    ("Flex", 5, "NEDC"): (40.8, 5163, "ode23tb"), ("Flex", 5, "FTP75"): (137, 16805, "ode23tb"),
    ("Flex", 6, "NEDC"): (156, 16293, "ode23tb"), ("Flex", 6, "FTP75"): (90.5, 10848, "ode23tb"),
}
THESIS_DIESEL = {"forward": (12.9, 3596), "inverse": (8.66, 2201)}


def main():
    rows, timing = [], {}
    for short, name in MODELS.items():
        fw = C.load(name, "forward")
        inv = C.load(name, "inverse")
        for cyc in CYCLES:
            for n, (kp, ki) in enumerate(PIDS[short], start=1):
                key = (short, n, cyc)
                try:
                    run = run_cycle(fw, cyc, driver=PIDDriver(kp=kp, ki=ki, u_min=U_MIN_FREE))
                    s = run.summary
                    timing[key] = (s.wall_time, s.steps)
                    note = f"tracking RMS {s.tracking_rms:.3f} m/s"
                except Exception as exc:        # report, do not hide
                    timing[key] = (float("nan"), None)
                    note = f"failed: {type(exc).__name__}: {exc}"
                th = THESIS[key]
                rows.append([f"{short} powtrn {n}", cyc, "forward", f"PID Kp={kp:g}, Ki={ki:g}",
                             f"{timing[key][0]:.3g}", f"{timing[key][1]}", "LSODA 1e-6",
                             f"{th[0]:g}", f"{th[1]}", th[2], note])
                print(rows[-1][:6], flush=True)
            for n, a in enumerate(SMOOTH, start=4):
                key = (short, n, cyc)
                run = run_cycle(inv, cyc, driver=f"smooth:a={a}")
                s = run.summary
                timing[key] = (s.wall_time, s.steps)
                th = THESIS[key]
                method = run.result.stats.get("method", "")
                rows.append([f"{short} powtrn {n}", cyc, "inverse", f"a = {a}", f"{s.wall_time:.3g}",
                             f"{s.steps}", "algebraic" if "algebraic" in str(method) else str(method),
                             f"{th[0]:g}", f"{th[1]}", th[2], f"tracking RMS {s.tracking_rms:.3f} m/s"])
                print(rows[-1][:6], flush=True)

    # forward with the shipped input limits A_eff >= 0 (the PID on its clamp), one row per model
    clamped = []
    for short, name, n in (("Basic", "BasicPowertrain", 2), ("Flex", "FlexPowertrain", 3)):
        kp, ki = PIDS[short][n - 1]
        try:
            run = run_cycle(C.load(name, "forward"), "NEDC", driver=PIDDriver(kp=kp, ki=ki))
            s = run.summary
            clamped.append([f"{short} powtrn {n}", "NEDC", f"PID Kp={kp:g}, Ki={ki:g}, A_eff ≥ 0",
                            f"{s.wall_time:.3g}", f"{s.steps}",
                            f"{timing[(short, n, 'NEDC')][0]:.3g} / {timing[(short, n, 'NEDC')][1]}",
                            f"tracking RMS {s.tracking_rms:.3f} m/s, distance {s.distance_m / 1e3:.3f} km"])
        except Exception as exc:
            clamped.append([f"{short} powtrn {n}", "NEDC", f"PID Kp={kp:g}, Ki={ki:g}, A_eff ≥ 0", "", "", "",
                            f"failed: {type(exc).__name__}: {exc}"])
        print(clamped[-1][:5], flush=True)

    # diesel: the small trajectory of sec_7_5.py; inverse with one iteration (as the thesis) and five
    import sec_7_5 as D
    dinv, dfw = C.load("DieselEGRVGT", "inverse"), C.load("DieselEGRVGT", "forward")
    t = np.round(np.arange(0.0, D.T_END + D.DT / 2, D.DT), 10)
    Y = D.trajectories(t, 1.0)
    diesel = {}
    for its in (1, 5):
        with C.Stopwatch() as sw:
            ri = simulate_inverse(dinv, t, Y, iterations=its)
        diesel[f"inverse, {its} Picard iteration{'s' if its > 1 else ''}"] = (sw.seconds, ri.stats.get("steps"), ri)
    ri5 = diesel["inverse, 5 Picard iterations"][2]
    with C.Stopwatch() as sw:
        rf = D.forward_of(dfw, t, ri5)
    diesel["forward (inverse inputs), LSODA rtol 1e-9"] = (sw.seconds, rf.stats.get("steps"), rf)
    with C.Stopwatch() as sw:
        rf6 = dfw.simulate(t, np.asarray(ri5.u), x0=np.asarray(ri5.x)[:, 0], method="LSODA", rtol=1e-6)
    diesel["forward (inverse inputs), LSODA rtol 1e-6"] = (sw.seconds, rf6.stats.get("steps"), rf6)
    drows = [[k, f"{v[0]:.3g}", f"{v[1]}",
              f"{THESIS_DIESEL['inverse' if k.startswith('inverse') else 'forward'][0]:g}",
              f"{THESIS_DIESEL['inverse' if k.startswith('inverse') else 'forward'][1]}"] for k, v in diesel.items()]

    # ratios forward / inverse per model and cycle (mean over the three drivers of each kind)
    ratio_rows = []
    for short in MODELS:
        for cyc in CYCLES:
            f = [timing[(short, n, cyc)][0] for n in (1, 2, 3)]
            i = [timing[(short, n, cyc)][0] for n in (4, 5, 6)]
            fs = [timing[(short, n, cyc)][1] or 0 for n in (1, 2, 3)]
            is_ = [timing[(short, n, cyc)][1] or 0 for n in (4, 5, 6)]
            tf = [THESIS[(short, n, cyc)][0] for n in (1, 2, 3)]
            ti = [THESIS[(short, n, cyc)][0] for n in (4, 5, 6)]
            ratio_rows.append([short, cyc, f"{np.mean(f):.3g}", f"{np.mean(i):.3g}", f"{np.mean(f) / np.mean(i):.3g}",
                               f"{np.mean(fs) / max(np.mean(is_), 1):.3g}",
                               f"{np.mean(tf):.3g}", f"{np.mean(ti):.3g}", f"{np.mean(tf) / np.mean(ti):.3g}"])
    dk = list(diesel)
    ratio_rows.append(["Diesel", "7.5 trajectory (10 s)", f"{diesel[dk[2]][0]:.3g}", f"{diesel[dk[0]][0]:.3g}",
                       f"{diesel[dk[2]][0] / diesel[dk[0]][0]:.3g}", "", "12.9", "8.66", f"{12.9 / 8.66:.3g}"])

    text = f"""# Table 7.1 analogue: simulation time, forward vs inverse

{C.provenance()}

All runs in one process, one after another, on this machine: wall time of the simulation call only
(`run_cycle(...).summary.wall_time`: compiling and loading the generated module are not counted; they
are cached). The thesis' numbers are Matlab/Simulink (2005) on the computer of that time: they are
**not comparable in absolute terms**, only the ratio forward/inverse is. Our forward solver is
SciPy's LSODA (rtol 1e-6) in Python, integrating plant and PID driver together without a Jacobian;
the inverse of the basic powertrain is algebraic (one vectorised evaluation on the 0.1-s grid:
"1 step"; Simulink took its 50 default steps), the flexible powertrain's zero dynamics η = p_i is
solved by BDF2 on the 0.1-s grid (the steps are the grid points), the diesel's by the Picard iteration
on a 0.01-s grid. Forward drivers: Table 7.2, brake-free (A_eff ≥ {U_MIN_FREE:g} m², see
`table_5_1.md`); inverse drivers: Table 7.3. FTP75 has no prescribed gears: the shift strategy of
`stdlib/shifting.py` gives them.

## Basic and flexible powertrain

{C.table(["model", "cycle", "method", "driver", "wall time (s)", "steps", "solver", "thesis (s)",
          "thesis steps", "thesis solver", "note"], rows)}

## Diesel engine (section 7.5 small-deviation trajectory, 10 s)

{C.table(["run", "wall time (s)", "steps", "thesis (s)", "thesis steps"], drows)}

The thesis used one Picard iteration for its timing; the forward diesel run is driven by the inverse
inputs (there is no forward driver for it). Forward steps are LSODA's; the inverse "steps" are the
grid points of one pass (the Picard iteration works on the whole grid at once).

## Ratios (mean of the three drivers of each kind)

{C.table(["model", "cycle", "ours: forward (s)", "ours: inverse (s)", "ours: ratio", "ours: step ratio",
          "thesis: forward (s)", "thesis: inverse (s)", "thesis: ratio"], ratio_rows)}

## Forward with the shipped input limits (A_eff ≥ 0)

{C.table(["model", "cycle", "driver", "wall time (s)", "steps", "brake-free: wall time (s) / steps", "note"], clamped)}

With A_eff ≥ 0 the vehicle cannot follow the steeper decelerations, the PID sits on its clamp and
conditional integration switches its integrator on and off: LSODA takes very small steps there.

**Reading.** Compare the ratio columns: the thesis found the inverse runs faster by the factors in
its ratio column; ours are in "ours: ratio". The basic powertrain's inverse is algebraic and costs one
vectorised pass whatever the cycle. The flexible powertrain's inverse integrates the one-dimensional
stable zero dynamics η = p_i (eigenvalue ≈ −k_ds/c_ds = −9360 1/s at the operating point, very stiff)
with implicit BDF2 on the grid, so its cost is the grid, not the stiffness; its forward model
integrates four states plus the driver with LSODA. The diesel inverse needs no driver; its cost is
the Picard iteration.
"""
    C.write_page("table_7_1", text)


if __name__ == "__main__":
    main()
