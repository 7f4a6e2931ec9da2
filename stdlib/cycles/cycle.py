"""A drive cycle: speed against time, piecewise linear between breakpoints (thesis section 2.1)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


class CycleError(ValueError):
    """Bad drive-cycle data; the message names the file, the line and the cause."""


def _frozen(a, dtype=float) -> np.ndarray:
    arr = np.array(a, dtype=dtype, copy=True)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Cycle:
    """A drive cycle: speed ``v`` (m/s) at breakpoints ``t`` (s), linear in between.

    ``gear`` and ``clutch`` (or None) are piecewise constant: entry ``k`` holds on
    ``[t[k], t[k+1])``, the last one from ``t[-1]`` on. Outside ``[t[0], t[-1]]`` the speed is held
    at its first/last value. ``phases`` maps a phase name to its ``(t0, t1)``.
    """

    name: str
    t: np.ndarray
    v: np.ndarray
    gear: np.ndarray | None = None
    clutch: np.ndarray | None = None
    phases: dict = field(default_factory=dict)

    def __post_init__(self):
        t = _frozen(self.t)
        v = _frozen(self.v)
        if t.ndim != 1 or t.shape != v.shape or t.size < 2:
            raise CycleError(f"cycle {self.name!r}: t and v must be 1-D of equal length >= 2")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
            raise CycleError(f"cycle {self.name!r}: t and v must be finite")
        if np.any(np.diff(t) <= 0):
            raise CycleError(f"cycle {self.name!r}: time must increase strictly")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "v", v)
        for name in ("gear", "clutch"):
            val = getattr(self, name)
            if val is not None:
                arr = _frozen(val, dtype=int)
                if arr.shape != t.shape:
                    raise CycleError(f"cycle {self.name!r}: {name} must have one entry per breakpoint")
                object.__setattr__(self, name, arr)
        phases = dict(self.phases) if self.phases else {"cycle": (float(t[0]), float(t[-1]))}
        object.__setattr__(self, "phases", {k: (float(a), float(b)) for k, (a, b) in phases.items()})

    # -- scalar properties --------------------------------------------------------------------
    @property
    def duration(self) -> float:
        """Length of the cycle (s)."""
        return float(self.t[-1] - self.t[0])

    @property
    def distance(self) -> float:
        """Distance (m): the exact integral of the piecewise-linear trace."""
        return float(np.sum(0.5 * (self.v[1:] + self.v[:-1]) * np.diff(self.t)))

    def phase_distance(self, phase: str) -> float:
        """Distance (m) driven in one phase (exact)."""
        t0, t1 = self.phases[phase]
        return self.distance_between(t0, t1)

    def distance_between(self, t0: float, t1: float) -> float:
        """Exact integral of the speed from ``t0`` to ``t1`` (m)."""
        inner = (self.t > t0) & (self.t < t1)
        tt = np.concatenate([[t0], self.t[inner], [t1]])
        vv = self.speed(tt)
        return float(np.sum(0.5 * (vv[1:] + vv[:-1]) * np.diff(tt)))

    # -- evaluation ---------------------------------------------------------------------------
    def speed(self, t) -> np.ndarray:
        """Speed (m/s) at times ``t`` (vectorised; held constant outside the cycle)."""
        return np.interp(np.asarray(t, dtype=float), self.t, self.v)

    def acceleration(self, t) -> np.ndarray:
        """Slope of the trace (m/s²), right-continuous at breakpoints, 0 outside the cycle."""
        t = np.asarray(t, dtype=float)
        slopes = np.concatenate([[0.0], np.diff(self.v) / np.diff(self.t), [0.0]])
        return slopes[np.searchsorted(self.t, t, side="right")]

    def _step(self, values, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        idx = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, self.t.size - 1)
        return values[idx]

    def gear_at(self, t) -> np.ndarray:
        """Prescribed gear at ``t`` (0 = neutral); raises if the cycle has no gear schedule."""
        if self.gear is None:
            raise CycleError(f"cycle {self.name!r} has no gear schedule "
                             "(use mdlsim.stdlib.shifting.ShiftStrategy to make one)")
        return self._step(self.gear, t)

    def clutch_at(self, t) -> np.ndarray:
        """1 where the clutch is disengaged at ``t``, else 0; raises if the cycle has none."""
        if self.clutch is None:
            raise CycleError(f"cycle {self.name!r} has no clutch signal")
        return self._step(self.clutch, t)

    def grid(self, dt: float) -> np.ndarray:
        """Uniform time grid from ``t[0]`` with step ``dt``, ending at ``t[-1]`` when ``dt`` divides it."""
        if not dt > 0:
            raise ValueError(f"grid step must be positive, got {dt!r}")
        n = int(math.floor(self.duration / dt + 1e-9))
        return self.t[0] + dt * np.arange(n + 1)

    def window(self, t0: float, t1: float, name: str | None = None) -> "Cycle":
        """The part of the cycle between ``t0`` and ``t1`` (times kept)."""
        inner = (self.t > t0) & (self.t < t1)
        tt = np.concatenate([[t0], self.t[inner], [t1]])
        kw = {}
        if self.gear is not None:
            kw["gear"] = self.gear_at(tt)
        if self.clutch is not None:
            kw["clutch"] = self.clutch_at(tt)
        return Cycle(name=name or f"{self.name}[{t0:g}:{t1:g}]", t=tt, v=self.speed(tt), **kw)

    def __repr__(self) -> str:
        return (f"Cycle({self.name!r}, {self.duration:g} s, {self.distance / 1000:.3f} km, "
                f"{self.t.size} breakpoints, phases={list(self.phases)})")


def as_signal(sig) -> tuple[np.ndarray, np.ndarray]:
    """``(t, values)`` breakpoints of a piecewise-linear signal: a :class:`Cycle` or a pair."""
    if isinstance(sig, Cycle):
        return np.asarray(sig.t), np.asarray(sig.v)
    try:
        t, v = sig
    except (TypeError, ValueError):
        raise TypeError("a reference signal is a Cycle or a (t, values) pair of arrays") from None
    t = np.asarray(t, dtype=float)
    v = np.asarray(v, dtype=float)
    if t.ndim != 1 or t.shape != v.shape or t.size < 2:
        raise ValueError("a (t, values) signal needs two 1-D arrays of equal length >= 2")
    if np.any(np.diff(t) <= 0) or not np.all(np.isfinite(v)):
        raise ValueError("a (t, values) signal needs strictly increasing t and finite values")
    return t, v
