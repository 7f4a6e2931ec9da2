"""The whole suite's setting: command-line runs default to scipy's LSODA (MDLSIM_SOLVER), not to
`auto`, so that a quick test does not wait for numba's first compile of the integrator (a minute
in a fresh clone) and the tests' figures do not depend on whether another test compiled it first.
The tests of `auto` itself (tests/fastode/test_fo_auto.py) and of the documentation's commands
set or remove it themselves."""
from __future__ import annotations

import os

import pytest

#: the solver of command-line runs in the tests (set for child processes too)
TEST_SOLVER = "LSODA"


@pytest.fixture(scope="session", autouse=True)
def _scipy_solver_by_default():
    old = os.environ.get("MDLSIM_SOLVER")
    os.environ["MDLSIM_SOLVER"] = TEST_SOLVER
    yield
    if old is None:
        os.environ.pop("MDLSIM_SOLVER", None)
    else:
        os.environ["MDLSIM_SOLVER"] = old
