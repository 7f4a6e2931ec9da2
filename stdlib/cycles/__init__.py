"""Drive cycles: speed against time, piecewise linear between breakpoints (thesis section 2.1).

Public API::

    load_cycle("NEDC" | "FTP75" | "UDDS" | "HWFET" | "WLTC" | "US06" | path, speed_unit=None,
               time_unit=None, max_gap=None) -> Cycle
    read_cycle_csv(path, speed_unit=None, time_unit=None, max_gap=None, name=None) -> Cycle
    Cycle(name, t, v, gear=None, clutch=None, phases={})      # frozen dataclass, SI units
    CycleError                                                 # bad cycle data (a ValueError)
    CYCLE_NAMES                                                # the shipped cycles

``NEDC`` is built from its regulation (``nedc.py``); FTP-75, UDDS (= FTP-72), HWFET, WLTC class 3b
(``"WLTC"``, also ``"WLTC3b"``) and US06 are vendored CSVs (``SOURCES.md``).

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

CYCLE_NAMES = ("NEDC", "FTP75", "UDDS", "HWFET", "WLTC", "US06")
_PHASES = {
    "ftp75": {"cold start": (0.0, 505.0), "transient": (505.0, 1369.0),
              "hot start": (1369.0, 1874.0)},
    "udds": {"phase 1": (0.0, 505.0), "phase 2": (505.0, 1369.0)},
    # UN GTR No. 15, Annex 1, class 3b: Low3, Medium3-2, High3-2, Extra High3
    "wltc": {"low": (0.0, 589.0), "medium": (589.0, 1022.0), "high": (1022.0, 1477.0),
             "extra high": (1477.0, 1800.0)},
}
#: normalised name -> (file, display name, phase key)
_BUILTIN = {
    "ftp75": ("ftp75.csv", "FTP75", "ftp75"), "udds": ("udds.csv", "UDDS", "udds"),
    "ftp72": ("udds.csv", "UDDS", "udds"), "hwfet": ("hwfet.csv", "HWFET", "hwfet"),
    "wltc": ("wltc_3b.csv", "WLTC", "wltc"), "wltc3b": ("wltc_3b.csv", "WLTC", "wltc"),
    "wltcclass3b": ("wltc_3b.csv", "WLTC", "wltc"), "us06": ("us06.csv", "US06", "us06"),
    "nedcreference": ("nedc_reference.csv", "NEDC reference", "nedcreference"),
}


def _resolve_builtin(name: str) -> Path | None:
    entry = _BUILTIN.get(re.sub(r"[\s_\-]", "", name.lower()))
    return None if entry is None else _HERE / entry[0]


#: user cycle files read in this process: (path, options) -> (modification time and size, Cycle)
_FILE_CACHE: dict = {}
#: at most this many user files are kept (the oldest read is dropped first)
FILE_CACHE_SIZE = 32


def load_cycle(source, speed_unit: str | None = None, time_unit: str | None = None,
               max_gap: float | None = None) -> Cycle:
    """A shipped cycle by name (one of :data:`CYCLE_NAMES`, case and ``_``/``-``/spaces ignored;
    ``"FTP72"`` is the UDDS, ``"WLTC3b"`` the WLTC) or a CSV path.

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
    file, name, phase_key = _BUILTIN[key]
    cyc = read_cycle_csv(_HERE / file, name=name)
    phases = _PHASES.get(phase_key)
    if phases:
        cyc = Cycle(name=cyc.name, t=cyc.t, v=cyc.v, gear=cyc.gear, clutch=cyc.clutch,
                    phases=phases)
    return cyc
