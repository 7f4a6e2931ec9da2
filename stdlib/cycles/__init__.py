"""Drive cycles: speed against time, piecewise linear between breakpoints (thesis section 2.1).

Public API::

    load_cycle("NEDC" | "FTP75" | "UDDS" | "HWFET" | path, speed_unit=None, time_unit=None,
               max_gap=None) -> Cycle
    read_cycle_csv(path, speed_unit=None, time_unit=None, max_gap=None, name=None) -> Cycle
    Cycle(name, t, v, gear=None, clutch=None, phases={})      # frozen dataclass, SI units
    CycleError                                                 # bad cycle data (a ValueError)
    CYCLE_NAMES                                                # the shipped cycles

``NEDC`` is built from its regulation (``nedc.py``); FTP-75, UDDS (= FTP-72) and HWFET are
vendored CSVs (``SOURCES.md``).

CSV format: a header line, then one row per breakpoint. Columns (case-insensitive, any order):
``time`` (or ``t``), ``speed`` (or ``v``, ``velocity``), optional ``gear`` (0 = neutral) and
``clutch`` (or ``clutch_disengaged``; 1 = disengaged). Units go in the header, as a suffix
(``time_s``, ``speed_kmh``, ``v_mps``) or in brackets (``t [s]``, ``speed (mph)``), or are given
by option (``speed_unit="km/h"``). Speed units: m/s, km/h, mph; time units: s, min, h (a time
column without a unit is taken as seconds). Rows starting with ``#`` and blank lines are ignored.

Gaps: a row is missing a value, holds NaN, or follows the previous row after a time step that is
*much larger than the rest*: larger than ``max(10 × median step, 1 s)``, or than ``max_gap``
seconds when that option is given. Each bad input raises :class:`CycleError` naming the file, the
line and the cause.

Gear and clutch columns are piecewise constant: the value in a row holds from that row's time until
the next row's time.
"""
from __future__ import annotations

import csv
import io
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["Cycle", "CycleError", "load_cycle", "read_cycle_csv", "as_signal", "CYCLE_NAMES"]

_HERE = Path(__file__).resolve().parent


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


# ----------------------------------------------------------------------------------------------
# CSV reading
# ----------------------------------------------------------------------------------------------
SPEED_UNITS = {
    "m/s": 1.0, "mps": 1.0, "m_s": 1.0, "ms-1": 1.0, "ms^-1": 1.0, "m*s^-1": 1.0,
    "km/h": 1 / 3.6, "kmh": 1 / 3.6, "kph": 1 / 3.6, "kmph": 1 / 3.6, "km_h": 1 / 3.6,
    "mph": 0.44704, "mi/h": 0.44704,
}
TIME_UNITS = {"s": 1.0, "sec": 1.0, "secs": 1.0, "second": 1.0, "seconds": 1.0,
              "min": 60.0, "minutes": 60.0, "h": 3600.0, "hr": 3600.0, "hours": 3600.0}
_TIME_NAMES = {"time", "t"}
_SPEED_NAMES = {"speed", "v", "velocity", "vehicle_speed", "speed_vehicle"}
_BRACKET = re.compile(r"^(?P<name>.*?)\s*[\[(](?P<unit>[^\])]*)[\])]\s*$")


def _split_header(raw: str) -> tuple[str, str | None]:
    """``"speed [km/h]"`` → ``("speed", "km/h")``; ``"time_s"`` → ``("time", "s")``."""
    h = raw.strip().lower()
    m = _BRACKET.match(h)
    if m:
        return re.sub(r"[\s_]+", "_", m["name"].strip()), m["unit"].strip()
    tokens = [tok for tok in re.split(r"[\s_]+", h) if tok]
    for k in (2, 1):
        if len(tokens) > k:
            unit = "_".join(tokens[-k:])
            if unit in SPEED_UNITS or unit in TIME_UNITS:
                return "_".join(tokens[:-k]), unit
    return "_".join(tokens), None


def _resolve_builtin(name: str) -> Path | None:
    key = re.sub(r"[\s_\-]", "", name.lower())
    return {"ftp75": _HERE / "ftp75.csv", "udds": _HERE / "udds.csv",
            "ftp72": _HERE / "udds.csv", "hwfet": _HERE / "hwfet.csv",
            "nedcreference": _HERE / "nedc_reference.csv"}.get(key)


CYCLE_NAMES = ("NEDC", "FTP75", "UDDS", "HWFET")
_PHASES = {
    "ftp75": {"cold start": (0.0, 505.0), "transient": (505.0, 1369.0),
              "hot start": (1369.0, 1874.0)},
    "udds": {"phase 1": (0.0, 505.0), "phase 2": (505.0, 1369.0)},
}


def load_cycle(source, speed_unit: str | None = None, time_unit: str | None = None,
               max_gap: float | None = None) -> Cycle:
    """A shipped cycle by name (``"NEDC"``, ``"FTP75"``, ``"UDDS"``, ``"HWFET"``) or a CSV path."""
    if isinstance(source, Cycle):
        return source
    text = str(source)
    key = re.sub(r"[\s_\-]", "", text.lower())
    if key in ("nedc", "mvec"):
        from .nedc import nedc
        return nedc()
    builtin = _resolve_builtin(text)
    if builtin is not None and not Path(text).exists():
        names = {"ftp75": "FTP75", "udds": "UDDS", "ftp72": "UDDS", "hwfet": "HWFET",
                 "nedcreference": "NEDC reference"}
        cyc = read_cycle_csv(builtin, name=names[key])
        phases = _PHASES.get("udds" if key == "ftp72" else key)
        if phases:
            cyc = Cycle(name=cyc.name, t=cyc.t, v=cyc.v, gear=cyc.gear, clutch=cyc.clutch,
                        phases=phases)
        return cyc
    path = Path(text)
    if not path.exists():
        raise CycleError(f"{text}: no such file, and not a shipped cycle "
                         f"(shipped: {', '.join(CYCLE_NAMES)})")
    return read_cycle_csv(path, speed_unit=speed_unit, time_unit=time_unit, max_gap=max_gap)


def _unit_factor(table: dict, unit: str, what: str, where: str) -> float:
    key = unit.strip().lower().replace(" ", "")
    if key not in table:
        raise CycleError(f"{where}: unknown {what} unit {unit!r} "
                         f"(known: {', '.join(sorted(set(table)))})")
    return table[key]


def read_cycle_csv(path, speed_unit: str | None = None, time_unit: str | None = None,
                   max_gap: float | None = None, name: str | None = None) -> Cycle:
    """Read a cycle CSV (see the module docstring for the format and the gap rule)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise CycleError(f"{path}: cannot read ({exc.strerror})") from None
    lines = [(no, line) for no, line in enumerate(text.splitlines(), start=1)
             if line.strip() and not line.lstrip().startswith("#")]
    if not lines:
        raise CycleError(f"{path}, line 1: empty file (expected a header such as time_s,speed_kmh)")
    header_no, header_line = lines[0]
    where_h = f"{path}, line {header_no}"
    headers = next(csv.reader(io.StringIO(header_line)))
    cols: dict[str, tuple[int, str | None, str]] = {}
    for j, raw in enumerate(headers):
        base, unit = _split_header(raw)
        if base not in _TIME_NAMES | _SPEED_NAMES and unit is None:
            # a known name with an unknown unit suffix, e.g. speed_furlongs: report the unit
            for known in sorted(_TIME_NAMES | _SPEED_NAMES, key=len, reverse=True):
                if base.startswith(known + "_"):
                    base, unit = known, base[len(known) + 1:]
                    break
        if base in _TIME_NAMES:
            kind = "time"
        elif base in _SPEED_NAMES:
            kind = "speed"
        elif base == "gear":
            kind = "gear"
        elif base.startswith("clutch"):
            kind, unit = "clutch", None
        else:
            continue
        if kind in cols:
            raise CycleError(f"{where_h}: two {kind} columns ({headers[cols[kind][0]]!r} and {raw!r})")
        cols[kind] = (j, unit, raw.strip())
    for kind in ("time", "speed"):
        if kind not in cols:
            raise CycleError(f"{where_h}: missing {kind} column (header has: "
                             f"{', '.join(h.strip() for h in headers)}; expected e.g. time_s,speed_kmh)")
    _, s_unit, s_raw = cols["speed"]
    if speed_unit is not None:
        s_unit = speed_unit
    if s_unit is None:
        raise CycleError(f"{where_h}: no unit for speed column {s_raw!r}: write it in the header "
                         "(speed_kmh, speed [m/s], speed [mph]) or pass speed_unit")
    s_fac = _unit_factor(SPEED_UNITS, s_unit, "speed", where_h)
    _, t_unit, _ = cols["time"]
    if time_unit is not None:
        t_unit = time_unit
    t_fac = 1.0 if t_unit is None else _unit_factor(TIME_UNITS, t_unit, "time", where_h)

    rows = lines[1:]
    if not rows:
        raise CycleError(f"{path}, line {header_no}: no data rows after the header")
    line_no = np.array([no for no, _ in rows])
    records = list(csv.reader(io.StringIO("\n".join(line for _, line in rows))))
    width = max(j for j, _, _ in cols.values()) + 1
    table = np.full((len(records), width), np.nan)
    for kind, (j, _, raw) in cols.items():
        cells = [rec[j].strip() if j < len(rec) else "" for rec in records]
        empty = np.array([c == "" for c in cells])
        if empty.any():
            k = int(np.argmax(empty))
            raise CycleError(f"{path}, line {line_no[k]}: missing value in column {raw!r} (a gap)")
        try:
            table[:, j] = np.array(cells, dtype=float)
        except ValueError:
            bad = next(k for k, c in enumerate(cells) if not _is_number(c))
            raise CycleError(f"{path}, line {line_no[bad]}: {cells[bad]!r} in column {raw!r} "
                             "is not a number") from None
        nan = ~np.isfinite(table[:, j])
        if nan.any():
            k = int(np.argmax(nan))
            raise CycleError(f"{path}, line {line_no[k]}: {cells[k]!r} in column {raw!r} "
                             "(a gap: values must be finite numbers)")
    t = table[:, cols["time"][0]] * t_fac
    v = table[:, cols["speed"][0]] * s_fac
    if t.size < 2:
        raise CycleError(f"{path}, line {line_no[0]}: a cycle needs at least two rows")
    dt = np.diff(t)
    bad = np.nonzero(dt <= 0)[0]
    if bad.size:
        k = int(bad[0]) + 1
        raise CycleError(f"{path}, line {line_no[k]}: time {t[k] / t_fac:g} does not increase "
                         f"(previous row: {t[k - 1] / t_fac:g}); time must increase strictly")
    limit = max(10.0 * float(np.median(dt)), 1.0) if max_gap is None else float(max_gap)
    bad = np.nonzero(dt > limit)[0]
    if bad.size:
        k = int(bad[0]) + 1
        raise CycleError(f"{path}, line {line_no[k]}: gap of {dt[k - 1]:g} s after t = {t[k - 1]:g} s "
                         f"(largest allowed step {limit:g} s: 10 × the median step, at least 1 s, "
                         "or max_gap)")
    neg = np.nonzero(v < 0)[0]
    if neg.size:
        k = int(neg[0])
        raise CycleError(f"{path}, line {line_no[k]}: negative speed {v[k] / s_fac:g} {s_unit}")
    kw = {}
    for kind in ("gear", "clutch"):
        if kind in cols:
            vals = table[:, cols[kind][0]]
            frac = np.nonzero(vals != np.round(vals))[0]
            if frac.size:
                k = int(frac[0])
                raise CycleError(f"{path}, line {line_no[k]}: {kind} {vals[k]:g} is not an integer")
            if kind == "gear" and np.any(vals < 0):
                k = int(np.argmax(vals < 0))
                raise CycleError(f"{path}, line {line_no[k]}: negative gear {vals[k]:g}")
            if kind == "clutch" and np.any((vals != 0) & (vals != 1)):
                k = int(np.argmax((vals != 0) & (vals != 1)))
                raise CycleError(f"{path}, line {line_no[k]}: clutch must be 0 or 1, got {vals[k]:g}")
            kw[kind] = vals.astype(int)
    return Cycle(name=name or path.stem, t=t, v=v, **kw)


def _is_number(cell: str) -> bool:
    try:
        float(cell)
        return True
    except ValueError:
        return False
