"""The hybrid car side by side with FASTSim 3.x (issue 19): FASTSim's 2016 Toyota Prius Two over
UDDS, HWFET and WLTC class 3b (our cycles, on FASTSim's 1-s steps) against our inverse run of
models/HybridCar.mdl, whose parameters and tables are read from the same FASTSim file
(mdlsim.stdlib.fastsim_hybrid), in one run on the same machine: fuel per distance, initial and
final SOC, wall time, and where the fuel differs.

    python bench/bench_fastsim_hev.py [--repeat 3] [--out bench/results/fastsim_hev.md]

Both runs are charge-balanced: FASTSim iterates its initial SOC until the final SOC equals it (its
``balance_soc``); ours starts at 0.55 and takes the final SOC as the next initial SOC until they
agree to 1e-4 (at most 5 runs). FASTSim's trace-miss check is set to ``AllowChecked``: as shipped
(``Error``) it stops on WLTC at t = 1557 s, where its engine's ramp-rate limit leaves the car
0.03 mph below the trace. Litres: both fuel energies with our engine's heating value 42.6 MJ/kg
and 0.745 kg/l. Wall time: FASTSim the best of ``--repeat`` runs of ``SimDrive(veh, cyc).run()``
(its SOC iterations included); ours the best of ``--repeat`` ``run_cycle`` calls from the balanced
initial SOC, once with the SOC integrated step by step in the compiled loop (numba) and once with
the NumPy passes' Newton on all steps at once (``--numpy-repeat``, default 1: seconds a run).
"""
from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mdlsim.compiler.pipeline import load  # noqa: E402
from mdlsim.stdlib import fastsim_hybrid as fh  # noqa: E402
from mdlsim.stdlib import fastsim_vehicle as fv  # noqa: E402
from mdlsim.stdlib.cycles import load_cycle  # noqa: E402
from mdlsim.stdlib.simulation import run_cycle  # noqa: E402

CYCLES = ("UDDS", "HWFET", "WLTC")
MODEL = ROOT / "models" / "HybridCar.mdl"
DRIVER = "smooth:a=0.5"
Q_HV, DENSITY = 42.6e6, 0.745
SOC_START, SOC_TOL, SOC_RUNS = 0.55, 1e-4, 5
#: the zero dynamics' solvers compared: the compiled step-by-step loop, and the NumPy passes'
#: Newton on all steps at once (the only one before the compiled loop took tables and a
#: non-affine input)
METHODS = {"compiled": "SOC step by step, compiled", "numpy": "SOC all steps at once, NumPy"}


def _per_100km(j: float, d: float) -> float:
    return j / 1e6 / (d / 1e5)


def fastsim_run(name: str, repeat: int) -> dict:
    """FASTSim's Prius over our cycle ``name`` on 1-s steps: its energies and its best wall time."""
    import fastsim

    cyc = load_cycle(name)
    t = np.round(np.arange(0.0, float(cyc.t[-1]) + 0.5, 1.0), 10)
    veh = fastsim.Vehicle.from_resource(fh.PRIUS_RESOURCE)
    d = fastsim.SimDrive(veh, fv.fastsim_cycle(t, cyc.speed(t))).to_dict()
    d["sim_params"]["trace_miss_opts"] = "AllowChecked"
    best, sd = float("inf"), None
    for _ in range(max(repeat, 1)):
        t0 = time.perf_counter()
        sd = fastsim.SimDrive.from_dict(d)
        sd.run()
        best = min(best, time.perf_counter() - t0)
    out = sd.to_dict()
    hev, state = out["veh"]["pt_type"]["HEV"], out["veh"]["state"]
    fc, res = hev["fc"], hev["res"]
    return {"tool": f"FASTSim {fastsim.__version__}", "distance_m": float(state["dist_meters"]),
            "fuel_j": float(fc["state"]["energy_fuel_joules"]),
            "engine_j": float(fc["state"]["energy_prop_joules"]) + float(fc["state"]["energy_aux_joules"]),
            "engine_on": float(np.mean(fc["history"]["fc_on"])),
            "soc_start": float(res["history"]["soc"][0]), "soc_end": float(res["state"]["soc"]),
            "soc_min": float(np.min(res["history"]["soc"])),
            "machine_loss_j": float(hev["em"]["state"]["energy_loss_joules"]),
            "battery_loss_j": float(res["state"]["energy_loss_joules"]),
            "reduction_loss_j": float(hev["transmission"]["state"]["energy_loss_joules"]),
            "brake_j": float(state["energy_brake_joules"]), "wall_s": best}


def _energy(result, name: str) -> float:
    return float(np.trapezoid(np.asarray(result[name], dtype=float), np.asarray(result.t, dtype=float)))


def our_run(inv, name: str, method: str, repeat: int, soc_start: float = SOC_START) -> dict:
    """Our inverse run of the hybrid over ``name`` by ``method`` (the zero dynamics' solver:
    "compiled", the SOC integrated step by step in one numba loop; "numpy", all steps at once by
    Newton on the NumPy passes), charge-balanced (see the module docstring); the wall time the
    best of ``repeat`` runs from the balanced initial SOC (the first compiled run pays numba's
    compile or cache load, the balancing runs are not timed)."""
    soc0, runs = soc_start, 0
    while True:
        run = run_cycle(inv, name, DRIVER, dt=0.1, eta0=[soc0], method=method)
        runs += 1
        soc = np.asarray(run.result["SOC"], dtype=float)
        if abs(soc[-1] - soc0) < SOC_TOL or runs == SOC_RUNS:
            break
        soc0 = float(soc[-1])
    wall = float("inf")
    for _ in range(max(repeat, 1)):
        t0 = time.perf_counter()
        run = run_cycle(inv, name, DRIVER, dt=0.1, eta0=[soc0], method=method)
        wall = min(wall, time.perf_counter() - t0)
    r = run.result
    soc = np.asarray(r["SOC"], dtype=float)
    w = np.asarray(r["wheels.w"], dtype=float)
    return {"tool": f"mdlsim inverse ({METHODS[method]})", "distance_m": run.summary.distance_m,
            "fuel_j": _energy(r, "P_fuel"),
            "engine_j": _energy(r, "engine.P"), "engine_on": float(np.mean(np.asarray(r["engine.P"]) > 1.0)),
            "soc_start": float(soc[0]), "soc_end": float(soc[-1]), "soc_min": float(soc.min()),
            "machine_loss_j": _energy(r, "machine.P_loss"), "battery_loss_j": _energy(r, "battery.P_loss"),
            "reduction_loss_j": _energy(r, "reduction.P_loss"),
            "brake_j": float(np.trapezoid(np.asarray(r["blend.T_brake"], dtype=float) * w, np.asarray(r.t))),
            "wall_s": wall, "runs": runs, "summary": run.summary, "method": r.stats.get("method", "")}


def _row(cycle: str, r: dict, ref: dict | None) -> str:
    fuel = _per_100km(r["fuel_j"], r["distance_m"])
    litres = r["fuel_j"] / Q_HV / DENSITY / (r["distance_m"] / 1e5)
    vs = "" if ref is None else f"{100 * (fuel / _per_100km(ref['fuel_j'], ref['distance_m']) - 1):+.2f} %"
    return (f"| {cycle} | {r['tool']} | {r['distance_m'] / 1e3:.3f} | {fuel:.2f} | {litres:.3f} | {vs} | "
            f"{r['soc_start']:.4f} -> {r['soc_end']:.4f} | {r['soc_min']:.4f} | {1e3 * r['wall_s']:.1f} |")


def _breakdown(cycle: str, ours: dict, fs: dict) -> str:
    """What the engine made and at what efficiency, and where it went, per 100 km (MJ)."""
    cells = []
    for key in ("engine_j", "machine_loss_j", "battery_loss_j", "reduction_loss_j", "brake_j"):
        a, b = _per_100km(fs[key], fs["distance_m"]), _per_100km(ours[key], ours["distance_m"])
        cells.append(f"{a:.2f} / {b:.2f}")
    eff = f"{fs['engine_j'] / fs['fuel_j']:.4f} / {ours['engine_j'] / ours['fuel_j']:.4f}"
    on = f"{fs['engine_on']:.3f} / {ours['engine_on']:.3f}"
    return f"| {cycle} | " + " | ".join([cells[0], eff, on, *cells[1:]]) + " |"


def markdown(rows: list, repeat: int, numpy_repeat: int) -> str:
    load1 = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    lines = ["# The hybrid car against FASTSim: 2016 Toyota Prius Two", "",
             f"`python bench/bench_fastsim_hev.py --repeat {repeat} --numpy-repeat {numpy_repeat}` on "
             f"{platform.machine()}, {os.cpu_count()} CPUs "
             f"(shared), Python {platform.python_version()}; load average (1 min) {load1:.2f}. Our driver "
             f"`{DRIVER}`, 0.1-s grid; FASTSim on 1-s steps. Both charge-balanced (see the script).", "",
             "| cycle | tool | distance [km] | fuel [MJ/100 km] | fuel [l/100 km] | vs FASTSim | SOC start -> end "
             "| lowest SOC | wall [ms] |", "|---|---|---:|---:|---:|---:|---|---:|---:|"]
    for row in rows:
        lines += [_row(row["cycle"], row["fastsim"], None)]
        lines += [_row(row["cycle"], ours, row["fastsim"]) for ours in row["ours_all"]]
    lines += ["", "Our two rows per cycle solve the same BDF2 equations of the SOC (the model's zero dynamics) "
              "to the same Newton tolerance: " + "; ".join(sorted({f"{ours['tool']}: `{ours['method']}`"
                                                                 for row in rows for ours in row["ours_all"]})) + "."]
    lines += ["", "FASTSim / ours (SOC step by step, compiled), per 100 km: the engine's output, its mean "
              "efficiency, the share of the time it runs, and the losses on the way:", "",
              "| cycle | engine out [MJ] | engine efficiency | engine on | machine loss [MJ] | battery loss [MJ] "
              "| reduction loss [MJ] | friction brake [MJ] |", "|---|---:|---:|---:|---:|---:|---:|---:|"]
    lines += [_breakdown(row["cycle"], row["ours"], row["fastsim"]) for row in rows]
    lines += ["", "Our runs' limits (summary):", ""]
    lines += [f"- {row['cycle']}: {row['ours']['summary'].extra.get('limits', '')}; energy balance: "
              f"{row['ours']['summary'].extra.get('energy balance', '')}" for row in rows]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--numpy-repeat", type=int, default=1)
    ap.add_argument("--cycles", default=",".join(CYCLES))
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "fastsim_hev.md"))
    args = ap.parse_args(argv)
    inv = load(MODEL, "inverse")
    rows = []
    for name in (c for c in args.cycles.split(",") if c):
        compiled = our_run(inv, name, "compiled", args.repeat)
        ours = [compiled, our_run(inv, name, "numpy", args.numpy_repeat, compiled["soc_start"])]
        rows.append({"cycle": name, "fastsim": fastsim_run(name, args.repeat), "ours": ours[0], "ours_all": ours})
        print(f"  {name} done", file=sys.stderr, flush=True)
    text = markdown(rows, args.repeat, args.numpy_repeat)
    Path(args.out).write_text(text, encoding="utf-8")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
