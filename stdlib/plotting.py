"""Figures of simulation runs, like the thesis' Figures 7.1–7.12, built from the model.

:func:`plot_runs` draws, for one run or several overlaid (``{"forward (PID)": res1,
"inverse (a=5)": res2}``): with a drive cycle, the speed output against the cycle and its
tolerance band (±2 km/h, ±1 s; in km/h) and the deviation from the cycle; then one panel per
other output, input and state of the runs (or the ``variables`` asked for), each labelled with the
unit the model declares (``Result.units``, the generated module's ``UNITS``) and scaled to
readable numbers (an SI prefix, ``p_i [kPa]``, or a power of ten, ``A_eff [10⁻³ m²]``). A
variable without finite values in any run gets no panel. Legends sit to the right of the axes,
never over the data. ``window=(0, 200)`` restricts the time axis. :func:`plot_sweep` draws a
sweep's metric over one or two swept parameters with the feasible sets marked. :func:`save_figure`
writes PNG, SVG or PDF by the file's suffix.

Headless by default: figures are made with :class:`matplotlib.figure.Figure` and rendered by the
Agg canvas, never through ``pyplot``, so no window ever opens and a backend the user chose
interactively (``%matplotlib``, ``matplotlib.use``) is left alone. The returned Figure displays
inline in a notebook; to get a window, save it or redraw with pyplot yourself.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .cycles import as_signal
from .metrics import tolerance_band, unsolved_points
from .runtime.files import open_atomic

__all__ = ["plot_runs", "plot_sweep", "save_figure", "PlotStyle", "axis_unit", "pretty_unit"]

_SUFFIXES = {".png", ".svg", ".pdf"}
MS_TO_KMH = 3.6
#: the tolerance band of a drive cycle (the regulation's ±2 km/h, ±1 s)
BAND_KMH, BAND_S = 2.0, 1.0
#: units that take an SI prefix on their first factor (kPa, kN·m, mW); not kg (grams) or K
_PREFIXABLE = {"Pa", "N", "W", "J", "V", "A", "Hz", "m", "s", "Ohm", "bar", "g"}
GRAMS_PER_KG = 1000.0
_PREFIXES = {-4: "p", -3: "n", -2: "µ", -1: "m", 1: "k", 2: "M", 3: "G", 4: "T"}
_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")
PANEL_HEIGHT, FIGURE_WIDTH = 2.0, 10.0
#: the powers of ten of the scales (10³ᵏ), and the magnitudes drawn unscaled (they read well)
ENG_STEP = 3
#: an array's elements share one panel, coloured along the array; up to this many are each named
#: in its legend (more: the first and the last)
MAX_NAMED_ELEMENTS = 8
_ELEMENT = re.compile(r"^(.+?)\[[^\]]+\]$")
READABLE = (1e-2, 1e4)


def pretty_unit(unit: str | None) -> str:
    """A Modelica unit string as printed: ``m2`` → ``m²``, ``N.m`` → ``N·m``, ``m/s2`` → ``m/s²``,
    ``1`` → ``–`` (dimensionless)."""
    if not unit:
        return ""
    if unit.strip() == "1":
        return "–"
    text = re.sub(r"([A-Za-z)])(-?\d+)", lambda m: m.group(1) + m.group(2).translate(_SUPERSCRIPT), unit)
    return text.replace(".", "·")


def axis_unit(unit: str | None, peak: float) -> tuple[float, str]:
    """``(factor, label)``: the values times ``factor`` are in the unit ``label``. A largest
    magnitude ``peak`` in :data:`READABLE` stays as it is; another is scaled to read between 1
    and 1000: by an SI prefix where the unit's first factor takes one (``Pa`` → ``kPa``), else by
    a power of ten (``m2`` → ``10⁻⁶ m²``)."""
    shown = pretty_unit(unit)
    if not (np.isfinite(peak) and peak > 0) or READABLE[0] <= peak < READABLE[1]:
        return 1.0, shown
    if (unit or "").startswith("kg") and not re.match(r"kg\d", unit) and peak < 1:
        factor, label = axis_unit("g" + unit[2:], peak * GRAMS_PER_KG)       # kg/s -> g/s, mg/s
        return factor * GRAMS_PER_KG, label
    k = max(-4, min(4, math.floor(math.log10(peak) / ENG_STEP)))
    if k == 0:
        return 1.0, shown
    factor = 10.0 ** (-ENG_STEP * k)
    first = re.split(r"[./()]", unit or "", maxsplit=1)[0]
    if first in _PREFIXABLE and k in _PREFIXES and not re.search(r"\d", first):
        return factor, _PREFIXES[k] + shown
    power = f"10{str(ENG_STEP * k).translate(_SUPERSCRIPT)}"
    return factor, f"{power} {shown}" if shown and shown != "–" else power


def _runs(runs) -> dict:
    if isinstance(runs, dict):
        return dict(runs)
    return {getattr(runs, "mode", "") or "run": runs}


def _mask(t, window):
    if window is None:
        return np.ones(np.shape(t), dtype=bool)
    lo, hi = window
    return (t >= lo) & (t <= hi)


def _values(res, name: str):
    """The variable ``name`` of ``res`` as a 1-D float array, or None where it has none."""
    try:
        v = np.asarray(res[name], dtype=float)
    except (KeyError, TypeError, ValueError):
        return None
    return v if v.shape == np.shape(res.t) else None


def _legend(ax) -> None:
    """The legend right of the axes (never over the data), where there is something to name."""
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small",
                  borderaxespad=0.0)


@dataclass(frozen=True)
class PlotStyle:
    """The labels of a figure: the speed output the cycle is for (None: ``v`` where the runs
    have it, else their first output), units by variable name over the runs' own, the title."""

    speed: str | None = None
    units: dict | None = None
    title: str | None = None


def _speed_name(runs: dict, speed: str | None) -> str | None:
    if speed is not None:
        return speed
    first = next(iter(runs.values()))
    if "v" in tuple(first.outputs) + tuple(first.states):
        return "v"
    return first.outputs[0] if first.outputs else None


def _variables(runs: dict, skip: set) -> list[str]:
    """The outputs, then the inputs, then the states of the runs, each once, without ``skip``."""
    names: list[str] = []
    for group in ("outputs", "inputs", "states"):
        for res in runs.values():
            for name in getattr(res, group):
                if name not in skip and name not in names:
                    names.append(name)
    return names


def _drawable(runs: dict, name: str, window) -> bool:
    for res in runs.values():
        v = _values(res, name)
        if v is not None and np.any(np.isfinite(v[_mask(np.asarray(res.t), window)])):
            return True
    return False


def plot_runs(runs, cycle=None, variables=None, window=None, path=None, **style) -> Figure:
    """Figure of one or several runs over time (Figs. 7.1–7.12).

    ``runs``: a Result or ``{label: Result}``; ``cycle``: the drive cycle the speed output
    follows (its panel and the deviation panel come first); ``variables``: the variables to draw
    in their own panels (default: the outputs, inputs and states of the runs, the speed aside);
    ``window``: ``(t0, t1)``; ``path``: save there too (``.png``, ``.svg`` or ``.pdf``);
    ``style``: :class:`PlotStyle`'s speed, units, title.
    """
    style = PlotStyle(**style)
    runs = _runs(runs)
    if not runs:
        raise ValueError("plot_runs: no runs to plot")
    units: dict = {}
    for res in runs.values():
        units.update(getattr(res, "units", None) or {})
    units.update(style.units or {})
    speed = _speed_name(runs, style.speed)
    with_cycle = cycle is not None and speed is not None and _drawable(runs, speed, window)
    if variables is None:
        variables = _variables(runs, {speed} if with_cycle else set())
    variables = [n for n in variables if _drawable(runs, n, window)]
    panels_of = array_panels(variables)
    panels = 2 * with_cycle + len(panels_of)
    if panels == 0:
        raise ValueError("plot_runs: the runs have no variable with finite values to plot")
    fig = Figure(figsize=(FIGURE_WIDTH, PANEL_HEIGHT * panels + 0.8), layout="constrained")
    FigureCanvasAgg(fig)
    axes = list(np.atleast_1d(fig.subplots(panels, 1, sharex=True, squeeze=False)[:, 0]))
    if with_cycle:
        _speed_panel(axes.pop(0), runs, cycle, speed, window)
        _deviation_panel(axes.pop(0), runs, cycle, speed, window)
    for (name, elements), ax in zip(panels_of, axes):
        _curves(ax, runs, name, elements, (units.get(elements[0]) or units.get(name), window))
    _shade_unsolved(fig.axes, runs)
    last = fig.axes[-1]
    last.set_xlabel("time [s]")
    if window is not None:
        last.set_xlim(*window)
    if style.title:
        fig.suptitle(style.title)
    if path is not None:
        save_figure(fig, path)
    return fig


def _shade_unsolved(axes, runs: dict) -> None:
    """The stretches where an inverse run has no solution (its inputs held there), shaded on
    every panel."""
    for res in runs.values():
        unsolved = unsolved_points(res)
        if unsolved is None or unsolved.ndim != 1 or not unsolved.any():
            continue
        t = np.asarray(res.t)
        edges = np.diff(np.concatenate([[0], unsolved.astype(np.int8), [0]]))
        for a, b in zip(np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0]):
            for k, ax in enumerate(axes):
                ax.axvspan(t[a], t[b - 1], color="tab:red", alpha=0.2, lw=0,
                           label="no solution (inputs held)" if k == 0 and a == np.argmax(unsolved) else None)
    if axes:
        _legend(axes[0])


def _cycle_on(cycle, window):
    tk, vk = as_signal(cycle)
    if window is not None:
        tt = np.unique(np.concatenate([tk[_mask(tk, window)], window]))
        tk, vk = tt, np.interp(tt, tk, vk)
    return tk, vk


def _speed_panel(ax, runs: dict, cycle, speed: str, window) -> None:
    """The cycle (thick), its tolerance band (shaded) and each run's speed, in km/h."""
    tk, vk = _cycle_on(cycle, window)
    tb = np.linspace(tk[0], tk[-1], max(2, int((tk[-1] - tk[0]) / 0.1) + 1))
    lo, hi = tolerance_band(tb, cycle, BAND_KMH, BAND_S)
    ax.fill_between(tb, lo * MS_TO_KMH, hi * MS_TO_KMH, color="0.85", lw=0,
                    label=f"tolerance band ±{BAND_KMH:g} km/h, ±{BAND_S:g} s")
    ax.plot(tk, vk * MS_TO_KMH, color="0.45", lw=2.0, label=f"cycle {getattr(cycle, 'name', '')}".strip())
    for label, res in runs.items():
        v = _values(res, speed)
        if v is None:
            continue
        t = np.asarray(res.t)
        m = _mask(t, window)
        ax.plot(t[m], v[m] * MS_TO_KMH, lw=1.0, label=label)
    ax.set_ylabel(f"{speed} [km/h]")
    _legend(ax)


def _deviation_panel(ax, runs: dict, cycle, speed: str, window) -> None:
    """v − v_c of each run (km/h) with the ±2 km/h limits of the band."""
    tk, vk = as_signal(cycle)
    for label, res in runs.items():
        v = _values(res, speed)
        if v is None:
            continue
        t = np.asarray(res.t)
        m = _mask(t, window)
        ax.plot(t[m], ((v - np.interp(t, tk, vk)) * MS_TO_KMH)[m], lw=1.0, label=label)
    ax.axhline(BAND_KMH, color="0.5", ls="--", lw=0.8, label=f"±{BAND_KMH:g} km/h (the band's speed limits)")
    ax.axhline(-BAND_KMH, color="0.5", ls="--", lw=0.8)
    ax.set_ylabel(f"{speed} − v_c [km/h]")
    _legend(ax)


def array_panels(names) -> list[tuple[str, list[str]]]:
    """The panels for ``names``: ``(title, variables)``, one per scalar variable and one per array
    (``T`` for ``T[1]`` .. ``T[n]``, its elements in order); an array of one element keeps its name."""
    panels: list[tuple[str, list[str]]] = []
    index: dict[str, int] = {}
    for n in names:
        m = _ELEMENT.match(n)
        if m is None:
            panels.append((n, [n]))
        elif m.group(1) in index:
            panels[index[m.group(1)]][1].append(n)
        else:
            index[m.group(1)] = len(panels)
            panels.append((m.group(1), [n]))
    return [(els[0], els) if len(els) == 1 else (title, els) for title, els in panels]


def _line_label(run: str, element: str, k: int, n: int, n_runs: int) -> str:
    """An array element's legend entry (matplotlib leaves out labels starting with '_')."""
    if n == 1:
        return run
    if n > MAX_NAMED_ELEMENTS and k not in (0, n - 1):
        return "_" + element
    return element if n_runs == 1 else f"{run}: {element}"


def _curves(ax, runs: dict, name: str, elements: list[str], unit_window: tuple) -> None:
    """The variable ``name`` (or the array's ``elements``) of each run that has it, in a readable
    scale of its unit; an array's elements coloured from its first to its last."""
    unit, window = unit_window
    series = []
    for label, res in runs.items():
        t = np.asarray(res.t)
        m = _mask(t, window)
        for k, element in enumerate(elements):
            v = _values(res, element)
            if v is not None:
                series.append((_line_label(label, element, k, len(elements), len(runs)), k, t[m], v[m]))
    peak = max((float(np.nanmax(np.abs(v))) for *_, v in series if np.any(np.isfinite(v))), default=0.0)
    factor, shown = axis_unit(unit, peak)
    colours = _element_colours(len(elements))
    for label, k, t, v in series:
        ax.plot(t, v * factor, lw=1.0, label=label, **({"color": colours[k]} if colours else {}))
    ax.set_ylabel(f"{name} [{shown}]" if shown else name)
    if len(runs) > 1 or len(elements) > 1:
        _legend(ax)


def _element_colours(n: int) -> list | None:
    """Colours along an array of ``n`` elements (viridis), None for a scalar (the default cycle)."""
    if n == 1:
        return None
    from matplotlib import colormaps
    return [colormaps["viridis"](k / (n - 1)) for k in range(n)]


def plot_sweep(result, metric: str = "fuel_l_per_100km", names=None, units=None, path=None,
               title: str | None = None) -> Figure:
    """The metric of a sweep (a :class:`~mdlsim.stdlib.sweep.SweepResult`) over one swept
    parameter (a curve, infeasible sets marked) or two (a filled contour map, infeasible sets
    crossed out, the best feasible set starred). ``names``: the one or two swept parameters
    (default: the sweep's, when it has one or two); ``units``: name → unit for the labels."""
    names = list(result.names if names is None else names)
    if len(names) not in (1, 2):
        raise ValueError(f"plot_sweep: one or two swept parameters, not {len(names)} ({', '.join(names)}); "
                         "name them with names=[...]")
    units = dict(units or {})
    z = np.asarray(result[metric], dtype=float)
    feasible = _feasible(result, len(z))
    fig = Figure(figsize=(7.5, 4.8), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    cols = [np.asarray(result[n], dtype=float) for n in names]
    if len(names) == 1:
        order = np.argsort(cols[0])
        x, zz, ok = cols[0][order], z[order], feasible[order]
        ax.plot(x, zz, "-", color="0.6", lw=1.0)
        ax.plot(x[ok], zz[ok], "o", color="C0", label="feasible (no infeasible stretch)")
        if np.any(~ok):
            ax.plot(x[~ok], zz[~ok], "x", color="C3", label="infeasible stretches")
        ax.set_ylabel(_metric_label(metric))
    else:
        _sweep_map(fig, ax, cols, z, feasible, metric)
        ax.set_ylabel(_param_label(names[1], units))
    ax.set_xlabel(_param_label(names[0], units))
    _legend(ax)
    if title:
        fig.suptitle(title)
    if path is not None:
        save_figure(fig, path)
    return fig


def _feasible(result, n: int) -> np.ndarray:
    """The sets without infeasible stretches (the sweep's ``feasible`` column)."""
    try:
        return np.asarray(result["feasible"], dtype=float) == 1
    except KeyError:
        return np.ones(n, dtype=bool)


def _sweep_map(fig, ax, cols, z, feasible, metric: str) -> None:
    x, y = cols
    finite = np.isfinite(z)
    if np.count_nonzero(finite) >= 3 and len(np.unique(x)) > 1 and len(np.unique(y)) > 1:
        cs = ax.tricontourf(x[finite], y[finite], z[finite], levels=12, cmap="viridis")
        fig.colorbar(cs, ax=ax, label=_metric_label(metric))
    ax.plot(x[feasible], y[feasible], ".", color="k", ms=3, label="feasible (no infeasible stretch)")
    if np.any(~feasible):
        ax.plot(x[~feasible], y[~feasible], "x", color="C3", label="infeasible stretches")
    ok = feasible & finite
    if np.any(ok):
        k = np.flatnonzero(ok)[np.argmin(z[ok])]
        ax.plot([x[k]], [y[k]], "*", color="w", mec="k", ms=14, label=f"best feasible: {z[k]:.4g}")


def _metric_label(metric: str) -> str:
    return {"fuel_l_per_100km": "fuel [l/100 km]", "distance_km": "distance [km]",
            "tracking_rms_kmh": "tracking RMS [km/h]", "tracking_max_kmh": "tracking max [km/h]",
            "outside_band_pct": "outside band [%]", "infeasible_s": "infeasible [s]"}.get(metric, metric)


def _param_label(name: str, units: dict) -> str:
    shown = pretty_unit(units.get(name))
    return f"{name} [{shown}]" if shown else name


def save_figure(fig: Figure, path) -> Path:
    """Write ``fig`` as PNG, SVG or PDF, chosen by the suffix of ``path``."""
    path = Path(path)
    if path.suffix.lower() not in _SUFFIXES:
        raise ValueError(f"cannot save a figure as {path.name!r}: use a .png, .svg or .pdf suffix")
    with open_atomic(path, binary=True) as fh:   # an interrupted save leaves the previous file whole
        fig.savefig(fh, format=path.suffix.lower().lstrip("."), dpi=120)
    return path
