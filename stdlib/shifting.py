"""Gear-shift strategy for cycles without a prescribed schedule: speed thresholds with hysteresis.

The gear is a piecewise-constant *known* input (``KNOWN`` in the generated-code contract), so a
schedule is made once from the cycle, before the simulation::

    strategy = ShiftStrategy()                       # defaults: the thesis' five-speed box
    gear = strategy.schedule(cycle)                  # StepSignal: gear(t), 0 = neutral
    ratio = strategy.ratio_signal(cycle)             # StepSignal: total ratio i(t) (0 in neutral)
    w = {"gear": gear(t)}                            # or {"i": ratio(t)}, as the model names it
    cycle_with_gears = strategy.apply(cycle)         # a Cycle whose gear_at(t) is this schedule

Rule: gear g is left upwards when the cycle speed rises above ``up[g-1]`` (g → g+1) and downwards
when it falls below ``down[g-2]`` (g → g−1); below ``standstill`` the box is in neutral, and from
standstill it starts in 1st. With increasing thresholds (``down[k] < up[k]``, both increasing)
this is a stack of independent relays, one per gear boundary, so the schedule is computed without
stepping through time: each relay's state is its last triggering event, forward-filled. The
relays are evaluated exactly on the piecewise-linear trace (at the breakpoints, the threshold
crossings and the midpoints between them), so shift times are exact crossing times.

Defaults (:data:`DEFAULT_RATIOS`, wheel radius 0.3 m; chapter 9 of the thesis): the engine speed
is n = 60·i·v/(2π·r). Up-shifts put the engine at about 1800–2000 rpm in the new gear and
down-shifts happen when it falls to about 1200–1500 rpm, so that the 2.3 l engine of the thesis'
1700 kg car keeps the torque reserve FTP-75's hard accelerations need (with earlier up-shifts, at
about 1400 rpm, the prescribed speed would need the intake manifold above ambient pressure,
i.e. more than full throttle, around t = 193 s):

======  ==========  ==================  ============  ====================
shift   up at km/h  rpm before → after  down at km/h  rpm before → after
======  ==========  ==================  ============  ====================
1 ↔ 2   30          3488 → 1816         20            1211 → 2325
2 ↔ 3   50          3027 → 2029         35            1421 → 2119
3 ↔ 4   65          2638 → 1990         50            1531 → 2029
4 ↔ 5   80          2449 → 1932         62            1498 → 1898
======  ==========  ==================  ============  ====================

so the engine stays within about 1200–3500 rpm above 20 km/h (below it, in 1st, it runs at
1211 rpm·v/20 km/h, and the basic powertrain's launch clutch slips below idle speed); at 120 km/h
in 5th it turns at 2899 rpm.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .cycles import Cycle, as_signal

__all__ = ["ShiftStrategy", "StepSignal", "DEFAULT_RATIOS", "DEFAULT_UP_KMH", "DEFAULT_DOWN_KMH",
           "engine_speed_rpm"]

DEFAULT_RATIOS = (13.1482, 6.8464, 4.5902, 3.4621, 2.7320)
DEFAULT_UP_KMH = (30.0, 50.0, 65.0, 80.0)
DEFAULT_DOWN_KMH = (20.0, 35.0, 50.0, 62.0)


def engine_speed_rpm(v, ratio, wheel_radius: float = 0.3):
    """Engine speed (rpm) at vehicle speed ``v`` (m/s) with total ratio ``ratio``."""
    return np.asarray(v) * np.asarray(ratio) / wheel_radius * 60.0 / (2.0 * np.pi)


@dataclass(frozen=True, eq=False)
class StepSignal:
    """A piecewise-constant signal: ``values[k]`` holds on ``[times[k], times[k+1])``
    (the first value also before ``times[0]``, the last one after ``times[-1]``)."""

    times: np.ndarray
    values: np.ndarray

    def __call__(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        idx = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, self.times.size - 1)
        return self.values[idx]

    def changes(self) -> np.ndarray:
        """Times where the value changes."""
        return self.times[1:][self.values[1:] != self.values[:-1]]


@dataclass(frozen=True)
class ShiftStrategy:
    """Speed thresholds with hysteresis (see the module docstring for the rule and defaults).

    ``up_kmh[k]``: speed above which gear k+1 shifts up to k+2; ``down_kmh[k]``: speed below which
    gear k+2 shifts down to k+1; ``standstill_kmh``: below it, neutral (gear 0).
    """

    ratios: tuple = DEFAULT_RATIOS
    up_kmh: tuple = DEFAULT_UP_KMH
    down_kmh: tuple = DEFAULT_DOWN_KMH
    standstill_kmh: float = 0.5
    wheel_radius: float = 0.3

    def __post_init__(self):
        up, down = np.asarray(self.up_kmh, float), np.asarray(self.down_kmh, float)
        n = len(self.ratios)
        if up.size != n - 1 or down.size != n - 1:
            raise ValueError(f"ShiftStrategy: {n} gears need {n - 1} up- and {n - 1} down-shift "
                             f"speeds, got {up.size} and {down.size}")
        if np.any(np.diff(up) <= 0) or np.any(np.diff(down) <= 0):
            raise ValueError("ShiftStrategy: shift speeds must increase with the gear")
        if np.any(down >= up):
            raise ValueError("ShiftStrategy: each down-shift speed must be below its up-shift "
                             "speed (that is the hysteresis)")
        if self.standstill_kmh < 0 or (down.size and self.standstill_kmh >= down[0]):
            raise ValueError("ShiftStrategy: standstill speed must be below the first down-shift speed")

    def schedule(self, cycle) -> StepSignal:
        """Gear against time (0 = neutral) for the cycle: a :class:`StepSignal`."""
        tk, vk = as_signal(cycle)
        kmh = vk * 3.6
        levels = np.unique(np.concatenate([self.up_kmh, self.down_kmh, [self.standstill_kmh]]))
        # exact crossings of every threshold on every segment
        v0, v1 = kmh[:-1, None], kmh[1:, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            frac = (levels[None, :] - v0) / (v1 - v0)
        cross = (frac > 0) & (frac < 1)
        seg, lev = np.nonzero(cross)
        tc = tk[seg] + frac[seg, lev] * (tk[seg + 1] - tk[seg])
        pts = np.unique(np.concatenate([tk, tc]))
        mids = 0.5 * (pts[1:] + pts[:-1])
        vm = np.interp(mids, tk, kmh)  # speed strictly between consecutive event points
        gear = np.ones(mids.size, dtype=int)
        idx = np.arange(mids.size)
        for up, down in zip(self.up_kmh, self.down_kmh):
            event = np.where(vm > up, 1, np.where(vm < down, -1, 0))
            event[0] = event[0] if event[0] else -1  # a cycle starting between thresholds: lower gear
            last = np.maximum.accumulate(np.where(event != 0, idx, 0))
            gear += event[last] > 0
        gear[vm < self.standstill_kmh] = 0
        # merge equal neighbours
        keep = np.concatenate([[True], gear[1:] != gear[:-1]])
        times = pts[:-1][keep]
        values = gear[keep]
        return StepSignal(times=times, values=values)

    def ratio_signal(self, cycle) -> StepSignal:
        """Total gear ratio against time (0 in neutral)."""
        g = self.schedule(cycle)
        table = np.concatenate([[0.0], np.asarray(self.ratios, float)])
        return StepSignal(times=g.times, values=table[g.values])

    def apply(self, cycle: Cycle) -> Cycle:
        """The cycle with this strategy's gear schedule (breakpoints added at the shift times)."""
        g = self.schedule(cycle)
        tt = np.unique(np.concatenate([cycle.t, g.times[(g.times > cycle.t[0]) & (g.times < cycle.t[-1])]]))
        return Cycle(name=cycle.name, t=tt, v=cycle.speed(tt), gear=g(tt),
                     clutch=None, phases=cycle.phases)

    def engine_speed(self, cycle, t) -> np.ndarray:
        """Engine speed (rpm) at times ``t`` under this schedule (0 in neutral)."""
        tk, vk = as_signal(cycle)
        r = self.ratio_signal(cycle)(t)
        return engine_speed_rpm(np.interp(t, tk, vk), r, self.wheel_radius)
