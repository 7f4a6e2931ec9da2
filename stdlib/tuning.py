"""The forward driver derived from the model: PI gains by the SIMC rule, no tuning by hand.

A vehicle's speed integrates its traction force (m v′ = F − road load), so from the input to
the speed the plant is, over a few seconds, an integrator with a delay (the engine's manifold, the
driveline): Δv(t) ≈ k′ Δu (t − θ) for t > θ. :func:`identify` finds k′ and θ at a few operating
points along the cycle (speeds at the quartiles of the driven part, the known inputs there, e.g. the
gear) from two open-loop runs of the forward module, Δu apart, over :data:`HORIZON_S`: the line
fitted to the later half of their difference gives the slope k′ Δu and the delay θ where it
crosses zero. :func:`simc_gains` applies Skogestad's SIMC rule for an integrating process with
delay (S. Skogestad, "Simple analytic rules for model reduction and PID controller tuning",
J. Process Control 13 (2003), rule (27)): Kc = 1 / (k′ (τc + θ)), τI = 4 (τc + θ), with the
closed-loop time constant τc = max(θ, :data:`TAU_C_MIN_S`), the rule's choice for tight control
(τc = θ) bounded below so that the loop follows the cycle within its ±1 s band. The smallest k′ and
the largest θ of the operating points are used (the gains that are safe at all of them).
Anti-windup comes from the input limits (``INPUT_LIMITS``): the PID driver integrates only while
its output is inside them (conditional integration, :class:`~mdlsim.stdlib.drivers.PIDDriver`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .drivers import PIDDriver

#: the open-loop horizon of the identification runs (s): long against the delay, short against the
#: vehicle's own time constant m / (∂ road load / ∂v) (a minute or more)
HORIZON_S = 3.0
#: the grid step of the identification runs (s)
STEP_S = 0.01
#: the lower bound of the closed-loop time constant τc (s): within the cycle's ±1 s band
TAU_C_MIN_S = 0.5
#: the input step Δu as a share of the input's range (or of its scale, without limits)
STEP_SHARE = 0.05
#: the quartiles of the driven part of the cycle at which the plant is identified
QUANTILES = (0.25, 0.5, 0.75)
#: speeds below this (m/s) are standstill, not driving
DRIVING_MS = 1.0


@dataclass(frozen=True)
class PlantFit:
    """An integrating process with delay at one operating point: Δv ≈ ``gain`` Δu (t − ``delay``)."""

    speed: float       # the operating point's speed (m/s)
    gain: float        # k′: (m/s²) per unit of input
    delay: float       # θ (s)


def operating_times(cycle, quantiles=QUANTILES) -> list[float]:
    """Times of the cycle at which its speed is at the ``quantiles`` of the speeds while driving."""
    t = np.linspace(cycle.t[0], cycle.t[-1], int(cycle.t[-1] - cycle.t[0]) + 1)
    v = cycle.speed(t)
    driving = v > DRIVING_MS
    if not np.any(driving):
        return [float(t[0])]
    targets = np.quantile(v[driving], quantiles)
    return [float(t[driving][np.argmin(np.abs(v[driving] - vq))]) for vq in targets]


def _step(module, name: str, u0: float) -> float:
    lo, hi = dict(getattr(module, "INPUT_LIMITS", {}) or {}).get(name, (None, None))
    if lo is not None and hi is not None and hi > lo:
        return STEP_SHARE * (hi - lo)
    return STEP_SHARE * max(abs(u0), 1.0)


def _start_input(module, name: str) -> float:
    """The input's level for the identification runs: its start value, moved inside its limits."""
    k = module.INPUTS.index(name)
    u0 = float(np.ravel(getattr(module, "INPUT_START", (0.0,) * len(module.INPUTS)))[k])
    lo, hi = dict(getattr(module, "INPUT_LIMITS", {}) or {}).get(name, (None, None))
    if hi is not None and lo is not None:
        u0 = min(max(u0, lo), hi - 2 * STEP_SHARE * (hi - lo))
    return u0


def identify(module, cycle, speed: str, input_name: str, p=None, known=None) -> list[PlantFit]:
    """k′ and θ of the speed against the input at the cycle's operating points (see the module
    docstring); ``known``: the known inputs over the cycle, as a function of time (name → value)."""
    t = np.arange(0.0, HORIZON_S + STEP_S / 2, STEP_S)
    k = module.INPUTS.index(input_name)
    u0 = _start_input(module, input_name)
    du = _step(module, input_name, u0)
    fits = []
    for t_op in operating_times(cycle):
        x0 = np.array(module.initial_state(p), dtype=float)
        v_op = float(cycle.speed(t_op))
        if speed in module.STATES:
            x0[module.STATES.index(speed)] = v_op
        w = {name: float(f(t_op)) for name, f in (known or {}).items()}
        U = np.tile(np.ravel(getattr(module, "INPUT_START", np.zeros(len(module.INPUTS))))[:, None].astype(float),
                    (1, t.size))
        U[k] = u0
        a = module.simulate(t, U, p=p, x0=x0, w=w)
        U[k] = u0 + du
        b = module.simulate(t, U, p=p, x0=x0, w=w)
        dv = np.asarray(b[speed]) - np.asarray(a[speed])
        late = t >= HORIZON_S / 2
        slope, intercept = np.polyfit(t[late], dv[late], 1)
        if not (np.isfinite(slope) and slope != 0):
            continue
        fits.append(PlantFit(v_op, slope / du, max(0.0, -intercept / slope)))
    if not fits:
        raise ValueError(f"the driver cannot be derived from {module.MODEL}: its {speed} does not move with "
                         f"{input_name} (give the gains: --driver pid:kp=...,ki=...)")
    return fits


def simc_gains(gain: float, delay: float) -> tuple[float, float]:
    """``(kp, ki)`` of the SIMC PI rule for Δv = gain Δu (t − delay): Kc = 1/(k′(τc + θ)),
    τI = 4(τc + θ), τc = max(θ, TAU_C_MIN_S); ki = Kc/τI."""
    tau_c = max(delay, TAU_C_MIN_S)
    kc = 1.0 / (gain * (tau_c + delay))
    return kc, kc / (4.0 * (tau_c + delay))


def derived_driver(module, cycle, speed: str, p=None, known=None) -> PIDDriver:
    """The PI driver of the module's only input tracking ``speed`` over ``cycle``, its gains by
    :func:`simc_gains` on the most cautious of :func:`identify`'s fits (the smallest |k′|, the
    largest θ)."""
    if len(module.INPUTS) != 1:
        raise ValueError(f"{module.MODEL} has {len(module.INPUTS)} inputs ({', '.join(module.INPUTS)}): a driver "
                         "can be derived for one input; give one PID per input (DiagonalPID)")
    name = module.INPUTS[0]
    fits = identify(module, cycle, speed, name, p, known)
    sign = np.sign(np.median([f.gain for f in fits]))
    gain = sign * min(abs(f.gain) for f in fits if np.sign(f.gain) == sign)
    delay = max(f.delay for f in fits)
    kp, ki = simc_gains(gain, delay)
    return PIDDriver(kp=float(kp), ki=float(ki), cycle=cycle, output=speed, input=name)
