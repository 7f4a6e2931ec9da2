"""The electric car's design space over WLTC class 3b: its reduction ratio and its battery's size,
ranked by the electricity per distance, with the feasible region (issue 19).

    python docs/experiments/ev_sweep.py

Writes docs/ev_sweep.md and docs/figures/ev_sweep_wltc.png. One inverse run of
models/ElectricCar.mdl per set (driver smooth:a=0.5, 0.1-s grid): the battery's size E_bat sets
its capacity, resistance, current limit and the car's mass (the model's dependent parameters; the
pack's specific energy there is an assumption, 0.1 kWh/kg). A set is feasible when the run reaches
no limit: the machine's torque, power and top speed, the battery's current, the SOC window.
"""
from __future__ import annotations

import numpy as np

import _common as C

RATIOS = (4.0, 5.0, 6.0, 7.0, 8.19, 9.0, 10.0, 11.0, 12.0)
BATTERY_KWH = (10.0, 15.0, 20.0, 30.0, 40.0, 60.0)
CYCLE, DRIVER, DT = "WLTC", "smooth:a=0.5", 0.1
J_PER_KWH = 3.6e6
METRIC = "electricity_kwh_per_100km"
#: the limits in words
LIMITS = {"battery.margin_I": "battery current", "machine.margin": "machine torque or power",
          "machine.margin_w": "machine top speed", "tau_req": "torque request above its 254 N·m",
          "SOC": "SOC window"}


def run_set(inv, ratio: float, kwh: float) -> dict:
    """One set: the electricity per distance, the final SOC and the limits the run reaches."""
    from mdlsim.stdlib import electric
    from mdlsim.stdlib.simulation import run_cycle

    run = run_cycle(inv, CYCLE, DRIVER, dt=DT, p={"i_r": ratio, "E_bat": kwh * J_PER_KWH})
    chem = electric.energy(run.result, "P_chem")
    limits = run.summary.extra["limits"]
    reached = [] if limits.startswith("none reached") else [part.split(" ")[0] for part in limits.split("; ")]
    reached += [s.input for s in run.summary.stretches]
    return {"i_r": ratio, "E_bat_kWh": kwh, METRIC: chem / J_PER_KWH / (run.summary.distance_m / 1e5),
            "soc_end": float(run.result["SOC"][-1]), "feasible": 0.0 if reached else 1.0,
            "reached": ", ".join(sorted({LIMITS.get(n, n) for n in reached})) or "none"}


def ratio_spread(rows: list[dict]) -> float:
    """The largest relative spread of the electricity over the feasible ratios of one battery size."""
    spreads = []
    for kwh in BATTERY_KWH:
        e = [r[METRIC] for r in rows if r["E_bat_kWh"] == kwh and r["feasible"]]
        if len(e) > 1:
            spreads.append(max(e) / min(e) - 1.0)
    return max(spreads) if spreads else float("nan")


def sweep(inv) -> list[dict]:
    return [run_set(inv, ratio, kwh) for ratio in RATIOS for kwh in BATTERY_KWH]


def as_result(rows: list[dict]):
    from mdlsim.stdlib.sweep.result import SweepResult

    columns = {k: np.array([r[k] for r in rows], dtype=float) for k in ("i_r", "E_bat_kWh", METRIC, "feasible")}
    return SweepResult(("i_r", "E_bat_kWh"), columns)


def plot(rows: list[dict]):
    from mdlsim.stdlib.plotting import plot_sweep

    fig = plot_sweep(as_result(rows), metric=METRIC, units={"i_r": "1", "E_bat_kWh": "kWh"},
                     title="ElectricCar (2016 Nissan Leaf) on WLTC class 3b: electricity [kWh/100 km]")
    return C.save(fig, "ev_sweep_wltc.png")


def page(rows: list[dict], figure) -> str:
    feasible = sorted((r for r in rows if r["feasible"]), key=lambda r: r[METRIC])
    best = feasible[0]
    by_reason = {}
    for r in rows:
        if not r["feasible"]:
            by_reason.setdefault(r["reached"], []).append(f"{r['i_r']:g}/{r['E_bat_kWh']:g}")
    table = C.table(["ratio", "battery [kWh]", "electricity [kWh/100 km]", "final SOC", "limits reached"],
                    [[f"{r['i_r']:g}", f"{r['E_bat_kWh']:g}", f"{r[METRIC]:.3f}", f"{r['soc_end']:.4f}", r["reached"]]
                     for r in sorted(rows, key=lambda r: (not r["feasible"], r[METRIC]))])
    reasons = "\n".join(f"- {why}: {', '.join(sets)} (ratio/kWh)" for why, sets in sorted(by_reason.items()))
    ref = next(r for r in rows if r["i_r"] == 8.19 and r["E_bat_kWh"] == 30.0)
    return f"""# The electric car's design space over WLTC: reduction ratio and battery size

{C.provenance()}

`python docs/experiments/ev_sweep.py`: `models/ElectricCar.mdl` (FASTSim's 2016 Nissan Leaf,
`docs/electric_car.md`) over WLTC class 3b, inverse runs (driver `{DRIVER}`, {DT:g}-s grid), for
every reduction ratio in {', '.join(f'{x:g}' for x in RATIOS)} and battery energy in
{', '.join(f'{x:g}' for x in BATTERY_KWH)} kWh ({len(rows)} sets). The battery's size sets its
capacity, its resistance (cells of the same kind in parallel: R ~ 1/E), its current limit (the
file's 86 kW per 30 kWh) and the car's mass (+- 10 kg per kWh from the file's 30 kWh: the pack's
specific energy is an assumption, 0.1 kWh/kg; FASTSim's file has no battery mass). A set is
feasible when the run reaches no limit of the machine (torque 254 N·m, power 80 kW, top speed
10,390 rpm), of the battery (current, SOC 0.05-0.95), and the torque request stays within its
declared maximum.

**Best feasible design: ratio {best['i_r']:g}, battery {best['E_bat_kWh']:g} kWh,
{best[METRIC]:.3f} kWh/100 km** (the Leaf as built, 8.19 and 30 kWh: {ref[METRIC]:.3f} kWh/100 km).
{len(feasible)} of {len(rows)} sets are feasible.

![electricity over the design space]({C.rel(figure)})

Why the infeasible sets are infeasible (the limits their runs reach):

{reasons}

The ratio hardly changes the energy here (at most {100 * ratio_spread(rows):.2f} % over the feasible
ratios of one battery size: the loss map's spline error at other nodes): FASTSim's machine
efficiency depends on the power only (a fraction of the peak power), not on the speed and the torque
separately, so every ratio puts the machine at the same efficiency; the ratio decides the
feasibility, through the peak torque at a low ratio and the top speed at a high one.

The battery's size acts through the mass (the road load and the inertia: more energy) and the
resistance (a larger pack loses less): the lightest pack that meets every limit is the best.

{table}
"""


def main():
    inv = C.load("ElectricCar", "inverse")
    rows = sweep(inv)
    figure = plot(rows)
    C.write_page("ev_sweep", page(rows, figure))
    return rows


if __name__ == "__main__":
    main()
