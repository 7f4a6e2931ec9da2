"""The New European Driving Cycle, built exactly from its regulation (thesis section 2.1, Fig. 2.1).

NEDC = 4 × ECE-15 elementary urban cycle (195 s, 1.013 km nominal each) + EUDC extra-urban cycle
(400 s, 6.955 km nominal): 1180 s, 11.007 km nominal. Every operation of the regulation's tables
(UN ECE R83 Annex 4, Directive 70/220/EEC as amended by 98/69/EC) is a segment of constant
acceleration, so the trace is piecewise linear between the segment ends.

Gear schedule for a five-speed manual gearbox, as the regulation prescribes it:
- ``gear`` is 0 in neutral ("PM": gearbox in neutral, clutch engaged), else the engaged gear;
- ``clutch`` is 1 while the clutch is disengaged (the regulation's "K1", "K2", "K5": the last
  5 s of each idle before a launch with 1st gear selected, the last deceleration to standstill of
  each ECE sub-cycle and the one of the EUDC with the current gear selected, and the 20 s idle at
  the start of the EUDC), else 0;
- a 2-s "gear change" operation of the regulation is given the gear *after* the change (the
  regulation's table names no gear for it); the clutch is counted as engaged there, since the
  regulation marks no "K" for it;
- the EUDC deceleration 70 → 50 km/h is 4 s in 5th then 4 s in 4th ("4 s.5 + 4 s.4").

Both signals are piecewise constant and hold from the start of their segment: the value listed for
a segment applies on ``[t_start, t_end)``.
"""
from __future__ import annotations

import numpy as np

from .cycle import Cycle

#: One row per operation of the regulation: (duration s, speed at the end km/h, gear, clutch
#: disengaged, operation). The speed at the start is the end speed of the previous row.
ECE15_OPERATIONS: tuple[tuple[float, float, int, int, str], ...] = (
    (6, 0, 0, 0, "idling (PM)"),
    (5, 0, 1, 1, "idling (K1)"),
    (4, 15, 1, 0, "acceleration 1.04 m/s²"),
    (8, 15, 1, 0, "steady speed"),
    (2, 10, 1, 0, "deceleration -0.69 m/s²"),
    (3, 0, 1, 1, "deceleration, clutch disengaged (K1) -0.92 m/s²"),
    (16, 0, 0, 0, "idling (PM)"),
    (5, 0, 1, 1, "idling (K1)"),
    (5, 15, 1, 0, "acceleration 0.83 m/s²"),
    (2, 15, 2, 0, "gear change"),
    (5, 32, 2, 0, "acceleration 0.94 m/s²"),
    (24, 32, 2, 0, "steady speed"),
    (8, 10, 2, 0, "deceleration -0.75 m/s²"),
    (3, 0, 2, 1, "deceleration, clutch disengaged (K2) -0.92 m/s²"),
    (16, 0, 0, 0, "idling (PM)"),
    (5, 0, 1, 1, "idling (K1)"),
    (5, 15, 1, 0, "acceleration 0.83 m/s²"),
    (2, 15, 2, 0, "gear change"),
    (9, 35, 2, 0, "acceleration 0.62 m/s²"),
    (2, 35, 3, 0, "gear change"),
    (8, 50, 3, 0, "acceleration 0.52 m/s²"),
    (12, 50, 3, 0, "steady speed"),
    (8, 35, 3, 0, "deceleration -0.52 m/s²"),
    (13, 35, 3, 0, "steady speed"),
    (2, 32, 2, 0, "gear change"),
    (7, 10, 2, 0, "deceleration -0.86 m/s²"),
    (3, 0, 2, 1, "deceleration, clutch disengaged (K2) -0.92 m/s²"),
    (7, 0, 0, 0, "idling (PM)"),
)

EUDC_OPERATIONS: tuple[tuple[float, float, int, int, str], ...] = (
    (20, 0, 1, 1, "idling (K1)"),
    (5, 15, 1, 0, "acceleration 0.83 m/s²"),
    (2, 15, 2, 0, "gear change"),
    (9, 35, 2, 0, "acceleration 0.62 m/s²"),
    (2, 35, 3, 0, "gear change"),
    (8, 50, 3, 0, "acceleration 0.52 m/s²"),
    (2, 50, 4, 0, "gear change"),
    (13, 70, 4, 0, "acceleration 0.43 m/s²"),
    (50, 70, 5, 0, "steady speed"),
    (4, 60, 5, 0, "deceleration -0.69 m/s² (4 s in 5th)"),
    (4, 50, 4, 0, "deceleration -0.69 m/s² (4 s in 4th)"),
    (69, 50, 4, 0, "steady speed"),
    (13, 70, 4, 0, "acceleration 0.43 m/s²"),
    (50, 70, 5, 0, "steady speed"),
    (35, 100, 5, 0, "acceleration 0.24 m/s²"),
    (30, 100, 5, 0, "steady speed"),
    (20, 120, 5, 0, "acceleration 0.28 m/s²"),
    (10, 120, 5, 0, "steady speed"),
    (16, 80, 5, 0, "deceleration -0.69 m/s²"),
    (8, 50, 5, 0, "deceleration -1.04 m/s²"),
    (10, 0, 5, 1, "deceleration, clutch disengaged (K5) -1.39 m/s²"),
    (20, 0, 0, 0, "idling (PM)"),
)

KMH = 1.0 / 3.6


def nedc_segments():
    """Breakpoints of the NEDC: ``(t, v_kmh, gear, clutch, phases)``.

    ``t`` and ``v_kmh`` (length N+1) are the segment ends; ``gear`` and ``clutch`` (length N+1)
    hold on ``[t[k], t[k+1])``, the last entry being the value after the end of the cycle.
    """
    parts = [("ECE1", ECE15_OPERATIONS), ("ECE2", ECE15_OPERATIONS), ("ECE3", ECE15_OPERATIONS),
             ("ECE4", ECE15_OPERATIONS), ("EUDC", EUDC_OPERATIONS)]
    rows = [op for _, ops in parts for op in ops]
    dur = np.array([r[0] for r in rows], dtype=float)
    t = np.concatenate([[0.0], np.cumsum(dur)])
    v = np.concatenate([[0.0], [float(r[1]) for r in rows]])
    gear = np.array([r[2] for r in rows] + [0], dtype=int)
    clutch = np.array([r[3] for r in rows] + [0], dtype=int)
    phases: dict[str, tuple[float, float]] = {}
    start = 0.0
    for name, ops in parts:
        end = start + float(sum(op[0] for op in ops))
        phases[name] = (start, end)
        start = end
    return t, v, gear, clutch, phases


def nedc() -> Cycle:
    """The NEDC as a :class:`~mdlsim.stdlib.cycles.Cycle` (speed in m/s), with gear and clutch."""
    t, v_kmh, gear, clutch, phases = nedc_segments()
    return Cycle(name="NEDC", t=t, v=v_kmh * KMH, gear=gear, clutch=clutch, phases=phases)
