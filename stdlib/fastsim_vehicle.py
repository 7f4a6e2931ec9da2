"""A battery-electric vehicle of FASTSim (NREL) as the parameters and tables of ``models/ElectricCar.mdl``.

FASTSim 3 describes a vehicle by power flows: a chassis (mass, drag, rolling resistance, wheels), a
transmission with a constant efficiency, an electric machine whose efficiency is a table over the
fraction of its peak output power, and a battery with a constant efficiency. ``bev_parameters``
reads those values from FASTSim's own vehicle file (YAML) into ElectricCar's parameters;
``write_tables`` writes the machine's loss map over speed and torque and the battery's
open-circuit voltage as the CSV tables the model reads. Three values of the model are not in
FASTSim's file, which has no speeds and no voltages; they are the module's named constants below.

    python -m mdlsim.stdlib.fastsim_vehicle [VEHICLE.yaml] [--tables DIR]

prints the parameters (and, with ``--tables``, writes the tables into DIR).
"""
from __future__ import annotations

import argparse
import csv
from pathlib import Path
from typing import Callable, NamedTuple

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
#: FASTSim 3.1.0's 2016 Nissan Leaf (models/fastsim/SOURCES.md)
LEAF_FILE = ROOT / "models" / "fastsim" / "2016_Nissan_Leaf_30_kWh_thrml.yaml"
MACHINE_TABLE = "ElectricCar_machine.csv"
OCV_TABLE = "ElectricCar_ocv.csv"

# ---- not in FASTSim's file (it models power flows, not speeds, torques and voltages)
#: the 2016 Leaf's reduction ratio (Nissan's specification)
LEAF_REDUCTION_RATIO = 8.19
#: the 2016 Leaf's peak motor torque, N·m (Nissan's specification: 80 kW, 254 N·m)
LEAF_PEAK_TORQUE = 254.0
#: the pack's nominal voltage, V (96 cells in series); the energy figures do not depend on it:
#: the resistance is derived from FASTSim's efficiency, R ∝ V²
LEAF_NOMINAL_VOLTAGE = 360.0
#: the 2016 Leaf's top motor speed, rad/s (Nissan's specification: 10,390 rpm)
LEAF_TOP_SPEED = 10390.0 * 2.0 * np.pi / 60.0
#: an assumption, not FASTSim's (its file gives no battery mass): the pack's specific energy,
#: 0.1 kWh/kg, for the mass of other battery sizes than the file's (the sweep of docs/ev_sweep.md)
PACK_SPECIFIC_ENERGY = 0.1 * 3.6e6
#: FASTSim 3.1's air density, kg/m³: ``fastsim.Air.get_density()`` at its default ambient (22 °C at
#: 180 m, NASA's standard atmosphere), what its drag power is computed with (its history reports
#: 1.2 kg/m³, the drag power is 0.97737 of that density's)
FASTSIM_AIR_DENSITY = 1.1728476932776806
#: FASTSim's gravitational acceleration, m/s²
FASTSIM_GRAVITY = 9.81
#: the machine's speed range of the loss map, rad/s (beyond the Leaf's top speed)
MAP_SPEED_MAX = 1100.0
#: nodes of the loss map on each axis (the loss has a kink where the power is 0, and FASTSim's
#: efficiency table kinks along hyperbolas w tau = const: the spline's error shrinks with the step)
MAP_SPEED_NODES = 89
MAP_TORQUE_NODES = 81


def read_vehicle(path: str | Path = LEAF_FILE) -> dict:
    """FASTSim's vehicle file as a dict (YAML)."""
    try:
        import yaml
    except ImportError:
        raise ImportError("reading FASTSim's vehicle files needs PyYAML: pip install 'mdlsim[vehicles]'") from None
    with open(path, encoding="utf-8") as f:
        return yaml.safe_load(f)


def _bev(veh: dict) -> dict:
    try:
        return veh["pt_type"]["BEV"]
    except (KeyError, TypeError):
        raise ValueError(f"{veh.get('name', 'the vehicle')} is not a battery-electric vehicle "
                         "(FASTSim's pt_type BEV)") from None


def _constant(value, what: str) -> float:
    """A FASTSim efficiency given as a number or ``{Constant: number}``; anything else is refused."""
    if isinstance(value, dict) and set(value) == {"Constant"}:
        value = value["Constant"]
    if not isinstance(value, (int, float)):
        raise ValueError(f"{what}: only a constant efficiency is supported, not {value!r}")
    return float(value)


def machine_efficiency(veh: dict) -> tuple[np.ndarray, np.ndarray]:
    """The machine's efficiency table (fraction of peak output power, efficiency)."""
    interp = _bev(veh)["em"]["eff_interp_achieved"]
    grid, values = interp["data"]["grid"][0], interp["data"]["values"]
    return np.asarray(grid, dtype=float), np.asarray(values, dtype=float)


def bev_parameters(veh: dict) -> dict:
    """ElectricCar's parameters from FASTSim's vehicle ``veh`` (see the module docstring)."""
    bev, chassis = _bev(veh), veh["chassis"]
    res = bev["res"]
    capacity_j = float(res["energy_capacity_joules"])
    return {
        "m_ref": float(veh["mass_kilograms"]), "r": float(chassis["wheel_radius_meters"]),
        "c_d": float(chassis["drag_coef"]), "A": float(chassis["frontal_area_square_meters"]),
        "c_r": float(chassis["wheel_rr_coef"]), "rho": FASTSIM_AIR_DENSITY, "g": FASTSIM_GRAVITY,
        "J_w": float(chassis["num_wheels"]) * float(chassis["wheel_inertia_kilogram_square_meters"]),
        "i_r": LEAF_REDUCTION_RATIO,
        "eta_r": _constant(bev["transmission"]["eff_interp"], "transmission efficiency"),
        "tau_max": LEAF_PEAK_TORQUE, "P_max": float(bev["em"]["pwr_out_max_watts"]), "w_max": LEAF_TOP_SPEED,
        # the model derives the capacity E/V_nom, the resistance V_nom² (1 - eta_1C) / (E / 1 h)
        # (its loss at the one-hour discharge power is FASTSim's constant efficiency's) and the
        # current limit c_max E / V_nom
        "E_bat": capacity_j, "E_ref": capacity_j, "V_nom": LEAF_NOMINAL_VOLTAGE,
        "eta_1C": _constant(res["eff_interp"], "battery efficiency"),
        "c_max": float(res["pwr_out_max_watts"]) / capacity_j, "e_spec": PACK_SPECIFIC_ENERGY,
        "SOC_min": float(res["min_soc"]), "SOC_max": float(res["max_soc"]),
        "P_aux": float(veh["pwr_aux_base_watts"]),
    }


def machine_losses(veh: dict, w: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """The machine's loss power (W) at speeds ``w`` and torques ``tau`` (broadcast), as FASTSim 3.1
    applies its efficiency table: motoring, the efficiency over the fraction of peak power
    (interpolated linearly between the table's nodes, where FASTSim holds the lower node's value),
    P (1/eta - 1); generating, FASTSim takes the table's first value at every power (its history's
    efficiency is that value on every regenerative step), -P (1 - eta_0)."""
    return em_losses(_bev(veh)["em"], w, tau)


def em_losses(em: dict, w: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """:func:`machine_losses` of FASTSim's electric machine ``em`` (its part of a vehicle file)."""
    interp = em["eff_interp_achieved"]["data"]
    frac, eff = np.asarray(interp["grid"][0], dtype=float), np.asarray(interp["values"], dtype=float)
    p_mech = np.asarray(w, dtype=float) * np.asarray(tau, dtype=float)
    eta = np.interp(np.abs(p_mech) / float(em["pwr_out_max_watts"]), frac, eff)
    return np.where(p_mech >= 0, p_mech * (1.0 / eta - 1.0), -p_mech * (1.0 - eff[0]))


def map_nodes(params: dict) -> tuple[np.ndarray, np.ndarray]:
    """The loss map's speed and torque nodes: 0 to MAP_SPEED_MAX, -tau_max to tau_max."""
    return (np.linspace(0.0, MAP_SPEED_MAX, MAP_SPEED_NODES),
            np.linspace(-params["tau_max"], params["tau_max"], MAP_TORQUE_NODES))


def write_tables(veh: dict, folder: str | Path) -> list[Path]:
    """Write the machine's loss map and the battery's open-circuit voltage into ``folder``."""
    folder = Path(folder)
    params = bev_parameters(veh)
    w, tau = map_nodes(params)
    losses = machine_losses(veh, w[:, None], tau[None, :]) + 0.0      # no negative zeros in the file
    head = f"# {veh.get('name', '')}: from FASTSim's vehicle file by mdlsim.stdlib.fastsim_vehicle"
    machine = write_loss_map(folder / MACHINE_TABLE, head, w, tau, losses)
    return [machine, write_flat_ocv(folder / OCV_TABLE, head, LEAF_NOMINAL_VOLTAGE)]


def write_loss_map(path: Path, head: str, w: np.ndarray, tau: np.ndarray, losses: np.ndarray) -> Path:
    """A machine's loss map as the CSV file of a ``table2D`` (speeds in rows, torques in columns)."""
    with open(path, "w", newline="", encoding="utf-8") as f:
        out = csv.writer(f, lineterminator="\n")
        f.write(head + "; machine loss power [W] over speed [rad/s] (rows) and torque [N.m] (columns)\n")
        out.writerow(["w\\tau"] + [f"{x:.10g}" for x in tau])
        for wk, row in zip(w, losses):
            out.writerow([f"{wk:.10g}"] + [f"{x:.10g}" for x in row])
    return path


def write_flat_ocv(path: Path, head: str, voltage: float) -> Path:
    """A flat open-circuit voltage over SOC as the CSV file of a ``table1D``."""
    with open(path, "w", newline="", encoding="utf-8") as f:
        f.write(head + "; open-circuit voltage [V] over SOC: FASTSim's battery has no voltage, "
                       "flat at the nominal voltage\n")
        f.write("SOC,V_oc\n")
        for s in (0.0, 0.25, 0.5, 0.75, 1.0):
            f.write(f"{s:g},{voltage:g}\n")
    return path


class Reader(NamedTuple):
    """What a command line of a vehicle reader prints: its module (``prog``), its default file,
    its model's parameters and its tables of a vehicle."""

    module: str
    default_file: Path
    parameters: Callable[[dict], dict]
    tables: Callable[[dict, str], list]


def reader_main(reader: Reader, description: str, argv=None) -> int:
    """``python -m MODULE [FILE] [--tables DIR]``: the model's parameters from a FASTSim vehicle
    file, and its tables written into DIR."""
    ap = argparse.ArgumentParser(prog=f"python -m {reader.module}", description=description)
    ap.add_argument("vehicle", nargs="?", default=str(reader.default_file), help="FASTSim vehicle file (YAML)")
    ap.add_argument("--tables", metavar="DIR", help="write the model's tables into DIR")
    args = ap.parse_args(argv)
    veh = read_vehicle(args.vehicle)
    for k, v in reader.parameters(veh).items():
        print(f"{k} = {v:.10g}")
    if args.tables:
        for path in reader.tables(veh, args.tables):
            print(f"wrote {path}")
    return 0


def main(argv=None) -> int:
    reader = Reader("mdlsim.stdlib.fastsim_vehicle", LEAF_FILE, bev_parameters, write_tables)
    return reader_main(reader, __doc__.split("\n")[0], argv)


if __name__ == "__main__":
    raise SystemExit(main())


# ---------------------------------------------------------------- FASTSim's own run, for comparisons
#: FASTSim's file name of the Leaf among its resources
LEAF_RESOURCE = "2016 Nissan Leaf 30 kWh thrml.yaml"
#: J per kWh
J_PER_KWH = 3.6e6


def fastsim_cycle(t, v):
    """A FASTSim ``Cycle`` of the speeds ``v`` (m/s) at the times ``t`` (s)."""
    import fastsim

    return fastsim.Cycle.from_dict({"time_seconds": [float(x) for x in t],
                                    "speed_meters_per_second": [float(x) for x in v]})


def fastsim_vehicle(resource: str = LEAF_RESOURCE, linear_map: bool = False):
    """FASTSim's vehicle ``resource``; ``linear_map``: its machine's efficiency table interpolated
    linearly between the nodes (FASTSim holds the lower node's value)."""
    import fastsim

    veh = fastsim.Vehicle.from_resource(resource)
    if not linear_map:
        return veh
    d = veh.to_dict()
    d["pt_type"]["BEV"]["em"]["eff_interp_achieved"]["strategy"] = "Linear"
    return fastsim.Vehicle.from_dict(d)


def fastsim_energies(sim_drive) -> dict:
    """What a FASTSim run of a battery-electric vehicle computed: distance (m), the battery's
    chemical and terminal energy (J), its final SOC, and the energy of each loss (J)."""
    d = sim_drive.to_dict()
    veh = d["veh"]
    bev = veh["pt_type"]["BEV"]
    res = bev["res"]["state"]
    return {"distance_m": float(veh["state"]["dist_meters"]),
            "chemical_j": float(res["energy_out_chemical_joules"]),
            "terminal_j": float(res["energy_out_electrical_joules"]),
            "soc_end": float(res["soc"]),
            "battery_loss_j": float(res["energy_loss_joules"]),
            "machine_loss_j": float(bev["em"]["state"]["energy_loss_joules"]),
            "reduction_loss_j": float(bev["transmission"]["state"]["energy_loss_joules"]),
            "aux_j": float(veh["state"]["energy_aux_joules"]),
            "brake_j": float(veh["state"]["energy_brake_joules"]),
            "trace_met": bool(veh["state"].get("cyc_met_overall", True)),
            # the machine's efficiencies FASTSim applied on its regenerative steps
            "regen_eff": sorted({float(e) for e, p in zip(bev["em"]["history"]["eff"],
                                                          bev["em"]["history"]["pwr_mech_prop_out_watts"]) if p < 0})}


def our_energies(result, distance_m: float) -> dict:
    """The same figures from an inverse run of ElectricCar (trapezoidal integrals on its grid)."""
    t = np.asarray(result.t, dtype=float)

    def energy(name):
        return float(np.trapezoid(np.asarray(result[name], dtype=float), t))
    w = np.asarray(result["wheels.w"], dtype=float)
    return {"distance_m": distance_m, "chemical_j": energy("battery.P_chem"), "terminal_j": energy("P_bat"),
            "soc_end": float(result["SOC"][-1]), "battery_loss_j": energy("battery.P_loss"),
            "machine_loss_j": energy("machine.P_loss"), "reduction_loss_j": energy("reduction.P_loss"),
            "aux_j": energy("aux.P_aux"),
            "brake_j": float(np.trapezoid(np.asarray(result["blend.T_brake"], dtype=float) * w, t)),
            "trace_met": True}


def per_100km(energy_j: float, distance_m: float) -> float:
    """kWh per 100 km."""
    return energy_j / J_PER_KWH / (distance_m / 1e5)
