"""The electric car side by side with FASTSim 3.x (issue 19): FASTSim's 2016 Nissan Leaf over UDDS,
HWFET and WLTC class 3b (our cycles, on FASTSim's 1-s steps) against our inverse run of
models/ElectricCar.mdl, whose parameters and tables are read from the same FASTSim file
(mdlsim.stdlib.fastsim_vehicle), in one run on the same machine: energy per distance, final SOC,
wall time, and where the energies differ.

    python bench/bench_fastsim_ev.py [--repeat 10] [--grids 1,0.1] [--out bench/results/fastsim_ev.md]

FASTSim is run twice per cycle: as shipped, and with its machine's efficiency table interpolated
linearly between the nodes (FASTSim holds the lower node's value; our table interpolates), which
isolates that difference. Energies: the battery's chemical energy (what the SOC counts) and the
energy at its terminals; the terminal energy is where the two models describe the same physics
(road load, wheel inertia, reduction, machine map, auxiliaries): the batteries differ (FASTSim: a
constant efficiency; ours: an internal resistance). Timings are the best of ``--repeat`` runs after
a warm-up: FASTSim ``SimDrive(veh, cyc)`` and ``run()``; ours the whole ``run_cycle`` call.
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
from mdlsim.stdlib import fastsim_vehicle as fv  # noqa: E402
from mdlsim.stdlib.cycles import load_cycle  # noqa: E402
from mdlsim.stdlib.simulation import run_cycle  # noqa: E402

CYCLES = ("UDDS", "HWFET", "WLTC")
MODEL = ROOT / "models" / "ElectricCar.mdl"
#: the inverse follows the trace as FASTSim does (its 1-s steps): the least smoothing, 0.03 km/h RMS
#: off the trace on UDDS (smooth:a=2, the other benches' driver, rounds the accelerations off and
#: gives 0.7 % less energy on UDDS)
DRIVER = "smooth:a=0.5"
#: our grids: FASTSim's 1-s steps, and 0.1 s
GRIDS = (1.0, 0.1)
#: the goal of issue 19: energy within 3 % of FASTSim's where the physics is the same
GOAL = 0.03
#: FASTSim's figures of the last run, for the test that runs without FASTSim
REFERENCE = ROOT / "bench" / "results" / "fastsim_ev.json"


def _best(fn, repeat: int) -> tuple[float, object]:
    out = fn()
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def fastsim_run(name: str, repeat: int, linear_map: bool = False) -> dict:
    """FASTSim's Leaf over our cycle ``name`` on 1-s steps: its energies and its best wall time."""
    import fastsim

    cyc = load_cycle(name)
    t = np.round(np.arange(0.0, float(cyc.t[-1]) + 0.5, 1.0), 10)
    fcyc = fv.fastsim_cycle(t, cyc.speed(t))
    veh = fv.fastsim_vehicle(linear_map=linear_map)

    def one():
        sd = fastsim.SimDrive(veh, fcyc)
        sd.run()
        return sd
    wall, sd = _best(one, repeat)
    return {**fv.fastsim_energies(sd), "wall_s": wall, "tool": f"FASTSim {fastsim.__version__}"}


def our_run(inv, name: str, repeat: int, dt: float = 0.1) -> dict:
    """Our inverse run of the electric car over ``name``: its energies and its best wall time."""
    wall, run = _best(lambda: run_cycle(inv, name, DRIVER, dt=dt), repeat)
    out = fv.our_energies(run.result, run.summary.distance_m)
    out.update(wall_s=wall, tool="mdlsim", stretches=len(run.summary.stretches),
               outside_band=run.summary.outside_band)
    return out


def fastsim_checks() -> dict:
    """Whether the project's copy of FASTSim's Leaf is what the installed FASTSim gives, and whether
    the air density the converter names is FASTSim's."""
    import fastsim
    import yaml

    veh = fv.fastsim_vehicle()
    return {"file_matches": fv.read_vehicle() == yaml.safe_load(veh.to_yaml()),
            "density_matches": fastsim.Air.get_density() == fv.FASTSIM_AIR_DENSITY}


def measure(repeat: int = 10, cycles=CYCLES, grids=GRIDS) -> dict:
    inv = load(MODEL, "inverse")
    rows = []
    for name in cycles:
        fs = fastsim_run(name, repeat)
        fs_lin = fastsim_run(name, 0, linear_map=True)
        ours = {dt: our_run(inv, name, repeat, dt) for dt in grids}
        rows.append({"cycle": name, "fastsim": fs, "fastsim_linear": fs_lin, "ours": ours})
        print(f"  {name}: FASTSim {fv.per_100km(fs['chemical_j'], fs['distance_m']):.3f}, ours "
              f"{fv.per_100km(ours[grids[-1]]['chemical_j'], ours[grids[-1]]['distance_m']):.3f} kWh/100 km",
              file=sys.stderr, flush=True)
    return {"rows": rows, "repeat": repeat, "grids": grids, **fastsim_checks()}


def _kwh(r: dict, key: str) -> float:
    return fv.per_100km(r[key], r["distance_m"])


def _rel(ours: dict, ref: dict, key: str) -> float:
    return _kwh(ours, key) / _kwh(ref, key) - 1.0


def _share(ours: dict, ref: dict, key: str) -> float:
    """The difference of one energy per distance, as a share of FASTSim's chemical energy per distance."""
    return (_kwh(ours, key) - _kwh(ref, key)) / _kwh(ref, "chemical_j")


def _yes(flag: bool) -> str:
    return "yes" if flag else "NO"


def _header(res: dict) -> list[str]:
    load1 = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    grids = ",".join(f"{g:g}" for g in res["grids"])
    return ["# The electric car against FASTSim: 2016 Nissan Leaf", "",
            f"`python bench/bench_fastsim_ev.py --repeat {res['repeat']} --grids {grids}` on {platform.machine()}, "
            f"{os.cpu_count()} CPUs (shared), Python {platform.python_version()}; load average (1 min) {load1:.2f}. "
            f"FASTSim's file in models/fastsim/ is the installed FASTSim's: {_yes(res['file_matches'])}; "
            f"the converter's air density is fastsim.Air.get_density(): {_yes(res['density_matches'])}. "
            f"Our driver: `{DRIVER}`.",
            "", "Energy per distance in kWh/100 km; chemical: what the SOC counts; terminal: at the battery's "
            "terminals (the same physics in both models); FASTSim, linear table: FASTSim with its machine's "
            "efficiency table interpolated linearly between the nodes, as ours. Wall time: the best of the "
            "repeats, one cycle.", "",
            "| cycle | tool | grid [s] | distance [km] | chemical | terminal | final SOC | wall [ms] "
            "| vs FASTSim chemical | vs FASTSim terminal | vs FASTSim linear table, terminal |",
            "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]


def _row(cycle: str, label: str, dt: float, r: dict, refs=None) -> str:
    vs = " | | "
    if refs is not None:
        fs, lin = refs
        vs = (f"{100 * _rel(r, fs, 'chemical_j'):+.2f} % | {100 * _rel(r, fs, 'terminal_j'):+.2f} % | "
              f"{100 * _rel(r, lin, 'terminal_j'):+.2f} %")
    wall = f"{1e3 * r['wall_s']:.1f}" if r.get("wall_s") is not None else ""
    return (f"| {cycle} | {label} | {dt:g} | {r['distance_m'] / 1e3:.3f} | {_kwh(r, 'chemical_j'):.3f} | "
            f"{_kwh(r, 'terminal_j'):.3f} | {r['soc_end']:.4f} | {wall} | {vs} |")


def _differences(row: dict, dt: float) -> str:
    fs, lin, ours = row["fastsim"], row["fastsim_linear"], row["ours"][dt]
    parts = {k: _share(ours, fs, k) for k in ("chemical_j", "battery_loss_j", "machine_loss_j",
                                              "reduction_loss_j", "aux_j")}
    table = _share(lin, fs, "machine_loss_j")
    rest = parts["chemical_j"] - sum(v for k, v in parts.items() if k != "chemical_j")
    cells = [parts["chemical_j"], parts["battery_loss_j"], parts["machine_loss_j"], table,
             parts["machine_loss_j"] - table, parts["reduction_loss_j"], parts["aux_j"], rest]
    return f"| {row['cycle']} | " + " | ".join(f"{100 * c:+.2f} %" for c in cells) + " |"


def markdown(res: dict) -> str:
    lines = _header(res)
    for row in res["rows"]:
        fs, lin = row["fastsim"], row["fastsim_linear"]
        lines.append(_row(row["cycle"], fs["tool"], 1.0, fs))
        lines.append(_row(row["cycle"], fs["tool"] + ", linear table", 1.0, {**lin, "wall_s": None}))
        for dt, ours in row["ours"].items():
            lines.append(_row(row["cycle"], "mdlsim inverse", dt, ours, (fs, lin)))
    dt = res["grids"][-1]
    lines += ["", f"Where ours ({dt:g}-s grid) differs from FASTSim as shipped, as a share of FASTSim's chemical "
              "energy (positive: ours higher):", "",
              "| cycle | total | battery loss | machine loss | of it FASTSim's lower-node table | of it the rest "
              "| reduction loss | auxiliaries | the rest (road load, wheels, brake) |",
              "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    lines += [_differences(row, dt) for row in res["rows"]]
    effs = sorted({e for row in res["rows"] for e in row["fastsim"]["regen_eff"]})
    lines += ["", f"FASTSim's machine efficiency on its regenerative steps, every cycle: {effs} "
              "(its table's first value, whatever the power)."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=10)
    ap.add_argument("--grids", default=",".join(f"{g:g}" for g in GRIDS), help="our grid steps (s)")
    ap.add_argument("--cycles", default=",".join(CYCLES))
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "fastsim_ev.md"))
    args = ap.parse_args(argv)
    grids = tuple(float(g) for g in args.grids.split(",") if g)
    res = measure(args.repeat, tuple(c for c in args.cycles.split(",") if c), grids)
    text = markdown(res)
    Path(args.out).write_text(text, encoding="utf-8")
    REFERENCE.write_text(json.dumps({r["cycle"]: {k: r[k] for k in ("fastsim", "fastsim_linear")}
                                     for r in res["rows"]}, indent=1) + "\n", encoding="utf-8")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
