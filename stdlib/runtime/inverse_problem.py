"""An inverse run as its solvers take it: the options, the prepared problem, the result.

``simulate_inverse``'s arguments become an :class:`InverseProblem`: the grid, the prescribed
outputs with their derivatives, the parameters (one set, or a batch), the known inputs on the
grid. The NumPy passes and the compiled flavours each give the states x and the inputs u on the
grid (and η where there are zero dynamics); :func:`inverse_result` makes the :class:`Result`.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..common import SimulationError
from . import feasibility
from .calls import align_batch, batch_size, check_grid, check_parameters, known_values, one_set, outputs_tuple
from .newton import PointwiseGuess
from .result import LazyVariables, Result

#: times of the first points where x or u is not finite, named in the error message
SHOWN_BAD_TIMES = 3


class InverseOptions(NamedTuple):
    """How ``simulate_inverse`` solves the zero dynamics. ``method``: None or ``"bdf2"`` (stable
    zero dynamics: BDF2 on the grid; by default the class is checked along the trajectory too),
    ``"causal"`` (BDF2 whatever the class), ``"picard"`` (the Picard iteration (3.13)-(3.14), the
    choice for unstable or linear zero dynamics), a scipy ``solve_ivp`` method name,
    ``"compiled"`` (the numba flavour for this call) or ``"numpy"`` (never the numba flavour);
    ``tol``; ``iterations`` (a fixed number of Picard iterations); ``max_iterations``;
    ``keep_iterates`` (the Picard iterates in the stats); ``strict``: points where ψ⁻¹ or (3.9)
    has no solution are an error (by default the run goes on, see :mod:`.feasibility`)."""

    method: str | None = None
    tol: float = 1e-9
    iterations: int | None = None
    max_iterations: int = 50
    keep_iterates: bool = False
    strict: bool = False

    @classmethod
    def of(cls, options: dict) -> "InverseOptions":
        """From keyword arguments; an unknown name is a TypeError that lists the known ones."""
        unknown = sorted(set(options) - set(cls._fields))
        if unknown:
            raise TypeError(f"simulate_inverse() got an unknown option {unknown[0]!r} "
                            f"(options: {', '.join(cls._fields)})")
        return cls(**options)

    @property
    def force(self) -> bool:
        """Whether this call asks for the compiled flavour (not switched on for the module)."""
        return self.method == "compiled"


class InverseProblem(NamedTuple):
    """One inverse run, prepared. ``P0``: the module's parameter tuple; ``P``: the same with the
    batch axis aligned to (n_batch, n_times); ``W``: the known inputs, arrays over the grid or
    scalars."""

    module: object
    t: np.ndarray
    Yt: tuple
    P0: tuple
    P: tuple
    n_batch: int | None
    W: tuple
    options: InverseOptions
    guess: dict                         # the Newton warm starts of this run
    #: the parameters as one set of scalars where the compiled flavours apply (one set, or a
    #: batch of one), else None
    one_set: tuple | None = None


def prepare_inverse(module, t, Y, p, w, options: InverseOptions) -> InverseProblem:
    """The problem on the grid ``t`` for the prescribed outputs ``Y`` (dict name -> (r + 1, len(t)))."""
    t = check_grid(t)
    Yt = outputs_tuple(module, Y)
    for name, arr in zip(module.OUTPUTS, Yt):
        if arr.shape[-1] != len(t):
            raise ValueError(f"Y[{name!r}] has {arr.shape[-1]} samples for {len(t)} time points")
    P0 = module.parameters(p)
    check_parameters(module, P0)
    n_batch = batch_size(P0)
    W = tuple(np.broadcast_to(v, t.shape) if np.ndim(v) else v for v in known_values(module, w))
    return InverseProblem(module=module, t=t, Yt=Yt, P0=P0, P=align_batch(P0, 2) if n_batch is not None else P0,
                          n_batch=n_batch, W=W, options=options, guess=PointwiseGuess(),
                          one_set=P0 if n_batch is None else (one_set(P0) if n_batch == 1 else None))


def states_and_inputs(problem: InverseProblem, eta) -> tuple:
    """x = ψ⁻¹(Y, η) and u from (3.9) on the whole grid (the NumPy passes)."""
    module, t, Yt, W, P = problem.module, problem.t, problem.Yt, problem.W, problem.P
    x = module._states(t, Yt, eta, W, P, problem.guess)
    u = module._inputs(t, Yt, x, W, P, problem.guess)
    return x, u


def check_finite(problem: InverseProblem, x, u) -> None:
    """x and u must be finite everywhere: where not, ψ⁻¹ or β is singular (a SimulationError)."""
    t, module = problem.t, problem.module
    if not np.all(np.isfinite(x)):
        raise SimulationError("the inverse coordinate change psi^-1 is singular or undefined at "
                              + first_bad_times(t, x) + " (the prescribed outputs cannot be produced there)")
    if not np.all(np.isfinite(u)):
        where = getattr(module, "SINGULAR_WHERE", ())
        cause = (f"; beta vanishes where {'; '.join(where)}: the prescribed outputs need the states "
                 "there, where the inputs have no effect (the vehicle cannot follow the cycle)") if where else ""
        raise SimulationError("the decoupling matrix beta is singular at " + first_bad_times(t, u)
                              + " (the input cannot be computed from eq. (3.9) there)" + cause)


def first_bad_times(t: np.ndarray, arr: np.ndarray) -> str:
    bad = ~np.isfinite(arr)
    while bad.ndim > 1:
        bad = bad.any(axis=0)
    idx = np.nonzero(bad)[0]
    shown = ", ".join(f"{t[i]:.6g}" for i in idx[:SHOWN_BAD_TIMES])
    more = f" and {len(idx) - SHOWN_BAD_TIMES} more points" if len(idx) > SHOWN_BAD_TIMES else ""
    return f"t = {shown} s{more}"


def inverse_result(problem: InverseProblem, trajectories: tuple, stats: dict, feasible=None) -> Result:
    """The :class:`Result` of the run from ``(eta, x, u, y)`` on the grid (eta None without
    zero dynamics) and its :class:`.feasibility.Feasibility` (None: feasible everywhere)."""
    module, t, W, P, guess = problem.module, problem.t, problem.W, problem.P, problem.guess
    eta, x, u, y = trajectories
    result = Result(t=t, x=np.asarray(x), u=np.asarray(u), y=np.asarray(y), states=module.STATES,
                    inputs=module.INPUTS, outputs=module.OUTPUTS + module.EXTRA_OUTPUTS,
                    eta=None if eta is None else np.asarray(eta), eta_names=module.ETA,
                    w={n: _on_grid(W[k], t.shape) for k, n in enumerate(module.KNOWN)},
                    stats=stats, mode="inverse", model=module.MODEL,
                    feasible=None if feasible is None else feasible.mask,
                    infeasible_reason=None if feasible is None else feasible.reason,
                    units=dict(getattr(module, "UNITS", {})))
    result.algebraic = LazyVariables(module.ALGEBRAIC, lambda: module._algebraic(t, x, u, W, P, None, guess))
    result.aliases, result.variables = module._aliases(P), tuple(getattr(module, "VARIABLES", ()))
    if feasible is not None:
        # the components' limits are enforced: a point beyond one is infeasible
        enforced = feasibility.with_components(feasible, feasibility.beyond_components(module, result))
        result.feasible, result.infeasible_reason = enforced.mask, enforced.reason
    return result


def _on_grid(v, shape: tuple) -> np.ndarray:
    """A known input on the grid as a read-only array: ``v`` itself where it is one already (the
    problem's broadcast views), else a broadcast view of it."""
    if isinstance(v, np.ndarray) and v.shape == shape and not v.flags.writeable:
        return v
    return np.broadcast_to(v, shape)
