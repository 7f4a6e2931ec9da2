"""Per-cycle wall time next to FASTSim 3.x (issue 7): FASTSim's 2012 Ford Fusion demo vehicle over
NEDC and FTP-75 built from *our* cycles, against our inverse basic powertrain on the same cycles, in
the same process on the same machine.

    python bench/bench_fastsim.py [--repeat 20] [--out bench/results/fastsim.md]

FASTSim (NREL, PyPI ``fastsim``, an optional ``bench`` dependency) is the quasi-static
("backward-facing") tool a user would otherwise pick: per 1-s time step it asks which tractive power
the trace needs and walks it back through a full conventional vehicle (driveline, transmission,
fuel converter efficiency map, auxiliary load, achieved-speed iteration where power runs out).
Ours is the inverse of a dynamic model: the smoothed cycle and its derivatives (implicit driver,
convolution with a C-infinity bump) give the throttle area, the intake manifold pressure (a state
of the forward model), the engine speed, torque and fuel flow on the whole grid at once.
Neither is a subset of the other, so the figure to compare is the cost of one simulated cycle.

Timings are best and median of ``--repeat`` runs after one warm-up run each. FASTSim: a fresh
``SimDrive(veh, cyc)`` per run (``run()`` mutates it) and ``run()``; the construction is timed
apart (it copies the vehicle). Ours: the whole ``run_cycle(...)`` call (known inputs from the gear
schedule, smoothing, ``simulate``, summary metrics).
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
from mdlsim.stdlib.cycles import load_cycle  # noqa: E402
from mdlsim.stdlib.simulation import run_cycle  # noqa: E402

VEHICLE = "2012_Ford_Fusion.yaml"
CYCLES = ("NEDC", "FTP75")
DRIVER = "smooth:a=2"
MODEL = ROOT / "models" / "BasicPowertrain.mdl"
# FASTSim's own gasoline energy content (33.7 kWh per US gallon) for its l/100 km figure
FASTSIM_GASOLINE_J_PER_L = 33.7 * 3.6e6 / 3.785411784


def fastsim_cycle(name: str, dt: float = 1.0):
    """Our cycle ``name`` as a FASTSim ``Cycle``: speed in m/s sampled on ``dt`` steps."""
    import fastsim
    cyc = load_cycle(name)
    t = np.round(np.arange(0.0, float(cyc.t[-1]) + dt / 2, dt), 10)
    v = np.asarray(cyc.speed(t), dtype=float)
    return fastsim.Cycle.from_dict({"time_seconds": t.tolist(), "speed_meters_per_second": v.tolist()})


def _times(fn, repeat: int) -> list[float]:
    fn()                                            # warm-up
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def time_fastsim(name: str, repeat: int) -> dict:
    """FASTSim's Fusion over our cycle ``name``: timings and what it computed."""
    import fastsim
    veh = fastsim.Vehicle.from_resource(VEHICLE)
    cyc = fastsim_cycle(name)
    build, run, total = [], [], []
    sd = fastsim.SimDrive(veh, cyc)
    sd.run()                                        # warm-up
    for _ in range(repeat):
        t0 = time.perf_counter()
        sd = fastsim.SimDrive(veh, cyc)
        t1 = time.perf_counter()
        sd.run()
        t2 = time.perf_counter()
        build.append(t1 - t0)
        run.append(t2 - t1)
        total.append(t2 - t0)
    d = sd.to_dict()
    vstate = d["veh"]["state"]
    fc = d["veh"]["pt_type"]["Conv"]["fc"]["state"]
    dist_km = float(vstate["dist_meters"]) / 1e3
    fuel_l = float(fc["energy_fuel_joules"]) / FASTSIM_GASOLINE_J_PER_L
    return {"tool": "FASTSim " + fastsim.__version__, "what": f"{VEHICLE}, SimDrive + run()",
            "cycle": name, "dt": 1.0, "samples": cyc.len(), "best": min(total), "median": statistics.median(total),
            "run_best": min(run), "build_best": min(build), "distance_km": dist_km,
            "fuel_l_per_100km": 100 * fuel_l / dist_km if dist_km > 0 else float("nan"),
            "note": "trace met (cyc_met_overall): " + ("yes" if vstate.get("cyc_met_overall", True) else "no")}


def gear_schedule(name: str, dt: float) -> tuple[dict, str]:
    """The gears of our run: NEDC's prescribed schedule; for FTP75 (no prescribed gears) the later
    up-shifts of docs/experiments/table_7_1.py where it has them (the default shift strategy asks
    for more than full load in FTP75's hard accelerations), else run_cycle's default strategy."""
    if name == "NEDC":
        return {}, "NEDC's gear schedule"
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


def time_ours(inv, name: str, dt: float, repeat: int) -> dict:
    """Our inverse module over cycle ``name`` on a ``dt`` grid: the whole run_cycle call."""
    runs = []
    gears, gear_note = gear_schedule(name, dt)

    def one():
        runs.append(run_cycle(inv, name, DRIVER, dt=dt, **gears))
    try:
        total = _times(one, repeat)
    except Exception as exc:                        # report, do not hide
        return {"tool": "mdlsim", "what": f"{inv.MODEL} inverse, run_cycle({DRIVER})", "cycle": name, "dt": dt,
                "samples": "", "best": float("nan"), "median": float("nan"), "run_best": float("nan"),
                "build_best": float("nan"), "distance_km": float("nan"), "fuel_l_per_100km": float("nan"),
                "note": f"{gear_note}; failed: {type(exc).__name__}: {exc}"}
    s = runs[-1].summary
    sim = [r.summary.wall_time for r in runs[1:]]
    return {"tool": "mdlsim", "what": f"{inv.MODEL} inverse, run_cycle({DRIVER})", "cycle": name, "dt": dt,
            "samples": runs[-1].result.t.size, "best": min(total), "median": statistics.median(total),
            "run_best": min(sim), "build_best": float("nan"), "distance_km": s.distance_m / 1e3,
            "fuel_l_per_100km": s.fuel_l_per_100km if s.fuel_l_per_100km is not None else float("nan"),
            "note": f"{gear_note}; {len(s.stretches)} stretches outside the input limits (no brake: A_eff < 0)"}


def measure(repeat: int = 20) -> dict:
    """Every row, and the ratios FASTSim / ours per cycle (1-s and 0.1-s grids)."""
    inv = load(MODEL, "inverse")
    rows, ratios = [], []
    for name in CYCLES:
        fs = time_fastsim(name, repeat)
        o1 = time_ours(inv, name, 1.0, repeat)
        o01 = time_ours(inv, name, 0.1, repeat)
        rows += [fs, o1, o01]
        for o in (o1, o01):
            ratios.append({"cycle": name, "dt": o["dt"], "fastsim_ms": 1e3 * fs["best"], "ours_ms": 1e3 * o["best"],
                           "ratio": fs["best"] / o["best"] if o["best"] == o["best"] else float("nan"),
                           "ratio_median": fs["median"] / o["median"] if o["median"] == o["median"] else float("nan")})
    return {"rows": rows, "ratios": ratios, "repeat": repeat}


def faster_everywhere(res: dict) -> bool:
    return all(r["ratio"] > 1 for r in res["ratios"])


def _fmt(x, spec):
    return "" if isinstance(x, str) or x != x else format(x, spec)


def markdown(res: dict, heading: str = "#") -> str:
    out = [f"{heading} Per-cycle wall time: FASTSim vs our inverse basic powertrain", "",
           f"Best and median of {res['repeat']} runs after a warm-up, one process. FASTSim: "
           f"`SimDrive(Vehicle.from_resource('{VEHICLE}'), cyc).run()` with `cyc = Cycle.from_dict(...)` "
           "built from our cycle (speed in m/s on 1-s steps); ours: `run_cycle(inv, cycle, "
           f"'{DRIVER}', dt=...)` of `models/BasicPowertrain.mdl` in inverse mode (the whole call).", "",
           "| tool | cycle | grid [s] | samples | best [ms] | median [ms] | core [ms] | distance [km] | "
           "fuel [l/100 km] | note |",
           "|---|---|---:|---:|---:|---:|---:|---:|---:|---|"]
    for r in res["rows"]:
        out.append(f"| {r['tool']}: {r['what']} | {r['cycle']} | {r['dt']:g} | {r['samples']} | "
                   f"{_fmt(1e3 * r['best'], '.2f')} | {_fmt(1e3 * r['median'], '.2f')} | "
                   f"{_fmt(1e3 * r['run_best'], '.2f')} | {_fmt(r['distance_km'], '.3f')} | "
                   f"{_fmt(r['fuel_l_per_100km'], '.2f')} | {r['note']} |")
    out += ["", "core: FASTSim `run()` alone (without building the SimDrive); ours `summary.wall_time` "
            "(smoothing + `simulate`, without the summary metrics).", "",
            "| cycle | our grid [s] | FASTSim best [ms] | ours best [ms] | FASTSim / ours (best) | "
            "FASTSim / ours (median) |",
            "|---|---:|---:|---:|---:|---:|"]
    for q in res["ratios"]:
        out.append(f"| {q['cycle']} | {q['dt']:g} | {q['fastsim_ms']:.2f} | {_fmt(q['ours_ms'], '.2f')} | "
                   f"{_fmt(q['ratio'], '.1f')}× | {_fmt(q['ratio_median'], '.1f')}× |")
    out += ["", "**What each computes.** FASTSim: quasi-static, 1-s steps, a full conventional vehicle "
            "(Fusion: mass, drag, rolling resistance, wheel inertia, transmission, a fuel converter "
            "efficiency curve, 700 W auxiliary load, idle fuel, achieved speed where the power limit is hit), "
            "no engine dynamics; the loop over time steps runs in Rust. Ours: the stable inversion of the "
            "basic powertrain (section 6.1 of the thesis): the intake manifold pressure is a state of the forward "
            "model and the engine's mean value torque, friction and pumping losses are modelled, "
            "but there is no efficiency map, auxiliary load or trace-miss logic; the cycle is smoothed "
            "(the driver) and the inverse is evaluated in vectorised NumPy on the whole grid at once. "
            "The fuel columns are for orientation only: two different vehicles (FASTSim's litres from its "
            "fuel energy at 33.7 kWh per US gallon; ours from the fuel mass flow including the idle "
            "flow, 0.745 kg/l). Our model has no brake: where the engine's drag cannot decelerate the car "
            "as the cycle does, the inverse asks for A_eff < 0, which the summary reports as stretches "
            "outside the input limits (the computation is not cut short there).", ""]
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "fastsim.md"))
    args = ap.parse_args(argv)
    load_before = os.getloadavg()
    res = measure(args.repeat)
    load_after = os.getloadavg()
    text = markdown(res)
    verdict = ("faster than FASTSim per simulated cycle on every cycle and grid: "
               + ("**met**" if faster_everywhere(res) else "**missed**"))
    machine = (f"{platform.machine()}, {os.cpu_count()} CPUs (shared), Python {platform.python_version()}, "
               f"NumPy {np.__version__}; load average (1 min) {load_before[0]:.2f} before, {load_after[0]:.2f} after")
    text = text.replace("\n\n", f"\n\n`python bench/bench_fastsim.py --repeat {args.repeat}` on {machine}.\n\n", 1)
    text += f"\nTarget: {verdict}.\n"
    print(text)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text, encoding="utf-8")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
