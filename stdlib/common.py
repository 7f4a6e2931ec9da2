"""What the runtime and the user tools share: the errors of a run and the PID loop record.

A leaf module: it imports nothing of the project, so that both sides can import it.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np


class SimulationError(RuntimeError):
    """A run that cannot go on: it says when, where and why (never a silent NaN)."""


class ZeroDynamicsError(RuntimeError):
    """The zero dynamics could not be solved: the message says why and where."""


class PIDLoop(NamedTuple):
    """One loop of a bound PID driver, eq. (4.1), in the terms the compiled integrator reads:
    u[input] = clip(kp·e + ki·z[state] + kd·(e − z[state + 1])/tf, u_min, u_max), e = r − y[output],
    r piecewise linear through ``(reference_t, reference_v)``; the error integral z[state] is held
    while the output saturates and e pushes it further out (conditional integration), and with
    kd ≠ 0, z[state + 1] is the error filtered with the time constant tf."""

    kp: float
    ki: float
    kd: float
    tf: float
    u_min: float
    u_max: float
    output: int             # row of the tracked output in the module's OUTPUTS
    input: int              # row of the moved input in the module's INPUTS
    state: int              # offset of the loop's states in the driver's states
    reference_t: np.ndarray
    reference_v: np.ndarray
