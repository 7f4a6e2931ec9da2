"""The prepared run of a sweep: what every chunk needs besides the module, computed once.

The cycle is smoothed once (Y_d is computed once and reused by every chunk), the gear schedule
is computed once (once per value of the shift strategy's swept parameters), the tolerance band
and the cycle on the grid are computed once. The :class:`Context` holds no module and pickles,
so that worker processes get it once; the module goes to dask workers as its source text
(:class:`ModuleSource`).
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..cycles import Cycle, as_signal
from ..metrics import _weights, tolerance_band
from ..runtime import import_text
from ..simulation import (AUTO_DRIVER, DEFAULT_FORWARD_DRIVER, DEFAULT_INVERSE_DRIVER, CycleSettings, PIDDriver,
                          _driver, forward_driver, as_cycle, fuel_output, idle_flow_of, known_inputs, reference,
                          speed_output, time_grid)
from .space import ParamSpace, SweepError

#: the parameters the shift strategy reads (known_inputs' ratios and wheel radius)
SHIFT_PARAMETERS = ("r", "i[1]", "i[2]", "i[3]", "i[4]", "i[5]")


@dataclass(frozen=True)
class SweepSettings(CycleSettings):
    """How each row runs the cycle (:class:`mdlsim.stdlib.simulation.CycleSettings`: dt, t_end,
    gear, idle_flow, density), whether a shift strategy's schedule follows the swept ratios
    (``schedule="auto"``) or is computed once at the base parameters (``"fixed"``), and the metric
    columns to compute (``metrics``: names of :data:`.measures.METRICS`; None: all of them)."""

    schedule: str = "auto"
    metrics: tuple | None = None


@dataclass
class Context:
    """Everything a chunk run needs besides the module: computed once, picklable (no module)."""

    model: str
    mode: str
    cycle: Cycle
    driver_spec: str
    driver: object                      # forward: the PID driver bound to the cycle; inverse: None
    t: np.ndarray
    Y: dict | None                      # inverse: Y_d, computed once
    known: dict                         # the default known inputs (gear schedule)
    schedule_keys: tuple[str, ...]      # parameters the schedule depends on (swept ones)
    schedules: dict                     # key tuple -> known inputs, for schedule-dependent sweeps
    base: dict                          # fixed parameter values (over the model's defaults)
    speed: str
    fuel: str | None
    input_limits: dict                  # inputs' and states' (min, max), as run_cycle checks them
    inputs: tuple
    idle_flow: float
    density: float
    vc: np.ndarray                      # the unsmoothed cycle on the grid
    weights: np.ndarray
    band: tuple                         # (low, high) of the tolerance band on the grid
    options: dict = field(default_factory=dict)   # extra keyword arguments of simulate
    compiled: bool = False              # an inverse model on its compiled flavour (numba) for every row
    metrics: tuple | None = None        # the metric columns asked for (None: all)

    def known_for(self, key) -> dict:
        return self.schedules.get(key, self.known) if key is not None else self.known


def check_module(module, what: str = "sweep()") -> None:
    """``module`` must be a generated module (a TypeError that says what to pass otherwise)."""
    if isinstance(module, (str, Path)) or not hasattr(module, "PARAMETERS") or not hasattr(module, "simulate"):
        raise TypeError(f"{what} takes a generated module, not {module!r}: load it first, e.g. "
                        "mdlsim.compiler.pipeline.load('models/BasicPowertrainFlat.mdl', 'inverse')")


def prepare(module, cycle, driver, space: ParamSpace | None, settings: SweepSettings, options: dict) -> Context:
    """The context of a sweep (or an objective) of ``module`` over ``cycle`` with ``driver``."""
    if settings.schedule not in ("auto", "fixed"):
        raise SweepError(f"schedule must be 'auto' or 'fixed', not {settings.schedule!r}")
    cyc = as_cycle(cycle)
    t = time_grid(cyc, settings.dt, settings.t_end)
    base = dict(space.base) if space is not None else {}
    swept = space.names if space is not None else ()
    spec, Y, fwd_driver = _references(module, cyc, t, driver)
    params = dict(module.PARAMETERS)
    params.update(base)
    known = known_inputs(module, cyc, t, params, settings.gear)
    uses_strategy = "gear" in module.KNOWN and (settings.gear != "auto" or cyc.gear is None)
    keys = tuple(n for n in swept if n in SHIFT_PARAMETERS) if uses_strategy and settings.schedule == "auto" else ()
    tk, vk = as_signal(cyc)
    return Context(model=module.MODEL, mode=module.MODE, cycle=cyc,
                   driver_spec=spec if isinstance(spec, str) else repr(spec), driver=fwd_driver, t=t, Y=Y,
                   known=known, schedule_keys=keys, schedules={}, base=base, speed=speed_output(module),
                   fuel=fuel_output(module),
                   input_limits={**module.INPUT_LIMITS, **getattr(module, "STATE_LIMITS", {})},
                   inputs=tuple(module.INPUTS), idle_flow=float(idle_flow_of(module, settings)),
                   density=float(settings.density),
                   vc=np.interp(t, tk, vk), weights=_weights(t), band=tolerance_band(t, cyc), options=dict(options))


def _references(module, cyc: Cycle, t: np.ndarray, driver) -> tuple:
    """``(driver spec, Y_d, forward driver)``: an inverse run's smoothed reference, computed once,
    or a forward run's PID driver with the cycle as its reference."""
    if module.MODE == "inverse":
        spec = driver or DEFAULT_INVERSE_DRIVER
        return spec, reference(module, cyc, t, _driver(spec, "inverse")), None
    spec = driver or DEFAULT_FORWARD_DRIVER
    if isinstance(spec, str) and spec.strip().lower() == AUTO_DRIVER:    # derived once, at the base values
        return spec, None, forward_driver(module, cyc, spec)
    drv = _driver(spec, "forward")
    if isinstance(drv, PIDDriver):
        drv = drv.with_cycle(cyc)
        if drv.output not in module.OUTPUTS:
            drv = PIDDriver(**{**drv.__dict__, "output": speed_output(module)})
    return spec, None, drv


def schedule_for(module, ctx: Context, key: tuple) -> dict:
    """Known inputs for one combination of the shift strategy's swept parameters (cached)."""
    if key not in ctx.schedules:
        params = dict(module.PARAMETERS)
        params.update(ctx.base)
        params.update(dict(zip(ctx.schedule_keys, key)))
        ctx.schedules[key] = known_inputs(module, ctx.cycle, ctx.t, params, "shift")
    return ctx.schedules[key]


@dataclass(frozen=True)
class ModuleSource:
    """A generated module as worker processes import it: its source text (picklable), its name and
    the file it was read from. numba caches a module's compiled functions next to its file and
    records the module's name with them, so a worker imports the module under the client's name
    (a process can then load what another one cached); where the file holds other text, the
    worker imports the module without a file."""

    text: str
    name: str
    file: str | None = None

    @classmethod
    def of(cls, module) -> "ModuleSource":
        file = getattr(module, "__file__", None)
        if not file or not Path(file).is_file():
            raise SweepError("the dask backend sends the generated module's source to the workers: pass a "
                             "module loaded from a file (mdlsim.compiler.pipeline.load), not one made in memory")
        return cls(Path(file).read_text(encoding="utf-8"), module.__name__, str(file))

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.text.encode("utf-8")).hexdigest()

    def load(self):
        """The module, imported once per process."""
        key = self.sha256
        module = _LOADED.get(key)
        if module is None:
            file = Path(self.file) if self.file and _same_text(Path(self.file), self.text) else None
            module = import_text(self.text, self.name, file)
            _LOADED[key] = module
        return module


def _same_text(path: Path, text: str) -> bool:
    try:
        return path.read_text(encoding="utf-8") == text
    except OSError:
        return False


_LOADED: dict = {}     # in worker processes: sha256 of the source -> module
