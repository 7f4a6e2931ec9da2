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
loop with a PID driver (``pid:kp=...,ki=...``). A model with a known input ``gear`` gets the
cycle's prescribed gear schedule, or a shift strategy's schedule where the cycle has none.
"""
from __future__ import annotations

import time as _time
from dataclasses import dataclass, field, fields

import numpy as np

from .cycles import Cycle, load_cycle
from .drivers import LowpassDriver, PIDDriver, SmoothDriver, parse_driver
from .metrics import FUEL_DENSITY, IDLE_FLOW, FuelModel, Summary, summarize
from .runtime import Result, simulate_forward
from .shifting import DEFAULT_RATIOS, ShiftStrategy

DEFAULT_INVERSE_DRIVER = "smooth:a=5"          # thesis section 7.1
DEFAULT_FORWARD_DRIVER = "pid:kp=8e-5,ki=1e-6,kd=0"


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


def time_grid(cycle: Cycle, dt: float, t_end: float | None = None) -> np.ndarray:
    end = cycle.t[-1] if t_end is None else min(float(t_end), cycle.t[-1])
    n = int(round((end - cycle.t[0]) / dt))
    return cycle.t[0] + dt * np.arange(n + 1)


def known_inputs(module, cycle: Cycle, t: np.ndarray, p=None, gear: str = "auto") -> dict:
    """Known inputs from the cycle: the gear schedule (prescribed, or from a shift strategy)."""
    w: dict = {}
    if "gear" in module.KNOWN:
        if gear == "auto" and cycle.gear is not None:
            values = cycle.gear_at(t)
        else:
            params = dict(module.PARAMETERS)
            params.update(p or {})
            ratios = tuple(float(np.mean(params[f"i[{k}]"])) for k in range(1, 6)) \
                if all(f"i[{k}]" in params for k in range(1, 6)) else DEFAULT_RATIOS
            radius = float(np.mean(params.get("r", 0.3)))
            values = ShiftStrategy(ratios=ratios, wheel_radius=radius).schedule(cycle)(t)
        lo, hi = module.KNOWN_LIMITS.get("gear", (None, None))
        values = np.asarray(values, dtype=float)
        if hi is not None:
            values = np.minimum(values, hi)        # a six-speed schedule on a five-speed box: 6th -> 5th
        w["gear"] = values
    return w


def _driver(spec, kind: str):
    drv = parse_driver(spec) if isinstance(spec, str) else spec
    if kind == "inverse" and not isinstance(drv, (SmoothDriver, LowpassDriver)):
        raise ValueError(f"an inverse run needs a smoothing driver (smooth:a=... or lowpass:tau=...), not {spec!r}")
    if kind == "forward" and not isinstance(drv, PIDDriver) and not hasattr(drv, "bind"):
        raise ValueError(f"a forward run needs a PID driver (pid:kp=...,ki=...), not {spec!r}")
    return drv


def reference(module, cycle: Cycle, t: np.ndarray, driver) -> dict:
    """Y_d for an inverse module: the smoothed speed and its derivatives up to the relative degree."""
    name = speed_output(module)
    r = module.RELATIVE_DEGREE[module.OUTPUTS.index(name)]
    return {name: driver.reference(cycle, t, r)}


@dataclass(frozen=True)
class CycleSettings:
    """How a run covers its cycle: the grid step ``dt`` (s) up to ``t_end`` (None: the cycle's
    end), the gear (``"auto"``: the cycle's schedule where it has one, else the shift strategy's;
    ``"shift"``: the strategy's), and how fuel is counted: the idle flow (kg/s) and the density (kg/l)."""

    dt: float = 0.1
    t_end: float | None = None
    gear: str = "auto"
    idle_flow: float = IDLE_FLOW
    density: float = FUEL_DENSITY

    @classmethod
    def split(cls, options: dict) -> tuple:
        """``(settings, the other options)`` from keyword arguments: this class's fields, the rest."""
        names = {f.name for f in fields(cls)}
        rest = dict(options)
        return cls(**{k: rest.pop(k) for k in list(rest) if k in names}), rest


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
    t = time_grid(cyc, settings.dt, settings.t_end)
    known = known_inputs(module, cyc, t, p, settings.gear)
    if w:
        known.update(w)
    started = _time.perf_counter()
    if module.MODE == "inverse":
        spec = driver or DEFAULT_INVERSE_DRIVER
        Yd = Y if Y is not None else reference(module, cyc, t, _driver(spec, "inverse"))
        result = module.simulate(t, Yd, p=p, w=known, **options)
    else:
        spec = driver or DEFAULT_FORWARD_DRIVER
        drv = _forward_driver(module, cyc, spec)
        x0 = np.array(module.initial_state(p), dtype=float)
        name = speed_output(module)
        if name in module.STATES:
            x0[module.STATES.index(name)] = float(cyc.speed(t[0]))
        result = simulate_forward(module, t, drv, p=p, x0=options.pop("x0", x0), w=known, **options)
    wall = _time.perf_counter() - started
    result.cycle = cyc.speed(t)
    desc = spec if isinstance(spec, str) else repr(spec)
    summary = summarize(result, cyc, speed=speed_output(module), fuel_flow=fuel_output(module),
                        input_limits={**module.INPUT_LIMITS, **getattr(module, "STATE_LIMITS", {})},
                        fuel=FuelModel(settings.idle_flow, settings.density), driver=desc)
    summary.wall_time = wall
    return CycleRun(result, summary, cyc, desc, known)


def _forward_driver(module, cycle: Cycle, spec):
    """The forward driver of ``spec``: a PID driver gets the cycle as its reference and tracks the
    speed output."""
    drv = _driver(spec, "forward")
    if isinstance(drv, PIDDriver):
        drv = drv.with_cycle(cycle)
        if drv.output not in module.OUTPUTS:
            drv = PIDDriver(**{**drv.__dict__, "output": speed_output(module)})
    return drv
