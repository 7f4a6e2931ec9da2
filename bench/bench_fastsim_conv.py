"""The conventional car side by side with FASTSim 3.x (issue 19): FASTSim's 2012 Ford Fusion over
UDDS, HWFET and WLTC class 3b (our cycles, on FASTSim's 1-s steps) against our inverse run of
models/ConventionalCar.mdl, whose parameters and fuel map are read from the same FASTSim file
(mdlsim.stdlib.fastsim_conventional), in one run on the same machine: fuel per distance, where it
goes (the engine's output, its mean efficiency, the friction brake), wall time.

    python bench/bench_fastsim_conv.py [--repeat 10] [--grids 1,0.1] [--out bench/results/fastsim_conv.md]

Fuel energy (FASTSim's ``energy_fuel_joules``; ours the integral of ``P_fuel``) per distance, and
in l/100 km with the fuel's heating value of the file and a gasoline density (an assumption: the
file has none). Timings are the best of ``--repeat`` runs after a warm-up: FASTSim
``SimDrive(veh, cyc)`` and ``run()``; ours the whole ``run_cycle`` call. FASTSim's figures are also
written to bench/results/fastsim_conv.json, for the test where FASTSim is not installed.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mdlsim.compiler.pipeline import load  # noqa: E402
from mdlsim.stdlib import fastsim_conventional as fc  # noqa: E402
from mdlsim.stdlib import fastsim_vehicle as fv  # noqa: E402
from mdlsim.stdlib.cycles import load_cycle  # noqa: E402
from mdlsim.stdlib.simulation import run_cycle  # noqa: E402

CYCLES = ("UDDS", "HWFET", "WLTC")
MODEL = ROOT / "models" / "ConventionalCar.mdl"
#: the inverse follows the trace as FASTSim does (its 1-s steps): the least smoothing (as the
#: electric car's bench)
DRIVER = "smooth:a=0.5"
GRIDS = (1.0, 0.1)
#: the goal of issue 19: fuel within 3 % of FASTSim's
GOAL = 0.03
#: FASTSim's figures of the last run, for the test that runs without FASTSim
REFERENCE = ROOT / "bench" / "results" / "fastsim_conv.json"
#: an assumption for l/100 km: gasoline's density, kg/l (FASTSim's file gives none)
DENSITY = 0.745
#: J per MJ
J_PER_MJ = 1e6


def _best(fn, repeat: int) -> tuple[float, object]:
    out = fn()
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def fastsim_run(name: str, repeat: int) -> dict:
    """FASTSim's Fusion over our cycle ``name`` on 1-s steps: its energies and its best wall time."""
    import fastsim

    cyc = load_cycle(name)
    t = np.round(np.arange(0.0, float(cyc.t[-1]) + 0.5, 1.0), 10)
    fcyc = fv.fastsim_cycle(t, cyc.speed(t))
    veh = fastsim.Vehicle.from_resource(fc.FUSION_RESOURCE)

    def one():
        sd = fastsim.SimDrive(veh, fcyc)
        sd.run()
        return sd
    wall, sd = _best(one, repeat)
    d = sd.to_dict()["veh"]
    conv, state = d["pt_type"]["Conv"], d["state"]
    return {"tool": f"FASTSim {fastsim.__version__}", "wall_s": wall,
            "distance_m": float(state["dist_meters"]),
            "fuel_j": float(conv["fc"]["state"]["energy_fuel_joules"]),
            "engine_j": float(conv["fc"]["state"]["energy_prop_joules"] + conv["fc"]["state"]["energy_aux_joules"]),
            "transmission_loss_j": float(conv["transmission"]["state"]["energy_loss_joules"]),
            "brake_j": _fastsim_braking(d),
            "trace_met": bool(state.get("cyc_met_overall", True))}


def _fastsim_braking(veh: dict) -> float:
    """The energy FASTSim's friction brake takes: its negative tractive power over its steps (FASTSim
    3.1's ``energy_brake_joules`` of a conventional car is minus its positive tractive energy: its
    history's ``pwr_brake_watts`` is minus ``pwr_tractive_watts`` on the driving steps, 0 on the
    braking ones)."""
    h = veh["history"]
    t = np.asarray(h["time_seconds"], dtype=float)
    p = np.asarray(h["pwr_tractive_watts"], dtype=float)
    return float(-np.sum(np.minimum(p[1:], 0.0) * np.diff(t)))


def _energy(result, name: str) -> float:
    return float(np.trapezoid(np.asarray(result[name], dtype=float), np.asarray(result.t, dtype=float)))


def our_run(inv, name: str, repeat: int, dt: float = 0.1) -> dict:
    """Our inverse run of the Fusion over ``name``: its energies and its best wall time."""
    wall, run = _best(lambda: run_cycle(inv, name, DRIVER, dt=dt), repeat)
    r = run.result
    engine = _energy(r, "P_e")
    share = np.asarray(r["split.F_eng"], dtype=float) * np.asarray(r["v"], dtype=float)
    eta_t = float(inv.PARAMETERS["eta_t"])
    return {"tool": "mdlsim inverse", "wall_s": wall, "distance_m": run.summary.distance_m,
            "fuel_j": _energy(r, "P_fuel"), "engine_j": engine,
            "transmission_loss_j": float(np.trapezoid(share * (1.0 / eta_t - 1.0), np.asarray(r.t))),
            "brake_j": _energy(r, "P_brake"), "trace_met": not run.summary.stretches,
            "infeasible": int(r.stats.get("infeasible_points", 0))}


def measure(repeat: int = 10, cycles=CYCLES, grids=GRIDS) -> dict:
    inv = load(MODEL, "inverse")
    rows = []
    for name in cycles:
        fs = fastsim_run(name, repeat)
        ours = {dt: our_run(inv, name, repeat, dt) for dt in grids}
        rows.append({"cycle": name, "fastsim": fs, "ours": ours})
        print(f"  {name}: FASTSim {per_100km(fs):.2f}, ours {per_100km(ours[grids[-1]]):.2f} MJ/100 km",
              file=sys.stderr, flush=True)
    return {"rows": rows, "repeat": repeat, "grids": grids, **fastsim_checks()}


def fastsim_checks() -> dict:
    """Whether the project's copy of FASTSim's Fusion is what the installed FASTSim gives."""
    import fastsim
    import yaml

    veh = fastsim.Vehicle.from_resource(fc.FUSION_RESOURCE)
    return {"file_matches": fv.read_vehicle(fc.FUSION_FILE) == yaml.safe_load(veh.to_yaml())}


def per_100km(r: dict, key: str = "fuel_j") -> float:
    """MJ per 100 km."""
    return r[key] / J_PER_MJ / (r["distance_m"] / 1e5)


def litres_per_100km(r: dict, q_hv: float) -> float:
    return r["fuel_j"] / q_hv / DENSITY / (r["distance_m"] / 1e5)


def _row(cycle: str, dt: float, r: dict, q_hv: float, ref: dict | None = None) -> str:
    vs = "" if ref is None else f"{100 * (per_100km(r) / per_100km(ref) - 1):+.2f} %"
    return (f"| {cycle} | {r['tool']} | {dt:g} | {r['distance_m'] / 1e3:.3f} | {per_100km(r):.2f} | "
            f"{litres_per_100km(r, q_hv):.3f} | {vs} | {1e3 * r['wall_s']:.1f} |")


def _breakdown(cycle: str, ours: dict, fs: dict) -> str:
    """FASTSim / ours per 100 km: the engine's output, its mean efficiency, the losses on the way."""
    cells = [f"{per_100km(fs, k):.2f} / {per_100km(ours, k):.2f}"
             for k in ("engine_j", "transmission_loss_j", "brake_j")]
    eff = f"{fs['engine_j'] / fs['fuel_j']:.4f} / {ours['engine_j'] / ours['fuel_j']:.4f}"
    engine = f"{100 * (per_100km(ours, 'engine_j') / per_100km(fs, 'engine_j') - 1):+.2f} %"
    effd = f"{100 * ((ours['engine_j'] / ours['fuel_j']) / (fs['engine_j'] / fs['fuel_j']) - 1):+.2f} %"
    return f"| {cycle} | {cells[0]} | {engine} | {eff} | {effd} | {cells[1]} | {cells[2]} |"


def markdown(res: dict) -> str:
    load1 = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    q_hv = fc.conv_parameters(fv.read_vehicle(fc.FUSION_FILE))["q_hv"]
    grids = ",".join(f"{g:g}" for g in res["grids"])
    lines = ["# The conventional car against FASTSim: 2012 Ford Fusion", "",
             f"`python bench/bench_fastsim_conv.py --repeat {res['repeat']} --grids {grids}` on {platform.machine()}, "
             f"{os.cpu_count()} CPUs (shared), Python {platform.python_version()}; load average (1 min) {load1:.2f}. "
             f"FASTSim's file in models/fastsim/ is the installed FASTSim's: {'yes' if res['file_matches'] else 'NO'}. "
             f"Our driver: `{DRIVER}`; FASTSim on 1-s steps.", "",
             f"Fuel per distance: its energy (MJ/100 km) and l/100 km with the file's heating value "
             f"({q_hv / 1e6:g} MJ/kg) and a density of {DENSITY} kg/l (an assumption). Wall time: the best of the "
             "repeats, one cycle.", "",
             "| cycle | tool | grid [s] | distance [km] | fuel [MJ/100 km] | fuel [l/100 km] | vs FASTSim "
             "| wall [ms] |",
             "|---|---|---:|---:|---:|---:|---:|---:|"]
    for row in res["rows"]:
        fs = row["fastsim"]
        lines.append(_row(row["cycle"], 1.0, fs, q_hv))
        lines += [_row(row["cycle"], dt, ours, q_hv, fs) for dt, ours in row["ours"].items()]
    dt = res["grids"][-1]
    lines += ["", f"FASTSim / ours ({dt:g}-s grid), per 100 km: the engine's output (its share of the traction "
              "through the transmission and the auxiliaries), its mean efficiency, and the losses on the way:", "",
              "| cycle | engine out [MJ] | difference | engine efficiency | difference | transmission loss [MJ] "
              "| friction brake [MJ] |", "|---|---:|---:|---:|---:|---:|---:|"]
    lines += [_breakdown(row["cycle"], row["ours"][dt], row["fastsim"]) for row in res["rows"]]
    flags = [(row["cycle"], row["fastsim"]["trace_met"], row["ours"][dt]["infeasible"]) for row in res["rows"]]
    lines += ["", "Trace met (FASTSim) / infeasible points (ours): "
              + "; ".join(f"{c}: {'yes' if met else 'NO'} / {n}" for c, met, n in flags) + "."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=10)
    ap.add_argument("--grids", default=",".join(f"{g:g}" for g in GRIDS), help="our grid steps (s)")
    ap.add_argument("--cycles", default=",".join(CYCLES))
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "fastsim_conv.md"))
    args = ap.parse_args(argv)
    grids = tuple(float(g) for g in args.grids.split(",") if g)
    res = measure(args.repeat, tuple(c for c in args.cycles.split(",") if c), grids)
    text = markdown(res)
    Path(args.out).write_text(text, encoding="utf-8")
    REFERENCE.write_text(json.dumps({r["cycle"]: {"fastsim": r["fastsim"]} for r in res["rows"]}, indent=1) + "\n",
                         encoding="utf-8")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
