"""The forward driver derived from the model (``driver="auto"``, the default): a user's road-load
model (a force input, its speed output called ``speed``) and an electric car built from the
library's components (a motor torque through a rotor inertia, a reduction gear, the wheel and the
chassis) each track the NEDC inside its tolerance band, with no gain given. The identified
integrating gains are checked against the analytic ones (1/m; i η / (r (m + J i² / r²))) and
the PI gains against the SIMC rule applied to those."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mdlsim.compiler.pipeline import load
from mdlsim.stdlib.cycles import load_cycle
from mdlsim.stdlib.simulation import run_cycle
from mdlsim.stdlib.tuning import TAU_C_MIN_S, identify, simc_gains

MDL = Path(__file__).resolve().parent / "mdl"
NEDC_KM = 11.013          # the NEDC's distance (its regulation's speed table, integrated)


@pytest.fixture(scope="module", autouse=True)
def _private_cache(tmp_path_factory):
    mp = pytest.MonkeyPatch()
    mp.setenv("MDLSIM_CACHE", str(tmp_path_factory.mktemp("tune-cache")))
    yield
    mp.undo()


def test_simc_rule_for_an_integrator_with_delay():
    kp, ki = simc_gains(2.0, 0.3)                   # tau_c = max(theta, 0.5) = 0.5
    assert kp == pytest.approx(1.0 / (2.0 * 0.8)) and ki == pytest.approx(kp / (4 * 0.8))
    kp, ki = simc_gains(2.0, 0.9)                   # tau_c = theta = 0.9
    assert kp == pytest.approx(1.0 / (2.0 * 1.8)) and ki == pytest.approx(kp / (4 * 1.8))


def _tracks_nedc(run) -> None:
    s = run.summary
    assert s.outside_band < 0.01, s.table()
    assert s.tracking_rms * 3.6 < 1.0 and s.tracking_max * 3.6 < 2.5
    assert s.distance_m / 1e3 == pytest.approx(NEDC_KM, rel=2e-3)
    assert s.follows_cycle() and "warning" not in s.table()
    assert run.driver.startswith("auto (SIMC): pid:kp=")


def test_road_load_model_with_a_force_input_tracks_the_nedc():
    fwd = load(str(MDL / "RoadLoad.mdl"), "forward")
    fits = identify(fwd, load_cycle("NEDC"), "speed", "F")
    # m v' = F - road load: the speed integrates the force with the gain 1/m, no delay
    assert all(f.gain == pytest.approx(1 / 1500.0, rel=0.03) and f.delay < 0.05 for f in fits)
    run = run_cycle(fwd, "NEDC")
    kp = min(f.gain for f in fits)
    assert f"kp={1.0 / (kp * TAU_C_MIN_S):g}" in run.driver
    _tracks_nedc(run)


def test_electric_car_from_library_components_tracks_the_nedc():
    fwd = load(str(MDL / "LibraryEV.mdl"), "forward")
    fits = identify(fwd, load_cycle("NEDC"), "v", "tau_m")
    m, J, i, eta, r = 1600.0, 0.06, 9.0, 0.95, 0.31
    analytic = i * eta / r / (m + J * i**2 / r**2)           # the rotor's inertia reflected to the wheel
    assert all(f.gain == pytest.approx(analytic, rel=0.03) for f in fits)
    run = run_cycle(fwd, "NEDC")
    _tracks_nedc(run)
    tau = run.result["tau_m"]
    assert np.min(tau) >= -250.0 - 1e-9 and np.max(tau) <= 300.0 + 1e-9       # inside the motor's limits
    assert np.min(tau) < -50.0                  # it brakes by regeneration where the cycle decelerates
