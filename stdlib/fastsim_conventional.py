"""A conventional car of FASTSim (NREL) as the parameters and the fuel map of ``models/ConventionalCar.mdl``.

FASTSim 3 describes a conventional car (its ``pt_type`` Conv) by power flows: the chassis (mass,
drag, rolling resistance, wheels), a transmission with a constant efficiency and a fuel converter
whose efficiency is a table over the fraction of its peak power, interpolated linearly. The
fuel converter delivers the transmission's input and the auxiliaries' power; the friction brake
takes what the road load does not. ``conv_parameters`` reads those values from FASTSim's own
vehicle file (YAML) into ConventionalCar's parameters; ``write_tables`` writes the engine's fuel
power over its brake power, as FASTSim applies its table at the nodes, as the CSV table the model
reads. What FASTSim's Conv has and ConventionalCar has not is refused: an idle fuel power, a
deceleration fuel cut-off, an alternator efficiency other than 1.

    python -m mdlsim.stdlib.fastsim_conventional [VEHICLE.yaml] [--tables DIR]

prints the parameters (and, with ``--tables``, writes the table into DIR).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from . import fastsim_vehicle as fv

#: FASTSim 3.1.0's 2012 Ford Fusion (models/fastsim/SOURCES.md)
FUSION_FILE = fv.ROOT / "models" / "fastsim" / "2012_Ford_Fusion.yaml"
#: FASTSim's file name of the Fusion among its resources
FUSION_RESOURCE = "2012_Ford_Fusion.yaml"
ENGINE_TABLE = "ConventionalCar_engine.csv"
#: nodes of the fuel map over the brake power: a uniform grid over [0, P_max] ...
ENGINE_POWER_NODES = 131
#: ... and a finer one over [0, LOW_POWER_SHARE x P_max], where the car idles (its auxiliaries'
#: power) and creeps: the efficiency rises steeply there, and the fuel at idle is a large share of
#: a city cycle's
LOW_POWER_SHARE = 0.2
LOW_POWER_NODES = 201


def _conv(veh: dict) -> dict:
    try:
        return veh["pt_type"]["Conv"]
    except (KeyError, TypeError):
        raise ValueError(f"{veh.get('name', 'the vehicle')} is not a conventional car "
                         "(FASTSim's pt_type Conv)") from None


def engine_efficiency(veh: dict) -> tuple[np.ndarray, np.ndarray]:
    """The engine's efficiency table (fraction of peak brake power, efficiency)."""
    data = _conv(veh)["fc"]["eff_interp_from_pwr_out"]["data"]
    return np.asarray(data["grid"][0], dtype=float), np.asarray(data["values"], dtype=float)


def fuel_power(veh: dict, p) -> np.ndarray:
    """The engine's fuel power (W) at the brake powers ``p`` (W), as FASTSim applies its table:
    P / eta(P / P_max), the efficiency interpolated linearly between the nodes; 0 at P = 0."""
    frac, eff = engine_efficiency(veh)
    p = np.asarray(p, dtype=float)
    return p / np.interp(p / float(_conv(veh)["fc"]["pwr_out_max_watts"]), frac, eff)


def _check(veh: dict, conv: dict) -> None:
    """What ConventionalCar does not model is refused, naming FASTSim's field."""
    if float(conv["fc"].get("pwr_idle_fuel_watts", 0.0)) != 0.0:
        raise ValueError("fc.pwr_idle_fuel_watts is not 0: an idle fuel power is not supported")
    if (conv.get("dfco_cntrl") or {}).get("dfco_enabled", False):
        raise ValueError("dfco_cntrl.dfco_enabled: a deceleration fuel cut-off is not supported")
    if float(conv.get("alt_eff", 1.0)) != 1.0:
        raise ValueError("alt_eff is not 1: an alternator efficiency is not supported")
    if conv["fc"]["eff_interp_from_pwr_out"].get("strategy", "Linear") != "Linear":
        raise ValueError("fc.eff_interp_from_pwr_out: only a linearly interpolated table is supported")


def conv_parameters(veh: dict) -> dict:
    """ConventionalCar's parameters from FASTSim's vehicle ``veh`` (see the module docstring)."""
    conv, chassis = _conv(veh), veh["chassis"]
    _check(veh, conv)
    return {
        "m": float(veh["mass_kilograms"]), "r": float(chassis["wheel_radius_meters"]),
        "c_d": float(chassis["drag_coef"]), "A": float(chassis["frontal_area_square_meters"]),
        "c_r": float(chassis["wheel_rr_coef"]), "rho": fv.FASTSIM_AIR_DENSITY, "g": fv.FASTSIM_GRAVITY,
        "J_w": float(chassis["num_wheels"]) * float(chassis["wheel_inertia_kilogram_square_meters"]),
        "eta_t": fv._constant(conv["transmission"]["eff_interp"], "transmission efficiency"),
        "P_fc_max": float(conv["fc"]["pwr_out_max_watts"]),
        "q_hv": float(conv["fs"]["specific_energy_joules_per_kilogram"]),
        "P_aux": float(veh["pwr_aux_base_watts"]),
    }


def engine_nodes(veh: dict) -> np.ndarray:
    """The fuel map's power nodes: the two grids (see the constants) with FASTSim's table nodes."""
    p_max = float(_conv(veh)["fc"]["pwr_out_max_watts"])
    frac, _ = engine_efficiency(veh)
    return np.unique(np.round(np.concatenate([np.linspace(0.0, p_max, ENGINE_POWER_NODES),
                                              np.linspace(0.0, LOW_POWER_SHARE * p_max, LOW_POWER_NODES),
                                              frac * p_max]), 6))


def write_tables(veh: dict, folder: str | Path) -> list[Path]:
    """Write the engine's fuel map into ``folder``."""
    p = engine_nodes(veh)
    path = Path(folder) / ENGINE_TABLE
    with open(path, "w", encoding="utf-8") as f:
        f.write(f"# {veh.get('name', '')}: from FASTSim's vehicle file by mdlsim.stdlib.fastsim_conventional"
                "; engine fuel power [W] over brake power [W]\n")
        f.write("P,P_fuel\n")
        for pk, fk in zip(p, fuel_power(veh, p)):
            f.write(f"{pk:.10g},{fk:.10g}\n")
    return [path]


def main(argv=None) -> int:
    reader = fv.Reader("mdlsim.stdlib.fastsim_conventional", FUSION_FILE, conv_parameters, write_tables)
    return fv.reader_main(reader, __doc__.split("\n")[0], argv)


if __name__ == "__main__":
    raise SystemExit(main())
