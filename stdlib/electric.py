"""What a run of an electric vehicle adds to its summary: the electricity per distance, the state of
charge and the energy balance.

A model takes part by its variables' names (as a fuel flow ``W_f`` makes a run report fuel):
``SOC`` (the battery's state of charge), ``P_chem`` (W, the power taken from the battery's chemical
store) and ``P_bat`` (W, at its terminals); with ``P_traction``, ``P_losses`` and
``P_auxiliaries`` (W) the summary also shows the energy balance, the battery's energy against
what it went to, and how closely the two agree (models/ElectricCar.mdl); a hybrid's ``P_fuel``
(W, the engine's fuel power) is the balance's second source (models/HybridCar.mdl). Limits: a variable whose
name ends in ``margin`` or ``margin_<x>`` (the library's machine and battery: the torque or the
current left before the limit) is reported where it is negative, and the SOC where it leaves the
parameters ``SOC_min``/``SOC_max``."""
from __future__ import annotations

import numpy as np

from .runtime.feasibility import is_margin

#: the variables that make a run an electric one
ELECTRIC = ("SOC", "P_chem", "P_bat")
#: where the battery's energy goes
BALANCE = ("P_traction", "P_losses", "P_auxiliaries")
#: a hybrid's second source of energy: the engine's fuel power
FUEL = "P_fuel"
#: what a balance's residual is relative to
SOURCES_WORD = {False: "battery's", True: "sources'"}
J_PER_KWH = 3.6e6
J_PER_WH = 3.6e3


def is_electric(module) -> bool:
    """Whether the model has a battery's variables (:data:`ELECTRIC`, each with a unit)."""
    units = getattr(module, "UNITS", {})
    return all(n in units for n in ELECTRIC)


def energy(result, name: str) -> float:
    """∫ name dt over the run (J), by the trapezoidal rule on its grid."""
    return float(np.trapezoid(np.asarray(result[name], dtype=float), np.asarray(result.t, dtype=float)))


def balance(result, fuel: bool = False) -> dict:
    """The battery's chemical energy (and with ``fuel`` the engine's fuel energy, ``P_fuel``) and
    what they went to (J), and the residual relative to the sources' energy (the battery's
    counted by its size: a hybrid's may be near 0 or negative over a run)."""
    sources = ("P_chem", FUEL) if fuel else ("P_chem",)
    out = {n: energy(result, n) for n in (*sources, *BALANCE)}
    supplied = sum(out[n] for n in sources)
    scale = sum(abs(out[n]) for n in sources)
    out["residual"] = (supplied - sum(out[n] for n in BALANCE)) / scale if scale else float("nan")
    return out


def is_hybrid(module) -> bool:
    """An electric model with an engine's fuel power ``P_fuel``."""
    return is_electric(module) and FUEL in getattr(module, "UNITS", {})


def summary_rows(module, result, distance_m: float) -> dict:
    """The summary's rows of an electric run: electricity per distance, SOC, the energy balance."""
    rows = {}
    soc = np.asarray(result["SOC"], dtype=float)
    chem, terminal = energy(result, "P_chem"), energy(result, "P_bat")
    if distance_m > 0:
        per = 1e5 / distance_m / J_PER_KWH
        rows["electricity"] = f"{chem * per:.3f} kWh/100 km from the battery ({terminal * per:.3f} at its terminals)"
    rows["SOC"] = f"{soc[0]:.4f} -> {soc[-1]:.4f} (lowest {soc.min():.4f})"
    if all(n in getattr(module, "UNITS", {}) for n in BALANCE):
        hybrid = is_hybrid(module)
        b = balance(result, fuel=hybrid)
        fuel = f" + fuel {b[FUEL] / J_PER_WH:.1f}" if hybrid else ""
        rows["energy balance"] = (f"battery {b['P_chem'] / J_PER_WH:.1f}{fuel} Wh = traction "
                                  f"{b['P_traction'] / J_PER_WH:.1f} + losses {b['P_losses'] / J_PER_WH:.1f} + "
                                  f"auxiliaries {b['P_auxiliaries'] / J_PER_WH:.1f} Wh (residual {b['residual']:.1e} "
                                  f"of the {SOURCES_WORD[hybrid]} energy)")
    rows["limits"] = limits(module, result)
    return rows


def limits(module, result) -> str:
    """Where the run goes beyond a limit, in words: each margin below 0 (its lowest value and the
    time beyond it; an inverse run counts those points infeasible), the SOC outside [SOC_min, SOC_max]."""
    t = np.asarray(result.t, dtype=float)
    dt = np.gradient(t) if t.size > 1 else np.zeros_like(t)
    found = []
    for name in sorted(n for n in getattr(module, "UNITS", {}) if is_margin(n)):
        m = np.asarray(result[name], dtype=float)
        if np.any(m < 0):
            found.append(f"{name} below 0 for {float(np.sum(dt[m < 0])):.1f} s (lowest {m.min():.4g} "
                         f"{module.UNITS.get(name, '')})")
    p = getattr(module, "PARAMETERS", {})
    if "SOC_min" in p and "SOC_max" in p:
        soc = np.asarray(result["SOC"], dtype=float)
        out = (soc < p["SOC_min"]) | (soc > p["SOC_max"] + 1e-12)
        if np.any(out):
            found.append(f"SOC outside [{p['SOC_min']:g}, {p['SOC_max']:g}] for {float(np.sum(dt[out])):.1f} s")
    return "; ".join(found) if found else "none reached (machine torque and power, battery current and SOC)"
