"""Per-cycle wall time next to FASTSim 3.x (issues 7 and 20): FASTSim's 2012 Ford Fusion demo vehicle
over NEDC, FTP-75, UDDS, HWFET and WLTC built from *our* cycles, against our inverse basic powertrain
on the same cycles (0.1-s and 1-s grids), in the same process on the same machine; and the flexible
powertrain's inverse run against its forward run (no FASTSim counterpart).

    python bench/bench_fastsim.py [--repeat 20] [--forward-repeat 2] [--out bench/results/fastsim.md]

WLTC: the shipped class 3b cycle; in a checkout without it, FASTSim 2.1.5's ``wltc_3b.csv`` (1-s
steps, m/s; folder ``--wltc-dir``, default /tmp/fs215/fastsim/resources/cycles).

FASTSim (NREL, PyPI ``fastsim``, an optional ``bench`` dependency) is the quasi-static
("backward-facing") tool a user would otherwise pick: per 1-s time step it asks which tractive power
the trace needs and walks it back through a full conventional vehicle (driveline, transmission,
fuel converter efficiency map, auxiliary load, achieved-speed iteration where power runs out).
Ours is the inverse of a dynamic model: the smoothed cycle and its derivatives (implicit driver,
convolution with a C-infinity bump) give the throttle area, the intake manifold pressure (a state
of the forward model), the engine speed, torque and fuel flow on the whole grid at once.
Neither is a subset of the other, so the figure to compare is the cost of one simulated cycle.

Timings are best and median of ``--repeat`` runs after one warm-up run each, wall clock, and the
best CPU time of the process (``time.process_time``), which a loaded machine disturbs less. FASTSim: a fresh
``SimDrive(veh, cyc)`` per run (``run()`` mutates it) and ``run()``; the construction is timed
apart (it copies the vehicle). Ours: the whole ``run_cycle(...)`` call (known inputs from the gear
schedule, smoothing, ``simulate``, summary metrics), on the compiled loop (``method="compiled"``,
numba, compiled before the timing: the default of a single run) and on the NumPy passes
(``method="numpy"``).
"""
from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mdlsim.compiler.pipeline import load  # noqa: E402
from mdlsim.stdlib.cycles import CYCLE_NAMES, Cycle, load_cycle  # noqa: E402
from mdlsim.stdlib.simulation import run_cycle  # noqa: E402

VEHICLE = "2012_Ford_Fusion.yaml"
CYCLES = ("NEDC", "FTP75", "UDDS", "HWFET", "WLTC")
GRIDS = (1.0, 0.1)
#: the flexible powertrain's cycles (its forward runs take seconds each)
FLEX_CYCLES = ("NEDC", "FTP75")
FLEX_MODEL = ROOT / "models" / "FlexPowertrain.mdl"
WLTC_DIR = Path("/tmp/fs215/fastsim/resources/cycles")
#: the speed-up over FASTSim that issue 20 asks for, by our grid step
TARGETS = {0.1: 5.0, 1.0: 20.0}
DRIVER = "smooth:a=2"
MODEL = ROOT / "models" / "BasicPowertrain.mdl"
# FASTSim's own gasoline energy content (33.7 kWh per US gallon) for its l/100 km figure
FASTSIM_GASOLINE_J_PER_L = 33.7 * 3.6e6 / 3.785411784


def our_cycle(name: str) -> Cycle:
    """Our cycle ``name``: a shipped one, else (a checkout without WLTC) class 3b from FASTSim 2.1.5's
    ``wltc_3b.csv`` (s, m/s) in ``WLTC_DIR``."""
    if name in CYCLE_NAMES or name != "WLTC":
        return load_cycle(name)
    data = np.genfromtxt(WLTC_DIR / "wltc_3b.csv", delimiter=",", names=True, encoding="utf-8-sig")
    return Cycle("WLTC class 3b", t=data["cycSecs"], v=data["cycMps"])


def fastsim_cycle(name: str, dt: float = 1.0):
    """Our cycle ``name`` as a FASTSim ``Cycle``: speed in m/s sampled on ``dt`` steps."""
    import fastsim
    cyc = our_cycle(name)
    t = np.round(np.arange(0.0, float(cyc.t[-1]) + dt / 2, dt), 10)
    v = np.asarray(cyc.speed(t), dtype=float)
    return fastsim.Cycle.from_dict({"time_seconds": t.tolist(), "speed_meters_per_second": v.tolist()})


def _times(fn, repeat: int) -> tuple[list[float], list[float]]:
    """Wall and CPU times of ``repeat`` calls of ``fn`` after a warm-up call."""
    fn()
    wall, cpu = [], []
    for _ in range(repeat):
        c0, t0 = time.process_time(), time.perf_counter()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return wall, cpu


def _row(tool, what, name, dt, samples, wall, cpu, core, distance_km, fuel, note) -> dict:
    return {"tool": tool, "what": what, "cycle": name, "dt": dt, "samples": samples,
            "best": min(wall) if wall else float("nan"), "median": statistics.median(wall) if wall else float("nan"),
            "cpu_best": min(cpu) if cpu else float("nan"), "run_best": core, "distance_km": distance_km,
            "fuel_l_per_100km": fuel, "note": note}


def time_fastsim(name: str, repeat: int) -> dict:
    """FASTSim's Fusion over our cycle ``name``: timings and what it computed."""
    import fastsim
    veh = fastsim.Vehicle.from_resource(VEHICLE)
    cyc = fastsim_cycle(name)
    out = {}

    def one():
        sd = fastsim.SimDrive(veh, cyc)
        t1 = time.perf_counter()
        sd.run()
        out.setdefault("run", []).append(time.perf_counter() - t1)
        out["sd"] = sd
    wall, cpu = _times(one, repeat)
    d = out["sd"].to_dict()
    vstate = d["veh"]["state"]
    fc = d["veh"]["pt_type"]["Conv"]["fc"]["state"]
    dist_km = float(vstate["dist_meters"]) / 1e3
    fuel_l = float(fc["energy_fuel_joules"]) / FASTSIM_GASOLINE_J_PER_L
    return _row("FASTSim " + fastsim.__version__, f"{VEHICLE}, SimDrive + run()", name, 1.0, cyc.len(), wall, cpu,
                min(out["run"][1:]), dist_km, 100 * fuel_l / dist_km if dist_km > 0 else float("nan"),
                "trace met (cyc_met_overall): " + ("yes" if vstate.get("cyc_met_overall", True) else "no"))


def gear_schedule(name: str, dt: float) -> tuple[dict, str]:
    """The gears of our run: NEDC's prescribed schedule; for FTP75 (no prescribed gears) the later
    up-shifts of docs/experiments/table_7_1.py where it has them (the default shift strategy asks
    for more than full load in FTP75's hard accelerations), else run_cycle's default strategy."""
    if name == "NEDC":
        return {}, "NEDC's gear schedule"
    if name != "FTP75":
        return {}, "default shift strategy"
    try:
        sys.path.insert(0, str(ROOT / "docs" / "experiments"))
        from table_7_1 import FTP75_DOWN_KMH, FTP75_UP_KMH
    except ImportError:
        return {}, "default shift strategy"
    from mdlsim.stdlib.shifting import ShiftStrategy
    from mdlsim.stdlib.simulation import time_grid
    cyc = load_cycle(name)
    gears = ShiftStrategy(up_kmh=FTP75_UP_KMH, down_kmh=FTP75_DOWN_KMH).schedule(cyc)(time_grid(cyc, dt))
    return {"w": {"gear": gears}}, f"up-shifts at {'/'.join(map(str, FTP75_UP_KMH))} km/h (table_7_1.py)"


def time_ours(inv, name: str, dt: float, repeat: int, method: str = "numpy", driver: str = DRIVER) -> dict:
    """Our module over cycle ``name`` on a ``dt`` grid: the whole run_cycle call (inverse: on the
    NumPy passes or the compiled loop, ``method``; forward: the default PID driver)."""
    runs = []
    gears, gear_note = gear_schedule(name, dt) if "gear" in inv.KNOWN else ({}, "")
    cyc = our_cycle(name)
    options = {"method": method} if inv.MODE == "inverse" else {}
    what = (f"{inv.MODEL} inverse, run_cycle({driver}), {'compiled loop' if method == 'compiled' else 'NumPy passes'}"
            if inv.MODE == "inverse" else f"{inv.MODEL} forward, run_cycle(PID), LSODA")

    def one():
        runs.append(run_cycle(inv, cyc, driver if inv.MODE == "inverse" else None, dt=dt, **gears, **options))
    try:
        wall, cpu = _times(one, repeat)
    except Exception as exc:                        # report, do not hide
        nan = float("nan")
        return _row("mdlsim", what, name, dt, "", [], [], nan, nan, nan,
                    f"{gear_note}; failed: {type(exc).__name__}: {exc}".lstrip("; "))
    s = runs[-1].summary
    core = min(r.summary.wall_time for r in runs[1:])
    note = f"{gear_note}; {len(s.stretches)} stretches outside the input limits".lstrip("; ")
    if inv.MODE == "inverse":
        note += f"; {runs[-1].result.stats.get('method', '')}"
    row = _row("mdlsim", what, name, dt, runs[-1].result.t.size, wall, cpu, core, s.distance_m / 1e3,
               s.fuel_l_per_100km if s.fuel_l_per_100km is not None else float("nan"), note)
    print(f"  {what} {name} {dt:g} s: best {1e3 * row['best']:.2f} ms", file=sys.stderr, flush=True)
    return row


def _ratio(ref: dict, ours: dict, key: str) -> float:
    return ref[key] / ours[key] if ours[key] == ours[key] else float("nan")


def measure(repeat: int = 20, forward_repeat: int = 0, cycles=CYCLES, flex_cycles=FLEX_CYCLES) -> dict:
    """Every row, and the ratios FASTSim / ours per cycle, grid and our variant (NumPy passes,
    compiled loop); the flexible powertrain's inverse runs against its forward runs."""
    inv = load(MODEL, "inverse")
    rows, ratios = [], []
    for name in cycles:
        fs = time_fastsim(name, repeat)
        rows.append(fs)
        for dt in GRIDS:
            for method in ("numpy", "compiled"):
                o = time_ours(inv, name, dt, repeat, method)
                rows.append(o)
                ratios.append({"cycle": name, "dt": dt, "variant": method, "fastsim_ms": 1e3 * fs["best"],
                               "ours_ms": 1e3 * o["best"], "ratio": _ratio(fs, o, "best"),
                               "ratio_median": _ratio(fs, o, "median"), "ratio_cpu": _ratio(fs, o, "cpu_best")})
    return {"rows": rows, "ratios": ratios, "repeat": repeat,
            "flex": measure_flex(repeat, forward_repeat, flex_cycles) if forward_repeat > 0 else None}


def measure_flex(repeat: int, forward_repeat: int, cycles=FLEX_CYCLES) -> dict:
    """FlexPowertrain: run_cycle inverse (NumPy passes, compiled BDF2) against run_cycle forward
    (PID driver, LSODA) on the 0.1-s grid."""
    inv, fwd = load(FLEX_MODEL, "inverse"), load(FLEX_MODEL, "forward")
    rows, ratios = [], []
    for name in cycles:
        f = time_ours(fwd, name, 0.1, forward_repeat)
        rows.append(f)
        for method in ("numpy", "compiled"):
            o = time_ours(inv, name, 0.1, repeat, method)
            rows.append(o)
            ratios.append({"cycle": name, "dt": 0.1, "variant": method, "forward_ms": 1e3 * f["best"],
                           "ours_ms": 1e3 * o["best"], "ratio": _ratio(f, o, "best"),
                           "ratio_cpu": _ratio(f, o, "cpu_best")})
    return {"rows": rows, "ratios": ratios}


def faster_everywhere(res: dict) -> bool:
    return all(r["ratio"] > 1 for r in res["ratios"])


def targets_met(res: dict, variant: str, key: str = "ratio") -> bool:
    """Whether our runs on ``variant`` are TARGETS faster than FASTSim everywhere (``key``: by the
    best wall times, ``ratio_cpu`` by the best CPU times)."""
    return not missed(res, variant, key)


def missed(res: dict, variant: str, key: str = "ratio") -> list[str]:
    """Where our runs on ``variant`` are not TARGETS faster than FASTSim (``key`` as in
    :func:`targets_met`), as ``HWFET 1 s: 15.2×``."""
    return [f"{q['cycle']} {q['dt']:g} s: {_times_x(q[key])}" for q in res["ratios"]
            if q["variant"] == variant and not q[key] >= TARGETS[q["dt"]]]


def verdict(res: dict, key: str) -> str:
    """``compiled: **met**; numpy: **missed** (...)`` by ``key`` (see :func:`targets_met`)."""
    return "; ".join(f"{v}: " + ("**met**" if targets_met(res, v, key) else
                                 f"**missed** ({', '.join(missed(res, v, key))})") for v in ("compiled", "numpy"))


def _fmt(x, spec):
    return "" if isinstance(x, str) or x != x else format(x, spec)


def _times_x(x, spec=".1f") -> str:
    """A ratio as ``4.2×``, empty where the run failed."""
    return _fmt(x, spec) + ("×" if x == x else "")


def _rows_table(rows: list) -> list[str]:
    out = ["| tool | cycle | grid [s] | samples | best [ms] | median [ms] | best CPU [ms] | core [ms] | "
           "distance [km] | fuel [l/100 km] | note |",
           "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
    for r in rows:
        out.append(f"| {r['tool']}: {r['what']} | {r['cycle']} | {r['dt']:g} | {r['samples']} | "
                   f"{_fmt(1e3 * r['best'], '.2f')} | {_fmt(1e3 * r['median'], '.2f')} | "
                   f"{_fmt(1e3 * r['cpu_best'], '.2f')} | {_fmt(1e3 * r['run_best'], '.2f')} | "
                   f"{_fmt(r['distance_km'], '.3f')} | {_fmt(r['fuel_l_per_100km'], '.2f')} | {r['note']} |")
    return out


def markdown(res: dict, heading: str = "#") -> str:
    out = [f"{heading} Per-cycle wall time: FASTSim vs our inverse basic powertrain", "",
           f"Best and median of {res['repeat']} runs after a warm-up, one process. FASTSim: "
           f"`SimDrive(Vehicle.from_resource('{VEHICLE}'), cyc).run()` with `cyc = Cycle.from_dict(...)` "
           "built from our cycle (speed in m/s on 1-s steps); ours: `run_cycle(inv, cycle, "
           f"'{DRIVER}', dt=..., method=...)` of `models/BasicPowertrain.mdl` in inverse mode (the whole call, "
           "summary included), on the NumPy passes and on the compiled loop (numba, compiled before the timing). "
           f"WLTC: class 3b ({'shipped' if 'WLTC' in CYCLE_NAMES else 'FASTSim 2.1.5: wltc_3b.csv'}).", ""]
    out += _rows_table(res["rows"])
    out += ["", "core: FASTSim `run()` alone (without building the SimDrive); ours `summary.wall_time` "
            "(smoothing + `simulate`, without the cycle's loading, the gear schedule and the summary metrics).", "",
            "| cycle | our grid [s] | ours on | FASTSim best [ms] | ours best [ms] | FASTSim / ours (best wall) | "
            "(median wall) | (best CPU) | target |",
            "|---|---:|---|---:|---:|---:|---:|---:|---:|"]
    for q in res["ratios"]:
        out.append(f"| {q['cycle']} | {q['dt']:g} | {q['variant']} | {q['fastsim_ms']:.2f} | "
                   f"{_fmt(q['ours_ms'], '.2f')} | "
                   f"{_times_x(q['ratio'])} | {_times_x(q['ratio_median'])} | {_times_x(q['ratio_cpu'])} | "
                   f"{TARGETS[q['dt']]:g}× |")
    flex = res.get("flex")
    if flex:
        out += ["", f"{heading}# The flexible powertrain: inverse against forward (no FASTSim counterpart)", "",
                "`run_cycle` of `models/FlexPowertrain.mdl` on the 0.1-s grid: inverse (smooth:a=2; NumPy passes, "
                "and the compiled BDF2 of the zero dynamics) against forward (the default PID driver, LSODA).", ""]
        out += _rows_table(flex["rows"])
        out += ["", "| cycle | ours on | forward best [ms] | inverse best [ms] | forward / inverse (best wall) | "
                "(best CPU) |", "|---|---|---:|---:|---:|---:|"]
        for q in flex["ratios"]:
            out.append(f"| {q['cycle']} | {q['variant']} | {_fmt(q['forward_ms'], '.1f')} | "
                       f"{_fmt(q['ours_ms'], '.2f')} | "
                       f"{_times_x(q['ratio'], '.0f')} | {_times_x(q['ratio_cpu'], '.0f')} |")
    out += ["", "The electric car against FASTSim's electric car: not measured (no electric car model ships yet).", "",
            "**What each computes.** FASTSim: quasi-static, 1-s steps, a full conventional vehicle "
            "(Fusion: mass, drag, rolling resistance, wheel inertia, transmission, a fuel converter "
            "efficiency curve, 700 W auxiliary load, idle fuel, achieved speed where the power limit is hit), "
            "no engine dynamics; the loop over time steps runs in Rust. Ours: the stable inversion of the "
            "basic powertrain (section 6.1 of the thesis): the intake manifold pressure is a state of the forward "
            "model and the engine's mean value torque, friction and pumping losses are modelled, "
            "but there is no efficiency map, auxiliary load or trace-miss logic; the cycle is smoothed "
            "(the driver) and the inverse is evaluated on the whole grid at once. "
            "The fuel columns are for orientation only: two different vehicles (FASTSim's litres from its "
            "fuel energy at 33.7 kWh per US gallon; ours from the fuel mass flow including the idle "
            "flow, 0.745 kg/l). Our model has no brake: where the engine's drag cannot decelerate the car "
            "as the cycle does, the inverse asks for A_eff < 0, which the summary reports as stretches "
            "outside the input limits (the computation is not cut short there).", ""]
    return "\n".join(out)


def main(argv=None) -> int:
    global WLTC_DIR
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--forward-repeat", type=int, default=2,
                    help="repeats of the flexible powertrain's (slow) forward runs; 0: leave its table out")
    ap.add_argument("--cycles", default=",".join(CYCLES))
    ap.add_argument("--flex-cycles", default=",".join(FLEX_CYCLES))
    ap.add_argument("--wltc-dir", default=str(WLTC_DIR))
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "fastsim.md"))
    args = ap.parse_args(argv)
    WLTC_DIR = Path(args.wltc_dir)
    load_before = os.getloadavg()
    res = measure(args.repeat, args.forward_repeat, tuple(args.cycles.split(",")), tuple(args.flex_cycles.split(",")))
    load_after = os.getloadavg()
    text = markdown(res)
    machine = (f"{platform.machine()}, {os.cpu_count()} CPUs (shared), Python {platform.python_version()}, "
               f"NumPy {np.__version__}; load average (1 min) {load_before[0]:.2f} before, {load_after[0]:.2f} after")
    command = f"python bench/bench_fastsim.py --repeat {args.repeat} --forward-repeat {args.forward_repeat}"
    text = text.replace("\n\n", f"\n\n`{command}` on {machine}.\n\n", 1)
    text += (f"\nTarget (issue 20): at least {TARGETS[0.1]:g}× FASTSim on the 0.1-s grid and "
             f"{TARGETS[1.0]:g}× on the 1-s grid on every cycle. By the best wall times: {verdict(res, 'ratio')}. "
             f"By the best CPU times: {verdict(res, 'ratio_cpu')}. (On a loaded machine the wall times favour "
             "us: FASTSim's runs of 5-20 ms are preempted, ours of under 3 ms mostly are not; the CPU times "
             "are the fairer figure there.)\n")
    print(text)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text, encoding="utf-8")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
