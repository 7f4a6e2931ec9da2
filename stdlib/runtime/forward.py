"""Forward simulation: the choice of integrator for one run.

``method="compiled..."`` (and ``"auto"``) runs the compiled integrator (:mod:`.forward_compiled`)
where it can (numba installed, a module with a compiled flavour, tabulated inputs or a PID
driver); elsewhere, and for every other method, the scipy integrator (:mod:`.forward_scipy`) runs,
and ``result.stats["method"]`` says why the compiled one did not. A batch of parameter sets runs
one set after the other.
"""
from __future__ import annotations

import time as _time

import numpy as np

from ..common import SimulationError
from . import external_objects, forward_compiled, forward_scipy
from .calls import batch_size, check_grid
from .forward_problem import AUTO, ForwardOptions, ForwardProblem, prepare_forward, undefined_with
from .result import Result, stack_results


def simulate_forward(module, t, u, p=None, x0=None, w=None, **options) -> Result:
    """Integrate a generated forward module over the grid ``t`` from ``x0`` (None: its start
    values) with the input ``u``: an array (n_inputs, len(t)), a callable u(t, x, y) or a driver
    (``bind(module)``, see :mod:`mdlsim.stdlib.drivers`); the options are those of
    :class:`ForwardOptions`."""
    try:
        # an if-expression's untaken branch is evaluated too (np.where) and may divide by zero
        # there; a non-finite value that reaches the result is reported by the run itself
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"), external_objects.scope() as made:
            result = _simulate(module, np.ascontiguousarray(check_grid(t)), u, p, x0, w, ForwardOptions.of(options))
            return external_objects.released(result, made)
    except ArithmeticError as err:       # the parameters (1/m with m = 0) before the integration
        raise SimulationError(undefined_with(module, p, err)) from None


def _simulate(module, t: np.ndarray, u, p, x0, w, options: ForwardOptions) -> Result:
    started = _time.perf_counter()
    if batch_size(module.parameters(p)) is not None:
        return _batch(module, t, u, p, x0, w, options)
    if options.compiled and options.method != AUTO:
        forward_compiled.kernel_of(options.method)      # an unknown kernel is an error before the run
    problem = prepare_forward(module, t, u, p, x0, w, options)
    if not options.compiled:
        return forward_scipy.simulate(problem, started)
    reason = forward_compiled.unavailable_reason(problem)
    if reason is None:
        compiling = _time.perf_counter()
        try:
            functions, compile_time = forward_compiled.compile_module(module)
        except Exception as exc:             # a numba typing error: say so and run the scipy path
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            reason = f"numba could not compile the model ({first})"
        else:                                # wall_time: the whole call but the compile
            if problem.options.method == AUTO:
                problem = problem._replace(options=problem.options._replace(method="compiled"))
            return forward_compiled.simulate(problem, functions, compile_time,
                                             started + _time.perf_counter() - compiling)
    return _scipy_instead(problem, reason, started)


def _scipy_instead(problem: ForwardProblem, reason: str, started: float) -> Result:
    """The run on the scipy integrator (LSODA) where the compiled one cannot run, saying why."""
    lsoda = problem._replace(options=problem.options._replace(method="LSODA"))
    result = forward_scipy.simulate(lsoda, started)
    auto = problem.options.method == AUTO
    result.stats["method"] = f"LSODA ({'auto: ' if auto else ''}the compiled path is not used: {reason})"
    return result


def _batch(module, t: np.ndarray, u, p, x0, w, options: ForwardOptions) -> Result:
    """One run per parameter set of the batch ``p``, stacked (x0 (n_states, n_batch): one column each)."""
    n_batch = batch_size(module.parameters(p))
    runs = []
    for k in range(n_batch):
        pk = {name: (float(np.asarray(v)[k]) if np.ndim(v) == 1 else v) for name, v in dict(p or {}).items()}
        x0k = None if x0 is None else np.asarray(x0, dtype=float)[:, k] if np.ndim(x0) == 2 else x0
        runs.append(_simulate(module, t, u, pk, x0k, w, options))
    ended = [(k, r.stats["terminated"]["time"]) for k, r in enumerate(runs) if "terminated" in r.stats]
    if ended and len({r.t.size for r in runs}) > 1:
        k, end = ended[0]
        raise SimulationError(f"terminate() ended the run of parameter set {k} at t = {end:.9g} s and not every "
                              "set's run there: a batch's runs share one grid (run the sets one by one)")
    return stack_results(runs)
