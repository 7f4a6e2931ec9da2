"""Drive-cycle simulation of a generated module: the cycle, the driver, the run and its summary.

The command line (``mdlc simulate``), the sweeps and user scripts all go through
``run_cycle``::

    from mdlsim.compiler.pipeline import load
    from mdlsim.stdlib.simulation import run_cycle
    inv = load("models/BasicPowertrain.mdl", "inverse")
    run = run_cycle(inv, "NEDC", driver="smooth:a=2", p={"r": 0.45})
    print(run.summary.table())

Inverse runs smooth the cycle with an implicit driver (``smooth:a=...`` or ``lowpass:tau=...``)
into the prescribed speed and its derivatives up to the relative degree; forward runs close the
loop with a PID driver (``pid:kp=...,ki=...``), by default (``"auto"``) a PI driver whose gains
are derived from the model by the SIMC rule (:mod:`.tuning`). A model with a known input ``gear`` gets the
cycle's prescribed gear schedule, or a shift strategy's schedule where the cycle has none.
"""
from __future__ import annotations

import time as _time
from dataclasses import dataclass, field, fields, replace
from functools import lru_cache

import numpy as np

from . import electric
from .cycles import Cycle, CycleError, load_cycle
from .drivers import LowpassDriver, PIDDriver, SmoothDriver, parse_driver
from .metrics import FUEL_DENSITY, IDLE_FLOW, FuelModel, Stretch, Summary, summarize
from .oncycle import MAX_POINTS, prepared, time_grid  # noqa: F401  (MAX_POINTS: part of this module's names)
from .runtime import Result, simulate_forward
from .runtime.feasibility import margin_names
from .runtime.inverse_compiled import single_run_options
from .runtime.jit import compile_seconds
from .shifting import DEFAULT_RATIOS, ShiftStrategy
from .tuning import derived_driver

DEFAULT_INVERSE_DRIVER = "smooth:a=5"          # thesis section 7.1
#: the forward driver derived from the model (the SIMC rule on an identified integrator with delay)
AUTO_DRIVER = "auto"
DEFAULT_FORWARD_DRIVER = AUTO_DRIVER


@dataclass
class CycleRun:
    result: Result
    summary: Summary
    cycle: Cycle
    driver: str
    known: dict = field(default_factory=dict)


def speed_output(module) -> str:
    """The prescribed output that the cycle's speed is for: ``v``, or the only prescribed output."""
    if "v" in module.OUTPUTS:
        return "v"
    if len(module.OUTPUTS) == 1:
        return module.OUTPUTS[0]
    raise ValueError(f"a drive cycle prescribes one speed, but {module.MODEL} prescribes the outputs "
                     f"{module.OUTPUTS}; name the speed output 'v' or give a trajectory per output")


def fuel_output(module) -> str | None:
    for name in ("W_f", "m_dot_f", "fuel_flow"):
        if name in module.OUTPUTS + module.EXTRA_OUTPUTS:
            return name
    return None


def as_cycle(cycle) -> Cycle:
    return cycle if isinstance(cycle, Cycle) else load_cycle(cycle)


def known_inputs(module, cycle: Cycle, t: np.ndarray, p=None, gear: str = "auto", schedule=None,
                 prescribed=None) -> dict:
    """Known inputs from the cycle: the gear schedule (prescribed: ``prescribed()``, the cycle's
    gears on ``t``, by default computed here; or from a shift strategy's ``schedule(strategy)``:
    its gears on ``t``, by default computed here)."""
    w: dict = {}
    if "gear" in module.KNOWN:
        if gear == "auto" and cycle.gear is not None:
            values = prescribed() if prescribed is not None else cycle.gear_at(t)
        else:
            params = dict(module.PARAMETERS)
            params.update(p or {})
            ratios = tuple(_mean(params[f"i[{k}]"]) for k in range(1, 6)) \
                if all(f"i[{k}]" in params for k in range(1, 6)) else DEFAULT_RATIOS
            radius = _mean(params.get("r", 0.3))
            strategy = _strategy(ratios, radius)
            values = schedule(strategy) if schedule is not None else strategy.schedule(cycle)(t)
        lo, hi = module.KNOWN_LIMITS.get("gear", (None, None))
        values = np.asarray(values, dtype=float)
        if gear == "auto" and cycle.gear is not None:
            _check_prescribed_gears(module, cycle, lo, hi)
        elif hi is not None and values.max(initial=hi) > hi:
            values = np.minimum(values, hi)        # the strategy's six speeds on a five-speed box: 6th -> 5th
        w["gear"] = values
    return w


def _mean(value) -> float:
    """A parameter's value (the mean of a batch of them) as a float."""
    return float(value) if isinstance(value, (int, float)) else float(np.mean(value))


@lru_cache(maxsize=256)
def _strategy(ratios: tuple, radius: float) -> ShiftStrategy:
    """The default shift strategy for a gearbox's ratios and a wheel radius (checked once)."""
    return ShiftStrategy(ratios=ratios, wheel_radius=radius)


def _bound(value) -> str:
    return "-" if value is None else f"{value:g}"


def _check_prescribed_gears(module, cycle: Cycle, lo, hi) -> None:
    """A gear the cycle prescribes must be one the model's gearbox has: never clamped silently."""
    gears = cycle.gear
    bad = np.zeros(gears.shape, dtype=bool)
    if hi is not None:
        bad |= gears > hi
    if lo is not None:
        bad |= gears < lo
    if bad.any():
        k = int(np.argmax(bad))
        raise CycleError(f"cycle {cycle.name!r}: gear {int(gears[k])} at t = {cycle.t[k]:g} s, but "
                         f"{module.MODEL}'s gear has min {_bound(lo)} and max {_bound(hi)} (give the schedule of its "
                         "gearbox, or --gear shift for the shift strategy)")


@lru_cache(maxsize=64)
def _smoothing_driver(spec: str):
    """An inverse run's driver spec parsed (once: the smoothing drivers are frozen)."""
    return parse_driver(spec)


def _driver(spec, kind: str):
    if isinstance(spec, str):
        drv = _smoothing_driver(spec) if kind == "inverse" else parse_driver(spec)
    else:
        drv = spec
    if kind == "inverse" and not isinstance(drv, (SmoothDriver, LowpassDriver)):
        raise ValueError(f"an inverse run needs a smoothing driver (smooth:a=... or lowpass:tau=...), not {spec!r}")
    if kind == "forward" and not isinstance(drv, PIDDriver) and not hasattr(drv, "bind"):
        raise ValueError(f"a forward run needs a PID driver (pid:kp=...,ki=...), not {spec!r}")
    return drv


def reference(module, cycle: Cycle, t: np.ndarray, driver, on=None) -> dict:
    """Y_d for an inverse module: the smoothed speed and its derivatives up to the relative degree
    (``on``: the cycle on the grid ``t`` (:func:`.oncycle.prepared`), which keeps them)."""
    name = speed_output(module)
    r = module.RELATIVE_DEGREE[module.OUTPUTS.index(name)]
    return {name: driver.reference(cycle, t, r) if on is None else on.reference(driver, r)}


@dataclass(frozen=True)
class CycleSettings:
    """How a run covers its cycle: the grid step ``dt`` (s) up to ``t_end`` (None: the cycle's
    end), the gear (``"auto"``: the cycle's schedule where it has one, else the shift strategy's;
    ``"shift"``: the strategy's), and how fuel is counted: the idle flow (kg/s; None: 0 for a
    hybrid, whose engine stops, else :data:`.metrics.IDLE_FLOW`) and the density (kg/l)."""

    dt: float = 0.1
    t_end: float | None = None
    gear: str = "auto"
    idle_flow: float | None = None
    density: float = FUEL_DENSITY

    @classmethod
    def split(cls, options: dict) -> tuple:
        """``(settings, the other options)`` from keyword arguments: this class's fields, the rest."""
        names = _SETTING_NAMES.get(cls) or _SETTING_NAMES.setdefault(cls, frozenset(f.name for f in fields(cls)))
        rest = dict(options)
        return cls(**{k: rest.pop(k) for k in list(rest) if k in names}), rest


#: each settings class's field names (split() is called by every run)
_SETTING_NAMES: dict = {}


def run_cycle(module, cycle, driver=None, p=None, w: dict | None = None, Y: dict | None = None,
              **options) -> CycleRun:
    """Simulate ``module`` (forward or inverse) over a drive cycle and summarise the run.

    ``driver``: a spec or a driver (default: ``smooth:a=5`` inverse, the PID driver forward);
    ``p``: parameters; ``w``: known inputs over the cycle's (the gear schedule); ``Y``: the
    prescribed outputs instead of the smoothed cycle (inverse); ``options``: those of
    :class:`CycleSettings` (dt, t_end, gear, idle_flow, density), any other keyword goes to the
    module's simulate."""
    settings, options = CycleSettings.split(options)
    cyc = as_cycle(cycle)
    on = prepared(cyc, settings.dt, settings.t_end)
    t = on.t.copy()                # (the run's own grid: a result's arrays are the caller's to change)
    known = {} if w and set(module.KNOWN) <= set(w) else \
        known_inputs(module, cyc, t, p, settings.gear, schedule=on.schedule, prescribed=on.prescribed_gears)
    if w:
        known.update(w)
    started, compiled_before = _time.perf_counter(), compile_seconds()
    if module.MODE == "inverse":
        spec = driver or DEFAULT_INVERSE_DRIVER
        Yd = Y if Y is not None else reference(module, cyc, t, _driver(spec, "inverse"), on)
        result = module.simulate(t, Yd, p=p, w=known, **single_run_options(module, options))
    else:
        spec = driver or DEFAULT_FORWARD_DRIVER
        drv = forward_driver(module, cyc, spec, p, (t, known))
        if isinstance(spec, str) and spec.strip().lower() == AUTO_DRIVER:
            spec = f"auto (SIMC): {drv.spec()}"
        x0 = np.array(module.initial_state(p), dtype=float)
        name = speed_output(module)
        if name in module.STATES:
            x0[module.STATES.index(name)] = float(cyc.speed(t[0]))
        result = simulate_forward(module, t, drv, p=p, x0=options.pop("x0", x0), w=known, **options)
    # (numba's import and compiles are not the run's: the first run of a process would report
    # them as its wall time, and a speed-up against them)
    wall = _time.perf_counter() - started - (compile_seconds() - compiled_before)
    result.cycle = on.measures.vc.copy()
    desc = spec if isinstance(spec, str) else repr(spec)
    margins = margin_names(module) if module.MODE == "inverse" else ()
    # (the measures on the run's own grid, a copy of theirs: the summary need not compare the two)
    summary = summarize(result, on.measures._replace(t=t), speed=speed_output(module), fuel_flow=fuel_output(module),
                        input_limits={**module.INPUT_LIMITS, **getattr(module, "STATE_LIMITS", {}),
                                      **{n: (0.0, None) for n in margins}},
                        fuel=FuelModel(idle_flow_of(module, settings), settings.density), driver=desc)
    summary.stretches = [_explained(module, s) if s.input in margins else s for s in summary.stretches]
    summary.wall_time = wall
    if electric.is_electric(module):
        summary.extra.update(electric.summary_rows(module, result, summary.distance_m))
    return CycleRun(result, summary, cyc, desc, known)


def _explained(module, stretch: Stretch) -> Stretch:
    """A stretch where a component's margin variable is below 0, with the variable's description:
    what the limit is (the inverse run counts its points infeasible)."""
    why = getattr(module, "DESCRIPTIONS", {}).get(stretch.input, "") or "a component's limit"
    return replace(stretch, why=why)


def idle_flow_of(module, settings: CycleSettings) -> float:
    """The idle flow a run counts fuel with: the settings', else 0 for a hybrid (an electric model
    with a fuel flow: its engine stops), else :data:`.metrics.IDLE_FLOW`."""
    if settings.idle_flow is not None:
        return settings.idle_flow
    return 0.0 if electric.is_electric(module) else IDLE_FLOW


def forward_driver(module, cycle: Cycle, spec, p=None, known=None):
    """The forward driver of ``spec``: ``"auto"`` derives a PI driver from the model
    (:func:`.tuning.derived_driver`, with the known inputs ``known = (t, {name: values})`` held at
    each operating point); a PID driver gets the cycle as its reference and tracks the speed output."""
    if isinstance(spec, str) and spec.strip().lower() == AUTO_DRIVER:
        if known is None:
            t = time_grid(cycle, CycleSettings.dt)
            known = (t, known_inputs(module, cycle, t, p))
        t, values = known
        held = {n: (lambda tt, v=np.broadcast_to(np.asarray(v, dtype=float), t.shape): float(np.interp(tt, t, v)))
                for n, v in values.items()}
        return derived_driver(module, cycle, speed_output(module), p, held)
    drv = _driver(spec, "forward")
    if isinstance(drv, PIDDriver):
        drv = drv.with_cycle(cycle)
        if drv.output not in module.OUTPUTS:
            drv = PIDDriver(**{**drv.__dict__, "output": speed_output(module)})
    return drv


@dataclass(frozen=True)
class NonFinite:
    """The first NaN or infinite value of a run: the variable, its kind (state, input, output),
    the time and the value, the last finite value before it, and the equation that defines it
    (where the module gives one)."""

    name: str
    kind: str
    t: float
    value: float
    before: float | None
    equation: str = ""

    def message(self, run: str) -> str:
        prev = "" if self.before is None else f" (it was {self.before:.6g} one point before)"
        eq = f"; from the equation {self.equation}" if self.equation else ""
        return f"{run}: {self.kind} {self.name} is {self.value} at t = {self.t:g} s{prev}{eq}"


def first_nonfinite(result, module=None) -> NonFinite | None:
    """The earliest NaN or infinite value of the states, inputs and outputs of one run (None if
    every value is finite); ``module`` adds the defining equation of an output (``EQUATIONS``)."""
    found = None
    for fld, kind in (("x", "state"), ("u", "input"), ("y", "output")):
        if getattr(result, fld) is None:         # a model without outputs
            continue
        arr = np.asarray(getattr(result, fld), dtype=float)
        if arr.size == 0 or np.isfinite(arr).all():
            continue
        bad = ~np.isfinite(arr.reshape(arr.shape[0], -1, arr.shape[-1]))
        rows, _, cols = np.nonzero(bad)
        k = int(np.argmin(cols))
        if found is None or cols[k] < found[0]:
            found = (int(cols[k]), int(rows[k]), fld, kind)
    if found is None:
        return None
    col, row, fld, kind = found
    names = {"x": result.states, "u": result.inputs, "y": result.outputs}[fld]
    series = np.asarray(getattr(result, fld), dtype=float)[row].reshape(-1, result.t.size)
    lane = int(np.argmax(~np.isfinite(series[:, col])))
    before = float(series[lane, col - 1]) if col > 0 else None
    key = f"der({names[row]})" if kind == "state" else names[row]   # a state: the equation of its derivative
    equation = dict(getattr(module, "EQUATIONS", {}) or {}).get(key, "")
    return NonFinite(names[row], kind, float(result.t[col]), float(series[lane, col]), before, equation)
