"""Drive cycles from CSV files: the columns, their units, the checks of every row.

The format is described in :mod:`mdlsim.stdlib.cycles`; each bad input raises a
:class:`CycleError` naming the file, the line and the cause.
"""
from __future__ import annotations

import csv
import io
import re
from pathlib import Path

import numpy as np

from ..tabular import TableError, number, read_text
from .cycle import Cycle, CycleError

SPEED_UNITS = {
    "m/s": 1.0, "mps": 1.0, "m_s": 1.0, "ms-1": 1.0, "ms^-1": 1.0, "m*s^-1": 1.0,
    "km/h": 1 / 3.6, "kmh": 1 / 3.6, "kph": 1 / 3.6, "kmph": 1 / 3.6, "km_h": 1 / 3.6,
    "mph": 0.44704, "mi/h": 0.44704,
}
TIME_UNITS = {"s": 1.0, "sec": 1.0, "secs": 1.0, "second": 1.0, "seconds": 1.0,
              "min": 60.0, "minutes": 60.0, "h": 3600.0, "hr": 3600.0, "hours": 3600.0}
#: a time step larger than GAP_FACTOR times the median step (and than MIN_GAP seconds) is a gap
GAP_FACTOR = 10.0
MIN_GAP = 1.0
_TIME_NAMES = {"time", "t"}
_SPEED_NAMES = {"speed", "v", "velocity", "vehicle_speed", "speed_vehicle"}
_BRACKET = re.compile(r"^(?P<name>.*?)\s*[\[(](?P<unit>[^\])]*)[\])]\s*$")


def read_cycle_csv(path, speed_unit: str | None = None, time_unit: str | None = None,
                   max_gap: float | None = None, name: str | None = None) -> Cycle:
    """Read a cycle CSV (see :mod:`mdlsim.stdlib.cycles` for the format and the gap rule)."""
    path = Path(path)
    header_no, headers, rows = _read_lines(path)
    where_h = f"{path}, line {header_no}"
    cols = _columns(headers, where_h)
    s_fac, s_unit = _speed_scale(cols, speed_unit, where_h)
    _, t_unit, _ = cols["time"]
    if time_unit is not None:
        t_unit = time_unit
    t_fac = 1.0 if t_unit is None else _unit_factor(TIME_UNITS, t_unit, "time", where_h)
    if not rows:
        raise CycleError(f"{path}, line {header_no}: no data rows after the header")
    line_no = np.array([no for no, _ in rows])
    table = _numbers(path, rows, cols, line_no)
    t = table[:, cols["time"][0]] * t_fac
    v = table[:, cols["speed"][0]] * s_fac
    _check_time(path, t, t_fac, line_no, max_gap)
    neg = np.nonzero(v < 0)[0]
    if neg.size:
        k = int(neg[0])
        raise CycleError(f"{path}, line {line_no[k]}: negative speed {v[k] / s_fac:g} {s_unit}")
    return Cycle(name=name or path.stem, t=t, v=v, **_signals(path, table, cols, line_no))


def _read_lines(path: Path) -> tuple[int, list[str], list[tuple[int, str]]]:
    """``(header line number, header cells, data rows (line number, text))``: blank lines and
    lines starting with ``#`` left out."""
    try:
        text = read_text(path)
    except OSError as exc:
        raise CycleError(f"{path}: cannot read ({exc.strerror})") from None
    except TableError as exc:
        raise CycleError(str(exc)) from None
    lines = [(no, line) for no, line in enumerate(text.splitlines(), start=1)
             if line.strip() and not line.lstrip().startswith("#")]
    if not lines:
        raise CycleError(f"{path}, line 1: empty file (expected a header such as time_s,speed_kmh)")
    header_no, header_line = lines[0]
    return header_no, next(csv.reader(io.StringIO(header_line))), lines[1:]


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


def _column_kind(raw: str) -> tuple[str, str | None] | None:
    """``(kind, unit)`` of a header cell (kind: time, speed, gear, clutch), None for another column."""
    base, unit = _split_header(raw)
    if base not in _TIME_NAMES | _SPEED_NAMES and unit is None:
        # a known name with an unknown unit suffix, e.g. speed_furlongs: report the unit
        for known in sorted(_TIME_NAMES | _SPEED_NAMES, key=len, reverse=True):
            if base.startswith(known + "_"):
                base, unit = known, base[len(known) + 1:]
                break
    if base in _TIME_NAMES:
        return "time", unit
    if base in _SPEED_NAMES:
        return "speed", unit
    if base == "gear":
        return "gear", unit
    if base.startswith("clutch"):
        return "clutch", None
    return None


def _columns(headers: list[str], where_h: str) -> dict[str, tuple[int, str | None, str]]:
    """kind → (column index, unit, header cell); time and speed are required, each kind once."""
    cols: dict[str, tuple[int, str | None, str]] = {}
    for j, raw in enumerate(headers):
        found = _column_kind(raw)
        if found is None:
            continue
        kind, unit = found
        if kind in cols:
            raise CycleError(f"{where_h}: two {kind} columns ({headers[cols[kind][0]]!r} and {raw!r})")
        cols[kind] = (j, unit, raw.strip())
    for kind in ("time", "speed"):
        if kind not in cols:
            raise CycleError(f"{where_h}: missing {kind} column (header has: "
                             f"{', '.join(h.strip() for h in headers)}; expected e.g. time_s,speed_kmh)")
    return cols


def _unit_factor(table: dict, unit: str, what: str, where: str) -> float:
    key = unit.strip().lower().replace(" ", "")
    if key not in table:
        raise CycleError(f"{where}: unknown {what} unit {unit!r} "
                         f"(known: {', '.join(sorted(set(table)))})")
    return table[key]


def _speed_scale(cols: dict, speed_unit: str | None, where_h: str) -> tuple[float, str]:
    """``(factor to m/s, unit)`` of the speed column (the option overrides the header)."""
    _, s_unit, s_raw = cols["speed"]
    if speed_unit is not None:
        s_unit = speed_unit
    if s_unit is None:
        raise CycleError(f"{where_h}: no unit for speed column {s_raw!r}: write it in the header "
                         "(speed_kmh, speed [m/s], speed [mph]) or pass speed_unit")
    return _unit_factor(SPEED_UNITS, s_unit, "speed", where_h), s_unit


def _numbers(path: Path, rows: list, cols: dict, line_no: np.ndarray) -> np.ndarray:
    """The table of the columns' values (rows × columns); every cell a finite decimal number
    (:mod:`mdlsim.stdlib.tabular`), or an error naming its line and column."""
    records = list(csv.reader(io.StringIO("\n".join(line for _, line in rows))))
    width = max(j for j, _, _ in cols.values()) + 1
    table = np.full((len(records), width), np.nan)
    for j, _, raw in cols.values():
        for k, rec in enumerate(records):
            where = f"{path}, line {line_no[k]}, column {j + 1} ({raw!r})"
            try:
                table[k, j] = number(rec[j] if j < len(rec) else "", where)
            except TableError as exc:
                raise CycleError(str(exc)) from None
    return table


def _check_time(path: Path, t: np.ndarray, t_fac: float, line_no: np.ndarray, max_gap: float | None) -> None:
    """Two rows at least, time increasing strictly, no gap (see GAP_FACTOR, or ``max_gap``)."""
    if t.size < 2:
        raise CycleError(f"{path}, line {line_no[0]}: a cycle needs at least two rows")
    dt = np.diff(t)
    bad = np.nonzero(dt <= 0)[0]
    if bad.size:
        k = int(bad[0]) + 1
        raise CycleError(f"{path}, line {line_no[k]}: time {t[k] / t_fac:g} does not increase "
                         f"(previous row: {t[k - 1] / t_fac:g}); time must increase strictly")
    limit = max(GAP_FACTOR * float(np.median(dt)), MIN_GAP) if max_gap is None else float(max_gap)
    bad = np.nonzero(dt > limit)[0]
    if bad.size:
        k = int(bad[0]) + 1
        raise CycleError(f"{path}, line {line_no[k]}: gap of {dt[k - 1]:g} s after t = {t[k - 1]:g} s "
                         f"(largest allowed step {limit:g} s: 10 × the median step, at least 1 s, "
                         "or max_gap)")


def _signals(path: Path, table: np.ndarray, cols: dict, line_no: np.ndarray) -> dict:
    """The gear (whole numbers ≥ 0) and clutch (0 or 1) columns that the file has."""
    kw = {}
    for kind in ("gear", "clutch"):
        if kind not in cols:
            continue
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
    return kw
