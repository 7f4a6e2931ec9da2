"""A forward run as both integrators take it: the options, the prepared problem, the result.

``simulate_forward``'s arguments become a :class:`ForwardProblem`: the grid, the parameters, the
start state, the known inputs as signals, the input (a tabulated array, a callable u(t, x, y), or
a bound driver whose states are integrated with the plant's), the segments between changes of
held known inputs and kinks of the driver's reference, and the absolute tolerances. The scipy
and the compiled integrator each turn it into the states on the grid; :func:`forward_result`
makes the :class:`Result` from those.
"""
from __future__ import annotations

import os
import time as _time
from typing import Callable, NamedTuple

import numpy as np

from .calls import check_parameters
from .result import LazyVariables, Result, warn_not_finite
from .signals import TabulatedSignal, known_signals

#: the default absolute tolerance is rtol times this fraction of max(|x0|, NOMINAL)
ATOL_FRACTION = 1e-2
#: the smallest state scale of the default absolute tolerance
ATOL_FLOOR = 1e-12
#: CRAWL_STEPS consecutive steps that advance less than CRAWL_FRACTION of the run's span: the solver
#: crawls (at that rate the run needs more than CRAWL_STEPS / CRAWL_FRACTION = 10**6 steps), an error
CRAWL_STEPS = 20000
CRAWL_FRACTION = 0.02
#: the method that picks the compiled integrator where it applies, else LSODA
AUTO = "auto"
#: the environment variable that sets the default method (of the command line's --solver too)
SOLVER_VARIABLE = "MDLSIM_SOLVER"
#: scipy's solve_ivp methods by their lower-case names
SCIPY_BY_LOWER = {m.lower(): m for m in ("RK23", "RK45", "DOP853", "Radau", "BDF", "LSODA")}


def default_method() -> str:
    """The method of a forward run that names none: ``$MDLSIM_SOLVER`` (a scipy method in any
    case, ``compiled...`` or ``auto``), else ``auto``."""
    value = os.environ.get(SOLVER_VARIABLE, "").strip()
    if not value:
        return AUTO
    return SCIPY_BY_LOWER.get(value.lower(), value.lower())


class ForwardOptions(NamedTuple):
    """How ``simulate_forward`` integrates. ``method``: a scipy ``solve_ivp`` method (``"LSODA"``,
    ``"BDF"``, ``"Radau"``, ``"RK45"``, ...) or ``"compiled"`` (DOPRI5 switching to RODAS4 where
    stiff), ``"compiled:rodas4"``, ``"compiled:dopri5"``, or ``"auto"``: the compiled integrator
    wherever it can run the problem, else LSODA (``result.stats["method"]`` says why); not given
    or None: ``$MDLSIM_SOLVER``, else ``"auto"`` (:func:`default_method`); ``rtol``,
    ``atol`` (default: rtol·1e-2 of each state's scale, max(|x0|, NOMINAL)); ``max_step``;
    ``max_events`` (more is an error); ``progress(t)``, called as the run goes. The compiled
    integrator's own: ``first_step`` (None: estimated), ``event_tol`` (switching times, relative
    to max(1, |t|)), ``max_steps``,
    ``snap_to_samples`` (end steps on the grid samples, where tabulated inputs kink) and
    ``check_dense`` (h·ρ above which a RODAS4 step's interpolant is checked, and grid points
    inside the step computed by RODAS4 steps when it fails; ``math.inf``: never)."""

    method: str = AUTO
    rtol: float = 1e-6
    atol: object = None
    max_step: float | None = None
    max_events: int = 100000
    progress: Callable | None = None
    first_step: float | None = None
    event_tol: float = 1e-12
    max_steps: int = 10_000_000
    snap_to_samples: bool = True
    check_dense: float = 20.0

    @classmethod
    def of(cls, options: dict) -> "ForwardOptions":
        """From keyword arguments; an unknown name is a TypeError that lists the known ones."""
        unknown = sorted(set(options) - set(cls._fields))
        if unknown:
            raise TypeError(f"simulate_forward() got an unknown option {unknown[0]!r} "
                            f"(options: {', '.join(cls._fields)})")
        if options.get("method") is None:
            options = {**options, "method": default_method()}
        return cls(**options)

    @property
    def compiled(self) -> bool:
        """Whether the compiled integrator is asked for."""
        method = self.method
        return isinstance(method, str) and (method in ("compiled", AUTO) or method.startswith("compiled:"))


class ForwardProblem(NamedTuple):
    """One forward run, prepared (one parameter set). Exactly one of ``driver`` (a bound driver,
    ``bind(module)``'s result), ``u_func`` (u(t, x, y)) and ``U`` (the inputs tabulated on ``t``,
    (n_inputs, len(t))) is given; ``z_init`` holds the driver's start states (empty without)."""

    module: object
    t: np.ndarray
    p: object                           # the parameters as the user gave them (for initial_state)
    P: tuple                            # the module's parameter tuple
    x_init: np.ndarray
    z_init: np.ndarray
    signals: list[TabulatedSignal]      # the known inputs
    driver: object
    u_func: Callable | None
    U: np.ndarray | None
    cuts: np.ndarray                    # segment boundaries: held known inputs are constant in between
    atol: object                        # the absolute tolerance: scalar or vector as given, else the default vector
    options: ForwardOptions
    guess: dict                         # the Newton warm starts of this run

    @property
    def n_x(self) -> int:
        return self.x_init.shape[0]

    @property
    def n_z(self) -> int:
        return self.z_init.shape[0]


def prepare_forward(module, t: np.ndarray, u, p, x0, w, options: ForwardOptions) -> ForwardProblem:
    """The problem of one parameter set ``p`` on the grid ``t`` (checked by ``calls.check_grid``)."""
    signals = known_signals(module, t, w)
    driver, u_func, U = None, None, None
    if hasattr(u, "bind"):
        driver = u.bind(module)
        n_z = int(driver.n_states)
        z_init = np.asarray(driver.initial_state(), dtype=float).reshape(n_z)
    else:
        z_init = np.empty(0)
        if callable(u):
            u_func = u
        else:
            U = tabulated_inputs(module, t, u)
    P = module.parameters(p)
    check_parameters(module, P)
    x_init = _initial_states(module, t, p, x0, U, signals)
    return ForwardProblem(module=module, t=t, p=p, P=P, x_init=x_init, z_init=z_init,
                          signals=signals, driver=driver, u_func=u_func, U=U,
                          cuts=_segments(t, signals, driver, _noevent_instants(module, t, P)),
                          atol=_absolute_tolerance(module, x_init, z_init, options),
                          options=options, guess={})


def _initial_states(module, t: np.ndarray, p, x0, U: np.ndarray | None, signals: list) -> np.ndarray:
    """``x0`` as given, else the consistent initial state of the module (Modelica 8.6) at t0 with
    the known inputs at t0 and the inputs at t0 where they are tabulated (a driver's or a function's
    inputs depend on the states: the inputs' start values stand in for them)."""
    n_x = len(module.STATES)
    if x0 is not None:
        return np.asarray(x0, dtype=float).reshape(n_x)
    u0 = None if U is None or U.shape[0] == 0 else U[:, 0]
    w0 = [sig(t[0]) for sig in signals] if signals else None
    return np.asarray(module.initial_state(p, u=u0, w=w0, t=float(t[0])), dtype=float).reshape(n_x)


def tabulated_inputs(module, t: np.ndarray, u) -> np.ndarray:
    """The inputs (n_inputs, len(t)) from an array: one row per input (one row may be 1-D), a
    value per input (held), or nothing for a model without inputs."""
    n_u = len(module.INPUTS)
    if n_u and u is None:
        raise ValueError(f"no values for the inputs {', '.join(module.INPUTS)}: give u (an array of shape "
                         f"({n_u}, {len(t)}), one value per input, a function u(t, x, y) or a driver)")
    ua = np.zeros((0, len(t))) if n_u == 0 and (u is None or np.size(u) == 0) else np.asarray(u, dtype=float)
    if ua.ndim == 1 and n_u == 1:
        ua = ua[None, :]
    if ua.ndim == 0 or (ua.ndim == 1 and ua.shape[0] == n_u):
        ua = np.broadcast_to(np.reshape(ua, (n_u, 1)), (n_u, len(t)))
    if ua.shape != (n_u, len(t)):
        raise ValueError(f"u must have shape ({n_u}, {len(t)}) for the inputs {module.INPUTS}, got {ua.shape}")
    _check_finite_inputs(module, t, ua)
    return ua


def _check_finite_inputs(module, t: np.ndarray, ua: np.ndarray) -> None:
    """A NaN or infinite input would make the run fail far from its cause (or give NaN results)."""
    bad = np.argwhere(~np.isfinite(ua))
    if bad.size:
        row, col = (int(i) for i in bad[0])
        raise ValueError(f"the input '{module.INPUTS[row]}' is {ua[row, col]} at t = {float(t[col]):g} s "
                         f"(sample {col}): inputs must be finite numbers")


def _noevent_instants(module, t: np.ndarray, P) -> list[float]:
    """The times at which the module's relations under noEvent on time alone switch (its
    ``_noevent_instants_s``, of the parameters only)."""
    if not getattr(module, "NOEVENT_INSTANTS", 0):
        return []
    zeros = [np.zeros(len(getattr(module, group))) for group in ("STATES", "INPUTS", "KNOWN")]
    return [float(v) for v in module._noevent_instants_s(float(t[0]), *zeros, P)]


def _segments(t: np.ndarray, signals: list, driver, instants: list[float]) -> np.ndarray:
    """Segment boundaries: the ends of the grid, the changes of held known inputs, the kinks of
    the driver's reference and the instants where a noEvent relation on time switches."""
    cuts = [t[0], t[-1], *instants]
    for sig in signals:
        cuts.extend(sig.breakpoints())
    if driver is not None and hasattr(driver, "breakpoints"):
        cuts.extend(np.asarray(driver.breakpoints(), dtype=float))
    return np.unique(np.clip(np.asarray(cuts, dtype=float), t[0], t[-1]))


def _absolute_tolerance(module, x_init: np.ndarray, z_init: np.ndarray, options: ForwardOptions):
    """The given atol, or rtol·ATOL_FRACTION of each state's scale (the driver's: 1)."""
    if options.atol is not None:
        return options.atol
    n_x = x_init.shape[0]
    state = np.concatenate([x_init, z_init])
    nominal = np.concatenate([np.asarray(getattr(module, "NOMINAL", np.ones(n_x)), dtype=float),
                              np.ones(z_init.shape[0])])
    return options.rtol * np.maximum(np.maximum(np.abs(state), nominal), ATOL_FLOOR) * ATOL_FRACTION


def forward_result(problem: ForwardProblem, x: np.ndarray, z: np.ndarray, stats: dict, started: float) -> Result:
    """The :class:`Result` of a run with the states ``x`` (and the driver's ``z``) on the grid: the
    inputs on the grid (tabulated, or the driver's law on the outputs), the outputs, the known
    inputs; ``stats["wall_time"]`` from ``started``."""
    module, t, P, guess = problem.module, problem.t, problem.P, problem.guess
    W = tuple(sig.on(t) for sig in problem.signals)
    U = _inputs_on_grid(problem, x, z, W)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        Y = module._outputs(t, x, U, W, P, None, guess)
    stats["wall_time"] = _time.perf_counter() - started
    result = Result(t=t, x=x, u=U, y=Y, states=module.STATES, inputs=module.INPUTS,
                    outputs=module.OUTPUTS + module.EXTRA_OUTPUTS,
                    w={n: W[k] for k, n in enumerate(module.KNOWN)}, stats=stats, mode="forward",
                    model=module.MODEL, units=dict(getattr(module, "UNITS", {})))
    if Y is not None:
        warn_not_finite(dict(zip(result.outputs, Y)), t, "output")
    result.algebraic = LazyVariables(module.ALGEBRAIC, lambda: module._algebraic(t, x, U, W, P, None, guess), t)
    result.aliases, result.variables = module._aliases(P), tuple(getattr(module, "VARIABLES", ()))
    return result


def _inputs_on_grid(problem: ForwardProblem, x: np.ndarray, z: np.ndarray, W: tuple) -> np.ndarray:
    """u on the grid (n_inputs, len(t)): the tabulated inputs, or the driver's (or the callable's)
    u from the outputs at INPUT_START, as the run computed them."""
    if problem.U is not None:
        return np.array(problem.U, dtype=float)
    module, t = problem.module, problem.t
    n_u, n_y = len(module.INPUTS), len(module.OUTPUTS)
    y_grid = module._outputs(t, x, np.asarray(module.INPUT_START, dtype=float)[:, None], W, problem.P, None,
                             problem.guess)[:n_y]
    if problem.driver is not None:
        return np.asarray(problem.driver.control(t, z, y_grid), dtype=float).reshape(n_u, len(t))
    return np.stack([np.asarray(problem.u_func(s, x[:, k], y_grid[:, k]), dtype=float).reshape(n_u)
                     for k, s in enumerate(t)], axis=1)


def bad_states(module, x) -> str:
    """Which states are not finite in ``x``, for a message, with the equation of the first one's
    derivative where the module gives it (``EQUATIONS``)."""
    bad = [n for n, v in zip(module.STATES, x) if not np.isfinite(v)]
    if not bad:
        return "the states were finite just before"
    equation = dict(getattr(module, "EQUATIONS", {}) or {}).get(f"der({bad[0]})", "")
    return "non-finite: " + ", ".join(bad) + (f"; from the equation {equation}" if equation else "")


_ARITHMETIC = {ZeroDivisionError: "a division by zero", OverflowError: "a result too large for a number"}


def _why(err: BaseException) -> str:
    return _ARITHMETIC.get(type(err), f"{type(err).__name__}: {err}")


def undefined_at(module, t: float, x, err: BaseException) -> str:
    """The message of a right-hand side that cannot be evaluated (a division by zero, a result
    too large for a float): when, the states there, and why."""
    states = ", ".join(f"{n} = {float(v):.6g}" for n, v in zip(module.STATES, x))
    return (f"the model cannot be evaluated at t = {t:.6g} s ({_why(err)}) with {states}: a parameter or a "
            "state has a value the equations are not defined for (a zero divisor, a solution that grows "
            "without bound)")


def undefined_with(module, p, err: BaseException) -> str:
    """The message of a model that cannot be evaluated with the parameters ``p``: why, and the
    parameters given as zero (the likely divisors)."""
    zeros = [n for n, v in (p or {}).items() if np.size(v) and np.all(np.asarray(v, dtype=float) == 0)]
    hint = f" ({', '.join(zeros)} = 0)" if zeros else ""
    return (f"{module.MODEL} cannot be evaluated ({_why(err)}) with the parameters given{hint}: "
            "a parameter has a value the equations are not defined for")


def crawl_message(t: float, step: float, advance: float, span: float) -> str:
    """What a run that crawls at ``t`` (steps of ``step``; CRAWL_STEPS of them advanced
    ``advance`` of the ``span``) is told, by either integrator."""
    return (f"the solver crawls at t = {t:.6g} s (steps of {step:.3g} s): {CRAWL_STEPS} steps advanced "
            f"{advance:.3g} s of the {span:.6g} s run (at this rate it needs more than "
            f"{CRAWL_STEPS / CRAWL_FRACTION:.0e} steps). The right-hand side jumps there "
            "without an event, e.g. a condition under noEvent() that switches back and forth (a sliding "
            "point): without noEvent() the switch is an event (and chattering is reported), or smooth "
            "the model there")
