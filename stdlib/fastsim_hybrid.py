"""A hybrid vehicle of FASTSim (NREL) as the parameters and tables of ``models/HybridCar.mdl``.

FASTSim 3 describes a hybrid (its ``pt_type`` HEV) by power flows: the chassis, a fuel converter
whose efficiency is a table over the fraction of its peak power, one electric machine with an
efficiency table over the fraction of its peak power, a battery with a constant efficiency, a
transmission with a constant efficiency, and the rule-based controller RGWDB (its SOC buffers).
``hev_parameters`` reads those values from FASTSim's own vehicle file (YAML) into HybridCar's
parameters; ``write_tables`` writes the engine's fuel map over its power, the machine's loss map
over speed and torque and the battery's open-circuit voltage as the CSV tables the model reads.
The values of the model that are not in FASTSim's file (speeds, torques, voltages) are the
module's named constants below.

    python -m mdlsim.stdlib.fastsim_hybrid [VEHICLE.yaml] [--tables DIR]

prints the parameters (and, with ``--tables``, writes the tables into DIR).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from . import fastsim_vehicle as fv

#: FASTSim 3.1.0's 2016 Toyota Prius Two (models/fastsim/SOURCES.md)
PRIUS_FILE = fv.ROOT / "models" / "fastsim" / "2016_TOYOTA_Prius_Two.yaml"
#: FASTSim's file name of the Prius among its resources
PRIUS_RESOURCE = "2016_TOYOTA_Prius_Two.yaml"
ENGINE_TABLE = "HybridCar_engine.csv"
MACHINE_TABLE = "HybridCar_machine.csv"
OCV_TABLE = "HybridCar_ocv.csv"

# ---- not in FASTSim's file (it models power flows, not speeds, torques and voltages)
#: the 2016 Prius' traction machine (MG2): peak torque, N·m (Toyota's specification: 53 kW, 163 N·m)
PRIUS_PEAK_TORQUE = 163.0
#: its top speed, rad/s (17,000 rpm)
PRIUS_TOP_SPEED = 17000.0 * 2.0 * np.pi / 60.0
#: an assumption: the overall ratio between the machine and the wheels (the machine's top speed at
#: 203 km/h with FASTSim's wheel radius); the energies do not depend on it (FASTSim's maps are
#: over power), only where the machine's torque and speed limits lie
PRIUS_REDUCTION_RATIO = 10.0
#: an assumption: the machine's speed below which part of the engine's power goes through the
#: generator (3 m/s with the ratio and FASTSim's wheel radius: 94.5 rad/s, rounded)
SPLIT_SPEED = 100.0
#: the pack's nominal voltage, V (168 NiMH cells of 1.2 V); the energies do not depend on it
PRIUS_NOMINAL_VOLTAGE = 201.6
# An assumption, not FASTSim's: the pack's resistance loses what FASTSim's constant efficiency
# loses at the engine's most efficient power P_opt (what the engine charges with):
# R = V² (1 - eta) / P_opt. A hybrid's pack works at 10-30 C: a resistance derived from the
# one-hour power, as the electric car's, would lose 40 % at 20 kW.
#: the machine's speed range of the loss map, rad/s (beyond the top speed)
MAP_SPEED_MAX = 1800.0
MAP_SPEED_NODES = 91
MAP_TORQUE_NODES = 81
#: nodes of the engine's fuel map over its power (and FASTSim's table nodes)
ENGINE_POWER_NODES = 143


def _hev(veh: dict) -> dict:
    try:
        return veh["pt_type"]["HEV"]
    except (KeyError, TypeError):
        raise ValueError(f"{veh.get('name', 'the vehicle')} is not a hybrid (FASTSim's pt_type HEV)") from None


def engine_efficiency(veh: dict) -> tuple[np.ndarray, np.ndarray]:
    """The engine's efficiency table (fraction of peak brake power, efficiency)."""
    data = _hev(veh)["fc"]["eff_interp_from_pwr_out"]["data"]
    return np.asarray(data["grid"][0], dtype=float), np.asarray(data["values"], dtype=float)


def peak_efficiency_power(veh: dict) -> float:
    """The engine's most efficient brake power (W): the first node of the table's highest
    efficiency, as FASTSim's ``pwr_for_peak_eff``."""
    frac, eff = engine_efficiency(veh)
    return float(frac[int(np.argmax(eff))] * float(_hev(veh)["fc"]["pwr_out_max_watts"]))


def fuel_power(veh: dict, p: np.ndarray) -> np.ndarray:
    """The engine's fuel power (W) at the brake powers ``p`` (W), as FASTSim applies its table:
    P / eta(P / P_max), the efficiency interpolated linearly between the nodes; 0 at P = 0."""
    frac, eff = engine_efficiency(veh)
    p = np.asarray(p, dtype=float)
    eta = np.interp(p / float(_hev(veh)["fc"]["pwr_out_max_watts"]), frac, eff)
    return p / eta


def _check_fc(hev: dict) -> None:
    if float(hev["fc"].get("pwr_idle_fuel_watts", 0.0)) != 0.0:
        raise ValueError("the engine's idle fuel power is not 0: not supported (the fuel map starts at 0)")


def hev_parameters(veh: dict) -> dict:
    """HybridCar's parameters from FASTSim's vehicle ``veh`` (see the module docstring)."""
    hev, chassis = _hev(veh), veh["chassis"]
    _check_fc(hev)
    res, rgwdb = hev["res"], hev["pt_cntrl"]["RGWDB"]
    capacity_j = float(res["energy_capacity_joules"])
    eta_res = fv._constant(res["eff_interp"], "battery efficiency")
    p_opt = peak_efficiency_power(veh)
    return {
        "m": float(veh["mass_kilograms"]), "r": float(chassis["wheel_radius_meters"]),
        "c_d": float(chassis["drag_coef"]), "A": float(chassis["frontal_area_square_meters"]),
        "c_r": float(chassis["wheel_rr_coef"]), "rho": fv.FASTSIM_AIR_DENSITY, "g": fv.FASTSIM_GRAVITY,
        "J_w": float(chassis["num_wheels"]) * float(chassis["wheel_inertia_kilogram_square_meters"]),
        "i_r": PRIUS_REDUCTION_RATIO,
        "eta_r": fv._constant(hev["transmission"]["eff_interp"], "transmission efficiency"),
        "tau_max": PRIUS_PEAK_TORQUE, "P_max": float(hev["em"]["pwr_out_max_watts"]), "w_max": PRIUS_TOP_SPEED,
        "P_fc_max": float(hev["fc"]["pwr_out_max_watts"]), "P_opt": p_opt, "w_split": SPLIT_SPEED,
        # the generator path: FASTSim's one machine, at the efficiency it applies generating
        "eta_gen": float(hev["em"]["eff_interp_achieved"]["data"]["values"][0]),
        "E_bat": capacity_j, "V_nom": PRIUS_NOMINAL_VOLTAGE,
        # the resistance whose loss at P_opt is FASTSim's constant efficiency's
        "R_b": PRIUS_NOMINAL_VOLTAGE**2 * (1.0 - eta_res) / p_opt,
        "I_max": float(res["pwr_out_max_watts"]) / PRIUS_NOMINAL_VOLTAGE,
        "SOC_min": float(res["min_soc"]), "SOC_max": float(res["max_soc"]),
        "v_buf": float(rgwdb["speed_soc_fc_on_buffer_meters_per_second"]),
        "c_buf": float(rgwdb["speed_soc_fc_on_buffer_coeff"]),
        "v_d": float(rgwdb["speed_soc_disch_buffer_meters_per_second"]),
        "c_dis": float(rgwdb["speed_soc_disch_buffer_coeff"]),
        "P_aux": float(veh["pwr_aux_base_watts"]),
    }


def engine_nodes(veh: dict) -> np.ndarray:
    """The fuel map's power nodes: a uniform grid over [0, P_max] with FASTSim's table nodes."""
    p_max = float(_hev(veh)["fc"]["pwr_out_max_watts"])
    frac, _ = engine_efficiency(veh)
    return np.unique(np.round(np.concatenate([np.linspace(0.0, p_max, ENGINE_POWER_NODES - frac.size),
                                              frac * p_max]), 6))


def write_tables(veh: dict, folder: str | Path) -> list[Path]:
    """Write the engine's fuel map, the machine's loss map and the battery's open-circuit voltage
    into ``folder``."""
    folder = Path(folder)
    params = hev_parameters(veh)
    head = f"# {veh.get('name', '')}: from FASTSim's vehicle file by mdlsim.stdlib.fastsim_hybrid"
    p = engine_nodes(veh)
    engine = folder / ENGINE_TABLE
    with open(engine, "w", encoding="utf-8") as f:
        f.write(head + "; engine fuel power [W] over brake power [W]\n")
        f.write("P,P_fuel\n")
        for pk, fk in zip(p, fuel_power(veh, p)):
            f.write(f"{pk:.10g},{fk:.10g}\n")
    w = np.linspace(0.0, MAP_SPEED_MAX, MAP_SPEED_NODES)
    tau = np.linspace(-params["tau_max"], params["tau_max"], MAP_TORQUE_NODES)
    losses = fv.em_losses(_hev(veh)["em"], w[:, None], tau[None, :]) + 0.0     # no negative zeros
    machine = fv.write_loss_map(folder / MACHINE_TABLE, head, w, tau, losses)
    return [engine, machine, fv.write_flat_ocv(folder / OCV_TABLE, head, PRIUS_NOMINAL_VOLTAGE)]


def main(argv=None) -> int:
    reader = fv.Reader("mdlsim.stdlib.fastsim_hybrid", PRIUS_FILE, hev_parameters, write_tables)
    return fv.reader_main(reader, __doc__.split("\n")[0], argv)


if __name__ == "__main__":
    raise SystemExit(main())
