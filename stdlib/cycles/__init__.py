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

import re
from functools import lru_cache
from pathlib import Path

from .cycle import Cycle, CycleError, as_signal
from .nedc import nedc
from .reader import SPEED_UNITS, TIME_UNITS, read_cycle_csv

__all__ = ["Cycle", "CycleError", "load_cycle", "read_cycle_csv", "as_signal", "CYCLE_NAMES",
           "SPEED_UNITS", "TIME_UNITS"]

_HERE = Path(__file__).resolve().parent

CYCLE_NAMES = ("NEDC", "FTP75", "UDDS", "HWFET")
_PHASES = {
    "ftp75": {"cold start": (0.0, 505.0), "transient": (505.0, 1369.0),
              "hot start": (1369.0, 1874.0)},
    "udds": {"phase 1": (0.0, 505.0), "phase 2": (505.0, 1369.0)},
}


def _resolve_builtin(name: str) -> Path | None:
    key = re.sub(r"[\s_\-]", "", name.lower())
    return {"ftp75": _HERE / "ftp75.csv", "udds": _HERE / "udds.csv",
            "ftp72": _HERE / "udds.csv", "hwfet": _HERE / "hwfet.csv",
            "nedcreference": _HERE / "nedc_reference.csv"}.get(key)


#: user cycle files read in this process: (path, options) -> (modification time and size, Cycle)
_FILE_CACHE: dict = {}
#: at most this many user files are kept (the oldest read is dropped first)
FILE_CACHE_SIZE = 32


def load_cycle(source, speed_unit: str | None = None, time_unit: str | None = None,
               max_gap: float | None = None) -> Cycle:
    """A shipped cycle by name (``"NEDC"``, ``"FTP75"``, ``"UDDS"``, ``"HWFET"``) or a CSV path.

    Each cycle is read and checked once per process: a shipped one on its first use, a file again
    only when its modification time or size changed. The :class:`Cycle` returned is shared (it is
    immutable: frozen, with read-only arrays)."""
    if isinstance(source, Cycle):
        return source
    text = str(source)
    key = re.sub(r"[\s_\-]", "", text.lower())
    if key in ("nedc", "mvec"):
        return _shipped("nedc")
    if _resolve_builtin(text) is not None and not Path(text).exists():
        return _shipped(key)
    path = Path(text)
    try:
        stat = path.stat()
    except OSError:
        raise CycleError(f"{text}: no such file, and not a shipped cycle "
                         f"(shipped: {', '.join(CYCLE_NAMES)})") from None
    cache_key = (str(path.resolve()), speed_unit, time_unit, max_gap)
    stamp = (stat.st_mtime_ns, stat.st_size)
    hit = _FILE_CACHE.get(cache_key)
    if hit is not None and hit[0] == stamp:
        return hit[1]
    cyc = read_cycle_csv(path, speed_unit=speed_unit, time_unit=time_unit, max_gap=max_gap)
    _FILE_CACHE.pop(cache_key, None)
    while len(_FILE_CACHE) >= FILE_CACHE_SIZE:
        _FILE_CACHE.pop(next(iter(_FILE_CACHE)))
    _FILE_CACHE[cache_key] = (stamp, cyc)
    return cyc


@lru_cache(maxsize=None)
def _shipped(key: str) -> Cycle:
    """The shipped cycle of a normalised name (``nedc``, ``ftp75``, ...), built once per process."""
    if key == "nedc":
        return nedc()
    names = {"ftp75": "FTP75", "udds": "UDDS", "ftp72": "UDDS", "hwfet": "HWFET",
             "nedcreference": "NEDC reference"}
    cyc = read_cycle_csv(_resolve_builtin(key), name=names[key])
    phases = _PHASES.get("udds" if key == "ftp72" else key)
    if phases:
        cyc = Cycle(name=cyc.name, t=cyc.t, v=cyc.v, gear=cyc.gear, clutch=cyc.clutch,
                    phases=phases)
    return cyc
