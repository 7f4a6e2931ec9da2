"""Performance measures of a drive-cycle run (thesis chapter 5, Table 5.1).

- :func:`distance`: ∫ v dt (m), exact for piecewise-linear v (trapezoid), and in km.
- :func:`fuel_consumption`: l/100 km from a fuel mass-flow trace (kg/s), as in Table 5.1: the
  fuel is ∫ max(flow, idle_flow) dt, with the idle flow (default **0.15 g/s**) and the fuel
  density (default **0.745 kg/l**) as parameters, per distance driven.
- :func:`tracking_error`: v − v_c against the *unsmoothed* cycle: RMS and max, in m/s and km/h.
- :func:`tolerance_band` / :func:`time_outside_band`: the legal band (section 2.1.1, NEDC:
  ±2 km/h in speed and ±1 s in time): at t it is [min_{|s−t|≤1} v_c(s) − 2 km/h,
  max_{|s−t|≤1} v_c(s) + 2 km/h], computed exactly on the piecewise-linear cycle.
- :func:`infeasible_stretches`: where an input leaves its [min, max] (the vehicle cannot follow,
  or a brake would be needed), merged into stretches with times.
- :func:`summarize` → :class:`Summary`: the table the command line prints, and a dict for JSON.

Time-weighted measures (RMS, share of time) weight sample k by its share of the time axis,
(t[k+1] − t[k−1])/2 (half steps at the ends).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from operator import attrgetter
from typing import NamedTuple

import numpy as np
from scipy.ndimage import maximum_filter1d, minimum_filter1d

from .cycles import as_signal
from .runtime.feasibility import BETA_SINGULAR, PSI_UNSOLVABLE, limit_tolerance, signal_magnitude

__all__ = ["distance", "distance_km", "TrackingError", "fuel_consumption", "fuel_mass", "tracking_error",
           "tolerance_band", "time_outside_band", "infeasible_stretches", "Stretch", "summarize", "Summary",
           "IDLE_FLOW", "FUEL_DENSITY", "FuelModel", "CycleOnGrid", "on_grid"]

IDLE_FLOW = 0.15e-3  #: kg/s (0.15 g/s)
FUEL_DENSITY = 0.745  #: kg/l
KMH = 1.0 / 3.6
#: the most stretches a summary table lists one by one
MAX_LISTED = 20
#: the share of the time outside the tolerance band above which a run does not follow its cycle
OFF_CYCLE_SHARE = 0.05


def _weights(t: np.ndarray) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    if t.size < 2:
        return np.ones_like(t)
    d = np.diff(t)
    w = np.empty_like(t)
    w[0], w[-1] = d[0] / 2, d[-1] / 2
    w[1:-1] = (d[1:] + d[:-1]) / 2
    return w


def trapezoid_rows(f: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """∫ f dt of each row of ``f`` (rows, len(t)) by the trapezoidal rule, as sums weighted by its
    weights on t (``_weights``). The one reduction of the single runs' summaries and a sweep's
    batch metrics, row by row the same whatever the number of rows, so that a sweep row equals the
    run's summary to the bit (not a matrix product: BLAS sums in another order, and its threads
    cost more than such a product)."""
    return (f * weights).sum(axis=-1)


def distance(t, v) -> float:
    """Distance (m) driven at speed ``v`` (m/s) over times ``t``."""
    return float(trapezoid_rows(np.asarray(v, dtype=float)[None], _weights(t))[0])


def distance_km(t, v) -> float:
    return distance(t, v) / 1000.0


def fuel_mass(t, fuel_flow, idle_flow: float = IDLE_FLOW) -> float:
    """∫ max(fuel_flow, idle_flow) dt (kg); ``fuel_flow`` in kg/s."""
    flow = np.maximum(np.asarray(fuel_flow, dtype=float), idle_flow)
    return float(trapezoid_rows(flow[None], _weights(t))[0])


def fuel_consumption(t, fuel_flow, distance_m: float, idle_flow: float = IDLE_FLOW,
                     density: float = FUEL_DENSITY) -> float:
    """Fuel consumption in l/100 km (Table 5.1): ∫ max(flow, idle_flow) dt / density per distance.

    ``fuel_flow`` in kg/s, ``distance_m`` the distance driven (m), ``idle_flow`` in kg/s
    (default 0.15 g/s), ``density`` in kg/l (default 0.745).
    """
    if not distance_m > 0:
        raise ValueError(f"fuel consumption needs a positive distance, got {distance_m!r} m")
    litres = fuel_mass(t, fuel_flow, idle_flow) / density
    return litres / (distance_m / 1000.0) * 100.0


@dataclass
class TrackingError:
    rms: float  #: m/s
    max: float  #: m/s, largest |v − v_c|
    t_max: float  #: time of the largest deviation

    @property
    def rms_kmh(self) -> float:
        return self.rms * 3.6

    @property
    def max_kmh(self) -> float:
        return self.max * 3.6


def tracking_error(t, v, cycle) -> TrackingError:
    """Deviation of the simulated speed ``v`` (m/s) from the unsmoothed cycle."""
    t = np.asarray(t, dtype=float)
    tk, vk = as_signal(cycle)
    dev = np.asarray(v, dtype=float) - np.interp(t, tk, vk)
    w = _weights(t)
    k = int(np.argmax(np.abs(dev)))
    return TrackingError(rms=float(np.sqrt(np.sum(w * dev**2) / np.sum(w))),
                         max=float(abs(dev[k])), t_max=float(t[k]))


def _sparse_table(values: np.ndarray, op):
    table = [values]
    span = 1
    while 2 * span <= values.size:
        prev = table[-1]
        table.append(op(prev[:-span], prev[span:]))
        span *= 2
    return table


def _range_query(table, lo: np.ndarray, hi: np.ndarray, op, empty: float) -> np.ndarray:
    """op over values[lo:hi] for each (lo, hi) pair, vectorised (sparse table, O(1) a query)."""
    length = hi - lo
    out = np.full(lo.shape, empty)
    ok = length > 0
    if not np.any(ok):
        return out
    lev = np.zeros(lo.shape, dtype=int)
    lev[ok] = np.floor(np.log2(length[ok])).astype(int)
    for j in np.unique(lev[ok]):
        sel = ok & (lev == j)
        row = table[j]
        out[sel] = op(row[lo[sel]], row[hi[sel] - (1 << j)])
    return out


#: tolerance (in steps) of a uniform grid's steps, and of a breakpoint's or the window's place on it
LATTICE_RTOL = 1e-9


def _window_lattice(t: np.ndarray, tk: np.ndarray, dt: float):
    """``(h, M, lattice)`` where ``t`` is uniform of step ``h``, the window ``dt`` is ``M`` steps and
    every breakpoint of the cycle within ``dt`` of the grid lies on the grid's lattice (``lattice``:
    ``t`` extended by ``M`` steps on each side); None otherwise. There the cycle is linear
    between neighbouring lattice points, so its extremes over a window are at lattice points."""
    if t.size < 2:
        return None
    h = (t[-1] - t[0]) / (t.size - 1)
    if not h > 0 or np.max(np.abs(np.diff(t) - h)) > LATTICE_RTOL * h:
        return None
    M = int(round(dt / h))
    if M < 1 or abs(M * h - dt) > LATTICE_RTOL * h:
        return None
    near = tk[(tk > t[0] - dt - h) & (tk < t[-1] + dt + h)]
    pos = (near - t[0]) / h
    if near.size and np.max(np.abs(pos - np.rint(pos))) > LATTICE_RTOL:
        return None
    steps = h * np.arange(1, M + 1)
    return h, M, np.concatenate([t[0] - steps[::-1], t, t[-1] + steps])


def _window_extremes(t: np.ndarray, tk: np.ndarray, vk: np.ndarray, dt: float):
    """``(min, max)`` of the piecewise-linear signal (tk, vk) over [t − dt, t + dt] at each ``t``:
    on a uniform grid holding the breakpoints, a sliding-window minimum and maximum of the lattice
    values (O(N)); otherwise the window's ends and the breakpoints inside it (a sparse table)."""
    lattice = _window_lattice(t, tk, dt)
    if lattice is not None:
        _, M, grid = lattice
        vals = np.interp(grid, tk, vk)
        size = 2 * M + 1
        return (minimum_filter1d(vals, size, mode="nearest")[M:M + t.size],
                maximum_filter1d(vals, size, mode="nearest")[M:M + t.size])
    ends_lo, ends_hi = np.interp(t - dt, tk, vk), np.interp(t + dt, tk, vk)
    lo = np.searchsorted(tk, t - dt, side="left")
    hi = np.searchsorted(tk, t + dt, side="right")
    vmin = _range_query(_sparse_table(vk, np.minimum), lo, hi, np.minimum, np.inf)
    vmax = _range_query(_sparse_table(vk, np.maximum), lo, hi, np.maximum, -np.inf)
    return (np.minimum(np.minimum(ends_lo, ends_hi), vmin), np.maximum(np.maximum(ends_lo, ends_hi), vmax))


def tolerance_band(t, cycle, dv_kmh: float = 2.0, dt: float = 1.0):
    """Lower and upper edge (m/s) of the tolerance band at times ``t``:
    [min_{|s−t|≤dt} v_c(s) − dv, max_{|s−t|≤dt} v_c(s) + dv] (exact for piecewise-linear v_c)."""
    t = np.asarray(t, dtype=float)
    tk, vk = as_signal(cycle)
    vmin, vmax = _window_extremes(t, tk, vk, float(dt))
    return vmin - dv_kmh * KMH, vmax + dv_kmh * KMH


def time_outside_band(t, v, cycle, dv_kmh: float = 2.0, dt: float = 1.0) -> float:
    """Share (0–1) of the time the speed ``v`` (m/s) is outside the tolerance band."""
    low, high = tolerance_band(t, cycle, dv_kmh, dt)
    v = np.asarray(v, dtype=float)
    out = (v < low) | (v > high)
    w = _weights(np.asarray(t, dtype=float))
    return float(np.sum(w * out) / np.sum(w))


@dataclass
class Stretch:
    """An interval where an input is beyond a limit (sample times of the first and last sample)."""

    t_start: float
    t_end: float
    input: str
    kind: str  # "above max" | "below min"
    worst: float  # the largest (above max) or smallest (below min) value in the stretch

    limit: float | None = None
    #: what the limit is, in the model's words (a component's margin variable: its description)
    why: str = ""

    def describe(self) -> str:
        if self.why:
            return (f"{self.input} below 0 from {self.t_start:.2f} s to {self.t_end:.2f} s "
                    f"(worst {self.worst:.4g}): {self.why}")
        limit = f" {self.limit:g}" if self.limit is not None else ""
        if self.kind.startswith("held"):
            why = "a brake would be needed" if self.kind == "held at min" else "the vehicle cannot follow"
            return (f"{self.input} {self.kind}{limit} from {self.t_start:.2f} s to {self.t_end:.2f} s while "
                    f"the speed is off the cycle by up to {self.worst * 3.6:+.1f} km/h: {why}")
        return (f"{self.input} {self.kind}{limit} from {self.t_start:.2f} s to {self.t_end:.2f} s "
                f"(worst {self.worst:.4g})")


def _runs(mask: np.ndarray):
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0]


def saturated_stretches(t, u, name: str, deviation, limits=(None, None), band: float = 2.0 / 3.6,
                        min_duration: float = 1.0) -> list[Stretch]:
    """Forward runs: stretches where the driver holds ``u`` at a limit and the vehicle still leaves the
    speed band — at the lower limit while too fast (a brake would be needed), at the upper limit while
    too slow (the vehicle cannot follow). ``deviation`` is v − v_cycle; ``limits``: (min, max) of
    ``u``, None where there is none."""
    lo, hi = limits
    t = np.asarray(t, dtype=float)
    u = np.asarray(u, dtype=float)
    dev = np.asarray(deviation, dtype=float)
    out: list[Stretch] = []
    for limit, kind, at, off in ((lo, "held at min", lambda: u <= lo + 1e-12 * max(1.0, abs(lo)), dev > band),
                                 (hi, "held at max", lambda: u >= hi - 1e-12 * max(1.0, abs(hi)), dev < -band)):
        if limit is None:
            continue
        starts, stops = _runs(at() & off)
        for a, b in zip(starts, stops):
            if t[b - 1] - t[a] < min_duration:
                continue
            worst = float(np.max(dev[a:b]) if kind == "held at min" else np.min(dev[a:b]))
            out.append(Stretch(float(t[a]), float(t[b - 1]), name, kind, worst, float(limit)))
    return out


def infeasible_stretches(t, u, name: str, lo=None, hi=None) -> list[Stretch]:
    """Stretches of consecutive samples where ``u`` is above ``hi`` or below ``lo`` (None: no limit),
    by more than rounding (``limit_tolerance``), in the order of their start."""
    t = np.asarray(t, dtype=float)
    u = np.asarray(u, dtype=float)
    mag = signal_magnitude(u)
    found: list[Stretch] = []
    kinds = 0
    for limit, kind in ((hi, "above max"), (lo, "below min")):
        if limit is None:
            continue
        if kind == "above max":
            mask = u > hi + limit_tolerance(u, hi, magnitude=mag)
        else:
            mask = u < lo - limit_tolerance(u, lo, magnitude=mag)
        # where the mask changes, with False before and after the run: a stretch's start, then its end
        padded = np.concatenate(([False], mask, [False]))
        edges = np.flatnonzero(padded[1:] != padded[:-1])
        if edges.size == 0:
            continue
        kinds += 1
        starts, stops = edges[0::2], edges[1::2]  # (stops exclusive)
        # reduceat runs from one start to the next: mask the samples between stretches out
        if kind == "above max":
            seg_worst = np.maximum.reduceat(np.where(mask, u, -np.inf), starts)
        else:
            seg_worst = np.minimum.reduceat(np.where(mask, u, np.inf), starts)
        lim = float(limit)
        found.extend([Stretch(a, b, name, kind, wv, lim)
                      for a, b, wv in zip(t[starts].tolist(), t[stops - 1].tolist(), seg_worst.tolist())])
    if kinds > 1:                      # (one kind's stretches are in order already; the sort is stable)
        found.sort(key=_start)
    return found


_start = attrgetter("t_start")


@dataclass
class Summary:
    """What a run's summary table says; :meth:`table` renders it, :meth:`to_dict` for JSON."""

    model: str = ""
    mode: str = ""
    cycle: str = ""
    driver: str = ""
    distance_m: float = 0.0
    cycle_distance_m: float = 0.0
    fuel_l_per_100km: float | None = None
    idle_flow: float = IDLE_FLOW
    density: float = FUEL_DENSITY
    tracking_rms: float | None = None
    tracking_max: float | None = None
    tracking_t_max: float | None = None
    outside_band: float | None = None
    stretches: list = field(default_factory=list)
    #: inverse runs: the stretches where the inverse has no solution (``runtime.feasibility``)
    #: and the number of such points, and the share of the run's time they cover
    infeasible: list = field(default_factory=list)
    infeasible_points: int = 0
    infeasible_fraction: float = 0.0
    wall_time: float | None = None
    steps: int | None = None
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        d = {k: getattr(self, k) for k in (
            "model", "mode", "cycle", "driver", "distance_m", "cycle_distance_m",
            "fuel_l_per_100km", "idle_flow", "density", "tracking_rms", "tracking_max",
            "tracking_t_max", "outside_band", "wall_time", "steps")}
        d["distance_km"] = self.distance_m / 1000.0
        d["stretches"] = [vars(s).copy() for s in self.stretches]
        d["infeasible"] = [s._asdict() for s in self.infeasible]
        d["infeasible_points"] = self.infeasible_points
        d["infeasible_fraction"] = self.infeasible_fraction
        d.update(self.extra)
        return d

    def follows_cycle(self) -> bool:
        """Whether the run keeps to the cycle: inside its tolerance band but for at most
        :data:`OFF_CYCLE_SHARE` of the time (a run without a band measure counts as following)."""
        return self.outside_band is None or self.outside_band <= OFF_CYCLE_SHARE

    def off_cycle(self) -> str:
        """How far off the cycle the run is, in words."""
        worst = "" if self.tracking_max is None else \
            f", up to {self.tracking_max * 3.6:.1f} km/h off at {self.tracking_t_max:.0f} s"
        share = 0.0 if self.outside_band is None else 100 * self.outside_band
        return f"outside the ±2 km/h, ±1 s band {share:.1f} % of the time{worst}"

    def table(self) -> str:
        rows: list[tuple[str, str]] = []
        if self.model:
            rows.append(("model", f"{self.model} ({self.mode})" if self.mode else self.model))
        if self.cycle:
            rows.append(("cycle", self.cycle))
        if self.driver:
            rows.append(("driver", self.driver))
        rows.append(("distance", f"{self.distance_m / 1000:.3f} km (cycle {self.cycle_distance_m / 1000:.3f} km)"))
        if self.fuel_l_per_100km is not None:
            rows.append(("fuel", f"{self.fuel_l_per_100km:.3f} l/100 km (idle flow "
                                 f"{self.idle_flow * 1e3:g} g/s, density {self.density:g} kg/l)"))
        if self.tracking_rms is not None:
            rows.append(("tracking error RMS", f"{self.tracking_rms:.4f} m/s ({self.tracking_rms * 3.6:.3f} km/h)"))
            rows.append(("tracking error max", f"{self.tracking_max:.4f} m/s ({self.tracking_max * 3.6:.3f} km/h)"
                                               f" at {self.tracking_t_max:.2f} s"))
        if self.outside_band is not None:
            rows.append(("outside ±2 km/h, ±1 s", f"{100 * self.outside_band:.2f} % of the time"))
        if not self.follows_cycle():
            why = ("where the stretches below hold an input at a limit, the vehicle cannot follow"
                   if self.stretches else "no input is at a limit: the driver does not keep up (give its gains?)")
            rows.append(("warning", f"the run does not follow the cycle: {self.off_cycle()}; {why}"))
        for key, val in self.extra.items():
            rows.append((key, str(val)))
        rows += self._infeasible_rows()
        if self.stretches:
            rows.append(("infeasible stretches", f"{len(self.stretches)} (a variable beyond its min/max: the "
                                                 "vehicle cannot follow there, or a brake would be needed)"))
            for s in self.stretches[:MAX_LISTED]:
                rows.append(("", s.describe()))
            if len(self.stretches) > MAX_LISTED:
                rows.append(("", f"... and {len(self.stretches) - MAX_LISTED} more"))
        else:
            rows.append(("infeasible stretches", "none"))
        if self.wall_time is not None:
            rows.append(("wall time", f"{self.wall_time:.3f} s"))
        if self.steps is not None:
            rows.append(("steps", f"{self.steps}"))
        width = max(len(k) for k, _ in rows)
        return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)

    def _infeasible_rows(self) -> list[tuple[str, str]]:
        if not self.infeasible_points:
            return []
        rows = [("inverse infeasible", f"{self.infeasible_points} points ({100 * self.infeasible_fraction:.2f} % "
                                       f"of the time) in {len(self.infeasible)} stretches: the inputs there are "
                                       "held at their last feasible values")]
        for s in self.infeasible[:MAX_LISTED]:
            rows.append(("", s.describe()))
        if len(self.infeasible) > MAX_LISTED:
            rows.append(("", f"... and {len(self.infeasible) - MAX_LISTED} more"))
        return rows

    def __str__(self) -> str:
        return self.table()


class FuelModel(NamedTuple):
    """How fuel is counted (Table 5.1): the flow is at least ``idle_flow`` (kg/s), the fuel's
    ``density`` in kg/l."""

    idle_flow: float = IDLE_FLOW
    density: float = FUEL_DENSITY


class CycleOnGrid(NamedTuple):
    """What a summary measures a run against, from the cycle and the grid alone (computed once
    per cycle and grid by run_cycle): the ``cycle``, the grid ``t``, the unsmoothed cycle on it
    ``vc``, the time weights of the samples and their sum, the tolerance band's (low, high)
    edges and the cycle's distance (m)."""

    cycle: object
    t: np.ndarray
    vc: np.ndarray
    weights: np.ndarray
    band: tuple
    cycle_distance_m: float
    total_weight: float


def on_grid(t, cycle) -> CycleOnGrid:
    """The :class:`CycleOnGrid` of ``cycle`` on the times ``t``."""
    t = np.asarray(t, dtype=float)
    tk, vk = as_signal(cycle)
    weights = _weights(t)
    return CycleOnGrid(cycle=cycle, t=t, vc=np.interp(t, tk, vk), weights=weights, band=tolerance_band(t, cycle),
                       cycle_distance_m=cycle_distance(tk, vk, (t[0], t[-1])), total_weight=float(weights.sum()))


def cycle_distance(tk: np.ndarray, vk: np.ndarray, span: tuple) -> float:
    """The distance (m) of the cycle's speed ``vk`` (m/s, linear between its times ``tk``) over
    ``span`` = (t0, t1): the part of the cycle a run over that span is asked to drive."""
    t0, t1 = float(span[0]), float(span[1])
    inside = (tk > t0) & (tk < t1)
    ts = np.concatenate(([t0], tk[inside], [t1]))
    vs = np.interp(ts, tk, vk)
    return float(np.sum(0.5 * (vs[1:] + vs[:-1]) * np.diff(ts)))


def _same_grid(grid: CycleOnGrid, t: np.ndarray) -> bool:
    return grid.t is t or (grid.t.shape == t.shape and np.array_equal(grid.t, t))


def summarize(result, cycle, speed: str = "v", fuel_flow: str | None = None,
              input_limits: dict | None = None, fuel: FuelModel = FuelModel(), driver: str = "") -> Summary:
    """Summary of a :class:`~mdlsim.stdlib.runtime.Result` against its (unsmoothed) cycle.

    ``speed``: the variable holding the vehicle speed (m/s); ``fuel_flow``: the variable holding the
    fuel mass flow (kg/s), if any, counted by ``fuel``; ``input_limits``: input name → (min or
    None, max or None) (e.g. the module's ``INPUT_LIMITS``); wall time and steps from
    ``result.stats``. ``cycle``: the cycle, or the cycle on the result's grid (:func:`on_grid`,
    which run_cycle keeps; on another grid, it is computed again here).
    """
    t = np.asarray(result.t, dtype=float)
    grid = cycle if isinstance(cycle, CycleOnGrid) else None
    if grid is not None:
        cycle = grid.cycle
    if grid is None or not _same_grid(grid, t):
        grid = on_grid(t, cycle)
    stats = dict(getattr(result, "stats", {}) or {})
    s = Summary(model=getattr(result, "model", ""), mode=getattr(result, "mode", ""),
                cycle=getattr(cycle, "name", ""), driver=driver, idle_flow=fuel.idle_flow, density=fuel.density,
                cycle_distance_m=grid.cycle_distance_m)
    v = _tracked(s, result, speed, grid)
    s.distance_m = float(trapezoid_rows(v[None], grid.weights)[0])
    if fuel_flow is not None:
        s.fuel_l_per_100km = _fuel_l_per_100km(result[fuel_flow], grid.weights, s.distance_m, fuel)
    deviation = v - grid.vc if getattr(result, "mode", "") == "forward" else None   # (forward runs' stretches)
    s.stretches = sorted(_stretches(result, t, deviation, input_limits or {}), key=_start)
    s.wall_time = stats.get("wall_time")
    s.steps = stats.get("steps")
    unsolved = unsolved_points(result)
    if unsolved is not None and unsolved.any():
        s.infeasible = list(stats.get("infeasible", ()))
        s.infeasible_points = int(np.count_nonzero(unsolved))
        s.infeasible_fraction = float(np.sum(grid.weights * unsolved) / grid.total_weight)
    return s


def _tracked(s: Summary, result, speed: str, grid: CycleOnGrid) -> np.ndarray:
    """The run's speed (the cycle's where the run has none), and into ``s`` the tracking error and
    the share of the time outside the band (as :func:`tracking_error`, :func:`time_outside_band`)."""
    try:
        v = np.asarray(result[speed], dtype=float)
    except KeyError:
        return grid.vc.copy()
    w, total = grid.weights, grid.total_weight
    dev = v - grid.vc
    k = int(np.abs(dev).argmax())
    s.tracking_rms = float(np.sqrt((w * dev**2).sum() / total))
    s.tracking_max, s.tracking_t_max = float(abs(dev[k])), float(grid.t[k])
    low, high = grid.band
    s.outside_band = float((w * ((v < low) | (v > high))).sum() / total)
    return v


def _fuel_l_per_100km(flow, weights: np.ndarray, distance_m: float, fuel: FuelModel) -> float:
    """:func:`fuel_consumption` with the grid's weights."""
    if not distance_m > 0:
        raise ValueError(f"fuel consumption needs a positive distance, got {distance_m!r} m")
    mass = float(trapezoid_rows(np.maximum(np.asarray(flow, dtype=float), fuel.idle_flow)[None], weights)[0])
    return mass / fuel.density / (distance_m / 1000.0) * 100.0


def unsolved_points(result) -> np.ndarray | None:
    """Where an inverse run has no solution (ψ⁻¹ or (3.9): the inputs are held there), per point;
    None for a run without a feasibility mask. (Inputs beyond their limits are the stretches.)"""
    reason = getattr(result, "infeasible_reason", None)
    if reason is None:
        return None
    return (reason == PSI_UNSOLVABLE) | (reason == BETA_SINGULAR)


def _stretches(result, t: np.ndarray, deviation: np.ndarray | None, input_limits: dict) -> list[Stretch]:
    """The infeasible stretches of every limited input or state; in forward runs also where the
    driver holds an input at a limit while the speed leaves the band (``deviation``: v - v_cycle,
    which only forward runs need)."""
    out: list[Stretch] = []
    for name, (lo, hi) in input_limits.items():
        try:
            u = result[name]
        except KeyError:
            continue
        out.extend(infeasible_stretches(t, u, name, lo, hi))
        if getattr(result, "mode", "") == "forward" and name in getattr(result, "inputs", ()):
            out.extend(saturated_stretches(t, u, name, deviation, (lo, hi)))
    return out
