"""Table 7.1 analogue: wall time and solver steps, forward vs inverse, every model and cycle.

Basic and flexible powertrain on NEDC and FTP75 with the forward PID drivers of Table 7.2 and the
inverse drivers a = 1, 2, 5 of Table 7.3; the diesel model on the small-deviation trajectory of
section 7.5 (sec_7_5.py). Runs one after another on this machine; each forward run in a forked child process so that one
that does not finish within TIME_LIMIT is stopped and reported.
Writes docs/table_7_1.md.
"""
from __future__ import annotations

import numpy as np

import _common as C
from mdlsim.stdlib.drivers import PIDDriver
from mdlsim.stdlib.runtime import simulate_inverse
from mdlsim.stdlib.simulation import run_cycle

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


FTP75_UP_KMH, FTP75_DOWN_KMH = (30, 50, 65, 80), (20, 35, 50, 62)


def gear_options(cycle) -> dict:
    """NEDC: the regulation's schedule (run_cycle's default). FTP75 has none; the default shift
    strategy (up-shifts at about 1400 rpm) asks for more than full load in FTP75's hard
    accelerations (p_i above p_a, where the throttle has no authority: beta = 0 near t = 193 s), so
    FTP75 gets later up-shifts."""
    if cycle != "FTP75":
        return {}
    from mdlsim.stdlib.shifting import ShiftStrategy
    from mdlsim.stdlib.simulation import as_cycle, time_grid
    cyc = as_cycle(cycle)
    t = time_grid(cyc, 0.1)
    return {"w": {"gear": ShiftStrategy(up_kmh=FTP75_UP_KMH, down_kmh=FTP75_DOWN_KMH).schedule(cyc)(t)}}


def start_state(inv, cycle):
    """A consistent forward start for the flexible powertrain: the inverse run's state at t = 0
    (at standstill omega_e = 0 and the shaft torsion static; see sec_7_4.py)."""
    return np.asarray(run_cycle(inv, cycle, driver="smooth:a=5", **gear_options(cycle)).result.x)[:, 0]


TIME_LIMIT = 300.0      # s per forward run; a run still going then is stopped and reported


def _child(queue, name, cycle, kp, ki, u_min, x0, gears):
    try:
        run = run_cycle(C.load(name, "forward"), cycle, driver=PIDDriver(kp=kp, ki=ki, u_min=u_min),
                        **({} if x0 is None else {"x0": x0}), **gears)
        s = run.summary
        queue.put(("ok", s.wall_time, s.steps, s.tracking_rms, s.distance_m))
    except Exception as exc:          # report, do not hide
        queue.put(("failed", f"{type(exc).__name__}: {exc}"))


def forward_run(name, cycle, kp, ki, u_min, x0=None, gears=None, limit=TIME_LIMIT):
    """One forward run in a child process (forked), stopped after ``limit`` seconds.
    Returns ("ok", wall, steps, rms, distance) | ("failed", text) | ("stopped", limit)."""
    import multiprocessing as mp
    ctx = mp.get_context("fork")
    queue = ctx.Queue()
    proc = ctx.Process(target=_child, args=(queue, name, cycle, kp, ki, u_min, x0, gears or {}))
    proc.start()
    try:
        out = queue.get(timeout=limit)
    except Exception:
        out = ("stopped", limit)
    proc.join(timeout=5)
    if proc.is_alive():
        proc.terminate()
        proc.join()
    return out


def load_average() -> str:
    import os
    try:
        return "/".join(f"{v:.1f}" for v in os.getloadavg())
    except OSError:            # pragma: no cover
        return "unknown"


def diesel_runs() -> dict:
    """The diesel model on the small trajectory of sec_7_5.py, each the best of three timed calls:
    the inverse with one Picard iteration (as the thesis) and five, and the forward model driven by
    the five-iteration inverse's inputs (LSODA at rtol 1e-9 and 1e-6); label -> (wall, steps, result)."""
    import sec_7_5 as D
    dinv, dfw = C.load("DieselEGRVGT", "inverse"), C.load("DieselEGRVGT", "forward")
    t = np.round(np.arange(0.0, D.T_END + D.DT / 2, D.DT), 10)
    Y = D.trajectories(t, 1.0)
    diesel = {}

    def best_of(fn, repeat=3):
        """Shortest of ``repeat`` timed calls after one untimed warm-up call (these runs are short)."""
        out = fn()
        times = []
        for _ in range(repeat):
            with C.Stopwatch() as sw:
                out = fn()
            times.append(sw.seconds)
        return min(times), out

    for its in (1, 5):
        sec, ri = best_of(lambda its=its: simulate_inverse(dinv, t, Y, iterations=its))
        diesel[f"inverse, {its} Picard iteration{'s' if its > 1 else ''}"] = (sec, ri.stats.get("steps"), ri)
    ri5 = diesel["inverse, 5 Picard iterations"][2]
    sec, rf = best_of(lambda: D.forward_of(dfw, t, ri5))
    diesel["forward (inverse inputs), LSODA rtol 1e-9"] = (sec, rf.stats.get("steps"), rf)
    sec, rf6 = best_of(lambda: dfw.simulate(t, np.asarray(ri5.u), x0=np.asarray(ri5.x)[:, 0], method="LSODA",
                                            rtol=1e-6))
    diesel["forward (inverse inputs), LSODA rtol 1e-6"] = (sec, rf6.stats.get("steps"), rf6)
    return diesel


def forward_inverse_ratios(timing: dict, diesel: dict) -> list:
    """Rows of the ratio table: per model and cycle the mean forward and inverse wall times and steps over
    the drivers whose runs finished, beside the thesis' means over the same drivers; then the diesel."""
    ratio_rows = []
    for short in MODELS:
        for cyc in CYCLES:
            # only the runs that finished (a stopped forward run is left out and counted)
            fin_f = [n for n in (1, 2, 3) if np.isfinite(timing[(short, n, cyc)][0])]
            fin_i = [n for n in (4, 5, 6) if np.isfinite(timing[(short, n, cyc)][0])]
            if not fin_f or not fin_i:
                ratio_rows.append([short, cyc, f"({len(fin_f)} of 3 finished)", f"({len(fin_i)} of 3)", "", "",
                                   "", "", ""])
                continue
            f = [timing[(short, n, cyc)][0] for n in fin_f]
            i = [timing[(short, n, cyc)][0] for n in fin_i]
            fs = [timing[(short, n, cyc)][1] for n in fin_f]
            is_ = [timing[(short, n, cyc)][1] for n in fin_i]
            tf = [THESIS[(short, n, cyc)][0] for n in fin_f]
            ti = [THESIS[(short, n, cyc)][0] for n in fin_i]
            which = "" if len(fin_f) == 3 else (f" (forward: driver{'s' if len(fin_f) > 1 else ''} "
                                                f"{', '.join(map(str, fin_f))} only)")
            ratio_rows.append([short, cyc + which, f"{np.mean(f):.3g}", f"{np.mean(i):.3g}",
                               f"{np.mean(f) / np.mean(i):.3g}",
                               f"{np.mean(fs) / max(np.mean(is_), 1):.3g}",
                               f"{np.mean(tf):.3g}", f"{np.mean(ti):.3g}", f"{np.mean(tf) / np.mean(ti):.3g}"])
    dk = list(diesel)
    ratio_rows.append(["Diesel", "7.5 trajectory (10 s); forward rtol 1e-6, inverse 1 iteration",
                       f"{diesel[dk[3]][0]:.3g}", f"{diesel[dk[0]][0]:.3g}",
                       f"{diesel[dk[3]][0] / diesel[dk[0]][0]:.3g}",
                       f"{(diesel[dk[3]][1] or 0) / max(diesel[dk[0]][1] or 1, 1):.3g}",
                       "12.9", "8.66", f"{12.9 / 8.66:.3g}"])
    return ratio_rows


def main():
    load_before = load_average()
    rows, timing = [], {}
    for short, name in MODELS.items():
        C.load(name, "forward")     # loaded once here, so that the forked forward runs find it in memory
        inv = C.load(name, "inverse")
        for a in SMOOTH:        # warm-up: the bump kernel's derivatives are derived once per process
            run_cycle(inv, "NEDC", driver=f"smooth:a={a}", t_end=30.0)
        for cyc in CYCLES:
            x0 = start_state(inv, cyc) if short == "Flex" else None
            for n, (kp, ki) in enumerate(PIDS[short], start=1):
                key = (short, n, cyc)
                out = forward_run(name, cyc, kp, ki, U_MIN_FREE, x0, gear_options(cyc))
                if out[0] == "ok":
                    timing[key] = (out[1], out[2])
                    note = f"tracking RMS {out[3]:.3f} m/s"
                elif out[0] == "stopped":
                    timing[key] = (float("nan"), None)
                    note = f"**stopped after {TIME_LIMIT:g} s** (not finished)"
                else:
                    timing[key] = (float("nan"), None)
                    note = f"failed: {out[1]}"
                th = THESIS[key]
                rows.append([f"{short} powtrn {n}", cyc, "forward", f"PID Kp={kp:g}, Ki={ki:g}",
                             f"{timing[key][0]:.3g}", f"{timing[key][1]}", "LSODA 1e-6",
                             f"{th[0]:g}", f"{th[1]}", th[2], note])
                print(rows[-1][:6], flush=True)
            for n, a in enumerate(SMOOTH, start=4):
                key = (short, n, cyc)
                th = THESIS[key]
                try:
                    run = run_cycle(inv, cyc, driver=f"smooth:a={a}", **gear_options(cyc))
                except Exception as exc:        # report, do not hide
                    timing[key] = (float("nan"), None)
                    rows.append([f"{short} powtrn {n}", cyc, "inverse", f"a = {a}", "", "", "",
                                 f"{th[0]:g}", f"{th[1]}", th[2], f"failed: {type(exc).__name__}: {exc}"])
                    continue
                s = run.summary
                timing[key] = (s.wall_time, s.steps)
                method = run.result.stats.get("method", "")
                rows.append([f"{short} powtrn {n}", cyc, "inverse", f"a = {a}", f"{s.wall_time:.3g}",
                             f"{s.steps}", "algebraic" if "algebraic" in str(method) else str(method),
                             f"{th[0]:g}", f"{th[1]}", th[2], f"tracking RMS {s.tracking_rms:.3f} m/s"])
                print(rows[-1][:6], flush=True)

    # forward with the shipped input limits A_eff >= 0 (the PID on its clamp), one row per model
    clamped = []
    for short, name, n in (("Basic", "BasicPowertrain", 2), ("Flex", "FlexPowertrain", 3)):
        kp, ki = PIDS[short][n - 1]
        x0 = start_state(C.load(name, "inverse"), "NEDC") if short == "Flex" else None
        out = forward_run(name, "NEDC", kp, ki, None, x0)
        free = f"{timing[(short, n, 'NEDC')][0]:.3g} / {timing[(short, n, 'NEDC')][1]}"
        if out[0] == "ok":
            clamped.append([f"{short} powtrn {n}", "NEDC", f"PID Kp={kp:g}, Ki={ki:g}, A_eff ≥ 0",
                            f"{out[1]:.3g}", f"{out[2]}", free,
                            f"tracking RMS {out[3]:.3f} m/s, distance {out[4] / 1e3:.3f} km"])
        else:
            clamped.append([f"{short} powtrn {n}", "NEDC", f"PID Kp={kp:g}, Ki={ki:g}, A_eff ≥ 0", "", "", free,
                            f"stopped after {TIME_LIMIT:g} s" if out[0] == "stopped" else f"failed: {out[1]}"])
        print(clamped[-1][:5], flush=True)

    diesel = diesel_runs()
    drows = [[k, f"{v[0]:.3g}", f"{v[1]}",
              f"{THESIS_DIESEL['inverse' if k.startswith('inverse') else 'forward'][0]:g}",
              f"{THESIS_DIESEL['inverse' if k.startswith('inverse') else 'forward'][1]}"] for k, v in diesel.items()]

    ratio_rows = forward_inverse_ratios(timing, diesel)

    load_after = load_average()
    stopped = [f"{k[0]} powtrn {k[1]} on {k[2]}" for k, v in timing.items() if not np.isfinite(v[0])]
    stopped_note = "" if not stopped else (
        "**Runs that did not finish** within the limit: " + ", ".join(stopped) + ". Diagnosed for Flex "
        "powtrn 1 on NEDC (a separate run with growing end times): the first 212 s take 9 s and 62k steps; "
        "in the launch from the second ECE standstill (t ≈ 206–220 s) the engine speed goes down to "
        "−117 rad/s (the model has no clutch, so at standstill engine and vehicle stand still together, and "
        "the stiffer PIDs wind the drive shaft up enough to turn the engine backwards), and from there on "
        "LSODA's steps collapse: 400 s were not reached after more than 200 s of wall time. The thesis "
        "(section 7.1) says these models do not describe standstill; its Simulink runs finished (277–551 s).")
    text = f"""# Table 7.1 analogue: simulation time, forward vs inverse

{C.provenance()}

Load average (1/5/15 min) at the start of the timing runs: {load_before}, at the end: {load_after}
(2 shared cores: a load above 2 means other jobs ran at the same time and stretched our wall
times; the step counts do not depend on it).

All runs one after another on this machine (each forward run in a forked child process, stopped
and reported if it has not finished after {TIME_LIMIT:g} s): wall time of the simulation call only
(`run_cycle(...).summary.wall_time`: compiling and loading the generated module are not counted; they
are cached; a short warm-up run per implicit driver derives the bump kernel's derivatives first). \
The thesis' numbers are Matlab/Simulink (2005) on the computer of that time: they are
**not comparable in absolute terms**, only the ratio forward/inverse is. Our forward solver is
SciPy's LSODA (rtol 1e-6) in Python, integrating plant and PID driver together without a Jacobian;
the inverse of the basic powertrain is algebraic (one vectorised evaluation on the 0.1-s grid:
"1 step"; Simulink took its 50 default steps), the flexible powertrain's zero dynamics η = p_i is
solved by BDF2 on the 0.1-s grid (the steps are the grid points), the diesel's by the Picard iteration
on a 0.01-s grid. Forward drivers: Table 7.2, brake-free (A_eff ≥ {U_MIN_FREE:g} m², see
`table_5_1.md`); inverse drivers: Table 7.3. FTP75 has no prescribed gears: the shift strategy of
`stdlib/shifting.py` gives them, with up-shifts at {FTP75_UP_KMH} km/h and down-shifts at
{FTP75_DOWN_KMH} km/h (gears 1↔2 … 4↔5). With the strategy's defaults (up-shifts at about 1400 rpm)
the inverse basic powertrain fails on FTP75: in the hard accelerations around t = 193 s in 5th gear the
prescribed speed needs p_i above ambient pressure, where the throttle flow has no authority, and
the run time stops with "the decoupling matrix beta is singular at t = 193.5 s …". \
The flexible powertrain's forward runs start from the inverse
run's state at t = 0 (see `sec_7_4.md`); the basic powertrain's from its start values with v = 0.

## Basic and flexible powertrain

{C.table(["model", "cycle", "method", "driver", "wall time (s)", "steps", "solver", "thesis (s)",
          "thesis steps", "thesis solver", "note"], rows)}

{stopped_note}

## Diesel engine (section 7.5 small-deviation trajectory, 10 s)

{C.table(["run", "wall time (s)", "steps", "thesis (s)", "thesis steps"], drows)}

Diesel times are the shortest of three calls after an untimed warm-up call (the first call of a
module pays one-off costs that are larger than these runs). \
The thesis used one Picard iteration for its timing; the forward diesel run is driven by the inverse
inputs (there is no forward driver for it). Forward steps are LSODA's; the inverse "steps" are the
grid points of one pass (the Picard iteration works on the whole grid at once).

## Ratios (mean over the drivers of each kind whose runs finished; the thesis' means over the same drivers)

{C.table(["model", "cycle", "ours: forward (s)", "ours: inverse (s)", "ours: ratio", "ours: step ratio",
          "thesis: forward (s)", "thesis: inverse (s)", "thesis: ratio"], ratio_rows)}

## Forward with the shipped input limits (A_eff ≥ 0)

{C.table(["model", "cycle", "driver", "wall time (s)", "steps", "brake-free: wall time (s) / steps", "note"], clamped)}

With A_eff ≥ 0 the vehicle cannot follow the steeper decelerations (tracking RMS about 2 m/s, a
longer distance driven), the PID sits on its clamp and conditional integration switches its
integrator on and off; for the basic powertrain LSODA then takes far more, far smaller steps.

**Reading.** Compare the ratio columns: the thesis found the inverse runs faster by the factors in
its ratio column; ours are in "ours: ratio". The basic powertrain's inverse is algebraic and costs one
vectorised pass whatever the cycle. The flexible powertrain's inverse integrates the one-dimensional
stable zero dynamics η = p_i (eigenvalue ≈ −k_ds/c_ds = −9360 1/s at the operating point, very stiff)
with implicit BDF2 on the grid, so its cost is the grid, not the stiffness; its forward model
integrates four states plus the driver with LSODA. The diesel inverse needs no driver; its cost is
the Picard iteration.
"""
    C.write_page("table_7_1", text)
    import json
    raw = {"timing": {f"{k[0]} {k[1]} {k[2]}": v for k, v in timing.items()},
           "diesel": {k: v[:2] for k, v in diesel.items()}, "load": [load_before, load_after]}
    (C.DOCS / "figures" / "table_7_1_raw.json").write_text(json.dumps(raw, indent=1, default=str) + "\n")


if __name__ == "__main__":
    main()
