"""Fixtures of the sweep tests: a private module cache (shared with dask workers), compiled modules,
the command line."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

from tests.cli_fixtures import cli  # noqa: F401  (the command line, shared)

ROOT = Path(__file__).resolve().parents[2]
BASIC = str(ROOT / "models" / "BasicPowertrainFlat.mdl")
FLEX = str(ROOT / "models" / "FlexPowertrainFlat.mdl")


@pytest.fixture(scope="session", autouse=True)
def _private_cache(tmp_path_factory):
    """Generated modules go to a private cache, never the user's; set in os.environ for the whole
    session so that dask worker processes (spawned later) use the same cache."""
    old = {k: os.environ.get(k) for k in ("MDLSIM_CACHE", "MDLPATH")}
    os.environ["MDLSIM_CACHE"] = str(tmp_path_factory.getbasetemp() / "mdlsim-cache")
    os.environ.pop("MDLPATH", None)
    yield
    for k, v in old.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


def load(path: str, mode: str = "inverse"):
    from mdlsim.compiler.pipeline import load as _load
    return _load(path, mode)


def fresh(path: str, mode: str = "inverse"):
    """The generated module for a reference run, as ``mdlc simulate`` loads it (every simulate call
    starts from the module's start values: a generated module keeps no state between calls)."""
    return load(path, mode)


@pytest.fixture(scope="session")
def basic():
    return load(BASIC)


@pytest.fixture(scope="session")
def flex():
    return load(FLEX)




def summary_metrics(summary) -> dict:
    """run_cycle's Summary in the sweep's metric names and units."""
    return {"fuel_l_per_100km": summary.fuel_l_per_100km, "distance_km": summary.distance_m / 1000.0,
            "tracking_rms_kmh": summary.tracking_rms * 3.6, "tracking_max_kmh": summary.tracking_max * 3.6,
            "outside_band_pct": 100 * summary.outside_band, "infeasible_pct": 100 * summary.infeasible_fraction,
            "infeasible_stretches": len(summary.stretches),
            "infeasible_s": sum(s.t_end - s.t_start for s in summary.stretches),
            "feasible": int(not summary.stretches and not summary.infeasible_points)}
