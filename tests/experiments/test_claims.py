"""The thesis' claims that the experiments of docs/experiments/ reproduce, as fast checks (< 60 s).

- Table 5.1: the inverse runs (implicit driver a = 1 and a = 2) keep their order in fuel
  consumption when the wheel radius changes from 0.3 to 0.45 m.
- The basic powertrain's NEDC fuel consumption (inverse, a = 2, r = 0.3 m) lies in a plausible band:
  7-10 l/100 km with fuel = ∫ max(W_f, 0.15 g/s) dt and density 0.745 kg/l. The thesis has 8.595; our
  model, with its launch clutch and the regulation's gear schedule, gives about 8.4 (docs/table_5_1.md),
  the design notes' quick estimate 8.3. The band is that of a plausible result for a 1700 kg car with a
  2.3 l SI engine, wide enough for the modelling choices of docs/table_5_1.md (the sign of y_i, the
  idle treatment, the gear schedule: each moves the number by a few percent), narrow enough to catch
  a wrong unit or a broken fuel-flow output.
- Section 7.4: with the same implicit driver, changing the flexible powertrain from 1700 kg / 2.3 l to
  1100 kg / 1.6 l leaves the inverse run's tracking deviation v − v_cycle unchanged (to 1e-12 m/s).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mdlsim.compiler.pipeline import load
from mdlsim.stdlib.metrics import FUEL_DENSITY, IDLE_FLOW
from mdlsim.stdlib.simulation import run_cycle

MODELS = Path(__file__).resolve().parents[2] / "models"
RADII = (0.3, 0.45)
FUEL_BAND = (7.0, 10.0)     # l/100 km, inverse a = 2, r = 0.3 m


@pytest.fixture(scope="module")
def basic_inverse():
    return load(MODELS / "BasicPowertrain.mdl", "inverse")


@pytest.fixture(scope="module")
def basic_fuel(basic_inverse):
    out = {}
    for a in (1, 2):
        for r in RADII:
            run = run_cycle(basic_inverse, "NEDC", driver=f"smooth:a={a}", p={"r": r})
            out[(a, r)] = run.summary
    return out


def test_metric_defaults_are_the_documented_ones():
    assert IDLE_FLOW == pytest.approx(0.15e-3) and FUEL_DENSITY == pytest.approx(0.745)


def test_table_5_1_inverse_order_is_preserved_when_r_changes(basic_fuel):
    signs = [np.sign(basic_fuel[(2, r)].fuel_l_per_100km - basic_fuel[(1, r)].fuel_l_per_100km) for r in RADII]
    assert signs[0] != 0 and signs[0] == signs[1], (
        "order a=2 vs a=1: " + ", ".join(f"r={r}: {basic_fuel[(2, r)].fuel_l_per_100km:.4f} vs "
                                        f"{basic_fuel[(1, r)].fuel_l_per_100km:.4f}" for r in RADII))


def test_table_5_1_inverse_tracking_does_not_depend_on_r(basic_fuel):
    for a in (1, 2):
        assert basic_fuel[(a, 0.3)].tracking_rms == pytest.approx(basic_fuel[(a, 0.45)].tracking_rms, abs=1e-12)
        assert basic_fuel[(a, 0.3)].distance_m == pytest.approx(basic_fuel[(a, 0.45)].distance_m, abs=1e-9)


def test_basic_powertrain_nedc_fuel_in_plausible_band(basic_fuel):
    fuel = basic_fuel[(2, 0.3)].fuel_l_per_100km
    assert FUEL_BAND[0] <= fuel <= FUEL_BAND[1], f"{fuel:.3f} l/100 km outside {FUEL_BAND}"
    # a larger wheel at the same gears runs the engine slower: less fuel (thesis: 8.595 -> 7.265)
    assert basic_fuel[(2, 0.45)].fuel_l_per_100km < fuel


def test_section_7_4_inverse_deviation_identical_for_both_vehicles():
    inv = load(MODELS / "FlexPowertrain.mdl", "inverse")
    devs = []
    for p in ({"m": 1700.0, "V_d": 2.3e-3}, {"m": 1100.0, "V_d": 1.6e-3}):
        run = run_cycle(inv, "NEDC", driver="smooth:a=5", p=p)
        devs.append(run.result["v"] - run.cycle.speed(run.result.t))
        assert np.all(np.isfinite(devs[-1]))
    assert np.max(np.abs(devs[0] - devs[1])) <= 1e-12
