"""A drive cycle on a run's time grid, prepared once per process.

What a run of a cycle needs from the cycle alone, for one grid: the grid itself, what the summary
measures against (:class:`~.metrics.CycleOnGrid`: the cycle on the grid, the time weights, the
tolerance band), the smoothed references of each smoothing driver and the gear schedules of each
shift strategy. ``run_cycle`` takes them from here, so that a script or an optimisation loop that
runs the same cycle again pays only for the model and the run's own measures. Everything kept is
read-only; a cycle is kept by identity (the shipped cycles are read once per process), for
:data:`GRIDS_PER_CYCLE` grids at most, and dropped with the cycle.
"""
from __future__ import annotations

import threading
import weakref
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np

from .cycles import Cycle
from .drivers import LowpassDriver, SmoothDriver
from .metrics import CycleOnGrid, on_grid
from .shifting import ShiftStrategy

#: the most points of a run's output grid: 1e8 points of a few variables are gigabytes
MAX_POINTS = 1e8
#: grids kept per cycle (the least recently used one goes first)
GRIDS_PER_CYCLE = 8
#: the drivers whose references are kept (frozen dataclasses: equal specs, equal references)
KEPT_DRIVERS = (SmoothDriver, LowpassDriver)

_PREPARED: "weakref.WeakKeyDictionary[Cycle, OrderedDict]" = weakref.WeakKeyDictionary()
_LOCK = threading.Lock()


def time_grid(cycle: Cycle, dt: float, t_end: float | None = None) -> np.ndarray:
    """The output grid: ``dt`` apart from the cycle's start to its end (or ``t_end``)."""
    if not (dt > 0 and np.isfinite(dt)):
        raise ValueError(f"the output grid step dt = {dt:g} s must be a positive number")
    end = cycle.t[-1] if t_end is None else min(float(t_end), cycle.t[-1])
    points = (end - cycle.t[0]) / dt
    if not points <= MAX_POINTS:
        raise ValueError(f"cycle {cycle.name!r}: {points:.3g} points of {dt:g} s from t = {cycle.t[0]:g} s to "
                         f"{end:g} s, more than the {MAX_POINTS:.0e} a run may have")
    n = int(round(points))
    return cycle.t[0] + dt * np.arange(n + 1)


def _frozen(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


@dataclass
class OnGrid:
    """One cycle on one grid: the grid ``t``, the summary's :class:`~.metrics.CycleOnGrid`
    (``measures``), and the references and gear schedules computed so far."""

    cycle: Cycle
    t: np.ndarray
    measures: CycleOnGrid
    _references: dict = field(default_factory=dict)
    _schedules: dict = field(default_factory=dict)
    _gears: list = field(default_factory=list)

    def prescribed_gears(self) -> np.ndarray:
        """The cycle's prescribed gears on the grid (``Cycle.gear_at``, read-only, kept)."""
        if not self._gears:
            self._gears.append(_frozen(np.asarray(self.cycle.gear_at(self.t), dtype=float)))
        return self._gears[0]

    def reference(self, driver, order: int) -> np.ndarray:
        """``driver.reference(cycle, t, order)``, kept for the smoothing drivers (read-only)."""
        if type(driver) not in KEPT_DRIVERS:
            return driver.reference(self.cycle, self.t, order)
        key = (driver, order)
        ref = self._references.get(key)
        if ref is None:
            ref = self._references[key] = _frozen(np.asarray(driver.reference(self.cycle, self.t, order)))
        return ref

    def schedule(self, strategy: ShiftStrategy) -> np.ndarray:
        """The shift strategy's gears on the grid (read-only)."""
        gears = self._schedules.get(strategy)
        if gears is None:
            gears = self._schedules[strategy] = _frozen(np.asarray(strategy.schedule(self.cycle)(self.t), dtype=float))
        return gears


def prepared(cycle: Cycle, dt: float, t_end: float | None = None) -> OnGrid:
    """The cycle on the grid of ``dt`` up to ``t_end`` (:func:`time_grid`), kept per process."""
    key = (dt, t_end)
    try:
        hash(key)
    except TypeError:                       # (an odd dt or t_end: computed, not kept)
        return _on_grid(cycle, dt, t_end)
    with _LOCK:
        grids = _PREPARED.setdefault(cycle, OrderedDict())
        found = grids.get(key)
        if found is not None:
            grids.move_to_end(key)
            return found
    found = _on_grid(cycle, dt, t_end)
    with _LOCK:
        grids[key] = found
        while len(grids) > GRIDS_PER_CYCLE:
            grids.popitem(last=False)
    return found


def _on_grid(cycle: Cycle, dt: float, t_end: float | None) -> OnGrid:
    t = _frozen(time_grid(cycle, dt, t_end))
    measures = on_grid(t, cycle)
    for a in (measures.vc, measures.weights, *measures.band):
        _frozen(a)
    return OnGrid(cycle=cycle, t=t, measures=measures)
