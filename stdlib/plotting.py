"""Figures of drive-cycle runs, like the thesis' Figures 7.1–7.12.

:func:`plot_runs` draws, for one run or several overlaid (``{"forward (PID)": res1,
"inverse (a=5)": res2}``): the cycle and the simulated speed (km/h), the tracking deviation
v − v_c (km/h), then every input and every state against time, with units in the axis labels.
``window=(0, 200)`` restricts the time axis. :func:`save_figure` writes PNG, SVG or PDF by the
file's suffix.

Headless by default: figures are made with :class:`matplotlib.figure.Figure` and rendered by the
Agg canvas, never through ``pyplot``, so no window ever opens and a backend the user chose
interactively (``%matplotlib``, ``matplotlib.use``) is left alone. The returned Figure displays
inline in a notebook; to get a window, save it or redraw with pyplot yourself.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .cycles import as_signal
from .metrics import unsolved_points
from .runtime.files import open_atomic

__all__ = ["plot_runs", "plot_speed", "save_figure", "PlotStyle", "DEFAULT_UNITS"]

#: Units of the variable names used by the thesis' models (a name not here gets no unit).
DEFAULT_UNITS = {
    "v": "m/s", "p_i": "Pa", "p_im": "Pa", "p_em": "Pa", "p_e": "Pa", "p_a": "Pa",
    "A_eff": "m²", "A_egr": "m²", "u_egr": "m²", "A_vgt": "m²", "omega_t": "rad/s",
    "omega_e": "rad/s", "omega_w": "rad/s", "theta": "rad", "theta_ds": "rad", "x_egr": "–",
    "lambda": "–", "W_f": "kg/s", "m_f": "kg/s", "fuel_flow": "kg/s", "T_e": "N·m", "M_e": "N·m",
    "i": "–", "gear": "–", "F": "N",
}
_SUFFIXES = {".png", ".svg", ".pdf"}


def _runs(runs) -> dict:
    if isinstance(runs, dict):
        return dict(runs)
    return {getattr(runs, "mode", "") or "run": runs}


def _label(name: str, units: dict) -> str:
    unit = units.get(name)
    return f"{name} [{unit}]" if unit else name


def _mask(t, window):
    if window is None:
        return np.ones(np.shape(t), dtype=bool)
    lo, hi = window
    return (t >= lo) & (t <= hi)


def plot_speed(ax, runs, cycle=None, speed: str = "v", window=None) -> None:
    """Cycle (thick) and each run's speed on ``ax``, in km/h."""
    runs = _runs(runs)
    if cycle is not None:
        tk, vk = as_signal(cycle)
        if window is not None:
            tt = np.unique(np.concatenate([tk[_mask(tk, window)], window]))
            tk, vk = tt, np.interp(tt, tk, vk)
        ax.plot(tk, vk * 3.6, color="0.6", lw=2.5, label=f"cycle {getattr(cycle, 'name', '')}".strip())
    for label, res in runs.items():
        t = np.asarray(res.t)
        m = _mask(t, window)
        try:
            ax.plot(t[m], np.asarray(res[speed])[m] * 3.6, lw=1.0, label=label)
        except KeyError:
            continue
    ax.set_ylabel(f"{speed} [km/h]")
    ax.legend(loc="upper right", fontsize="small")


@dataclass(frozen=True)
class PlotStyle:
    """The labels of a figure: the speed variable, units by variable name (over
    :data:`DEFAULT_UNITS`), the title."""

    speed: str = "v"
    units: dict | None = None
    title: str | None = None


def plot_runs(runs, cycle=None, variables=None, window=None, path=None, **style) -> Figure:
    """Figure with speed, deviation, inputs and states of one or several runs (Figs. 7.1–7.12).

    ``runs``: a Result or ``{label: Result}``; ``variables``: the inputs/states to draw (default:
    all inputs, then all states other than the speed); ``window``: ``(t0, t1)``; ``path``: save
    there too (``.png``, ``.svg`` or ``.pdf``); ``style``: :class:`PlotStyle`'s speed, units,
    title.
    """
    style = PlotStyle(**style)
    runs = _runs(runs)
    if not runs:
        raise ValueError("plot_runs: no runs to plot")
    units = {**DEFAULT_UNITS, **(style.units or {})}
    speed = style.speed
    if variables is None:
        variables = []
        for res in runs.values():
            for name in tuple(res.inputs) + tuple(res.states):
                if name != speed and name not in variables:
                    variables.append(name)
    panels = 1 + (cycle is not None) + len(variables)
    fig = Figure(figsize=(9, 2.1 * panels + 0.6), layout="constrained")
    FigureCanvasAgg(fig)
    axes = list(np.atleast_1d(fig.subplots(panels, 1, sharex=True)))
    plot_speed(axes.pop(0), runs, cycle, speed, window)
    if cycle is not None:
        _deviation_panel(axes.pop(0), runs, cycle, speed, window)
    for name, ax in zip(variables, axes):
        _curves(ax, runs, name, window)
        ax.set_ylabel(_label(name, units))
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
        axes[0].legend(loc="upper right", fontsize="small")


def _deviation_panel(ax, runs: dict, cycle, speed: str, window) -> None:
    """v − v_c of each run (km/h) with the ±2 km/h band."""
    tk, vk = as_signal(cycle)
    for label, res in runs.items():
        t = np.asarray(res.t)
        m = _mask(t, window)
        try:
            dev = (np.asarray(res[speed]) - np.interp(t, tk, vk)) * 3.6
        except KeyError:
            continue
        ax.plot(t[m], dev[m], lw=1.0, label=label)
    ax.axhline(2.0, color="0.7", ls="--", lw=0.8)
    ax.axhline(-2.0, color="0.7", ls="--", lw=0.8)
    ax.set_ylabel(f"{speed} − v_c [km/h]")


def _curves(ax, runs: dict, name: str, window) -> None:
    """The variable ``name`` of each run that has it."""
    for label, res in runs.items():
        t = np.asarray(res.t)
        m = _mask(t, window)
        try:
            ax.plot(t[m], np.asarray(res[name])[m], lw=1.0, label=label)
        except KeyError:
            continue


def save_figure(fig: Figure, path) -> Path:
    """Write ``fig`` as PNG, SVG or PDF, chosen by the suffix of ``path``."""
    path = Path(path)
    if path.suffix.lower() not in _SUFFIXES:
        raise ValueError(f"cannot save a figure as {path.name!r}: use a .png, .svg or .pdf suffix")
    with open_atomic(path, binary=True) as fh:   # an interrupted save leaves the previous file whole
        fig.savefig(fh, format=path.suffix.lower().lstrip("."), dpi=120)
    return path
