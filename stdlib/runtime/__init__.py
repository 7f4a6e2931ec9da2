"""The runtime that generated modules import (``from mdlsim.stdlib import runtime as _rt``).

A generated module carries only the model (its equations as functions of (t, x, u, w, P), the
torn blocks' start values, its names and limits); the loops live here, once:

- the arguments of its functions (:mod:`.calls`), the array helpers of its expressions
  (:mod:`.arrays`), the tables (:mod:`.tables`; in compiled code :mod:`.tables_compiled`),
  Newton's method for its torn blocks (:mod:`.newton`) and the small linear systems of (3.9) (:mod:`.linalg`);
- forward simulation (:mod:`.forward`: the scipy integrator of :mod:`.forward_scipy`, the
  compiled one of :mod:`.forward_compiled` and :mod:`.forward_kernel`);
- inverse simulation (:mod:`.inverse`: the NumPy passes of :mod:`.inverse_numpy` with the solvers
  of the zero dynamics in :mod:`.zerodynamics`, the compiled flavours of
  :mod:`.inverse_compiled` and :mod:`.zero_dynamics_kernel`);
- the :class:`Result` of a run, and :func:`import_text` for a module's source text.

The names below are the contract: generated code calls them as ``_rt.<name>``. The simulators
and their options are loaded with their first use (a module's import does not pay for them).
"""
from importlib import import_module

from ..common import SimulationError, ZeroDynamicsError
from . import functions
from .arrays import full_rows, points_shape, power, rpow, sparse_matrix, sqrt, stack, stack2, stack_rows
from .delays import delayed
from .calls import as_params, merge_parameters, prepare_call, prepare_inverse_call
from .linalg import solve_decoupling, solve_small, zero_dynamics_jacobian
from .loading import import_text
from .newton import newton, numeric_jacobian
from .result import LazyVariables, Result
from .tables import table_spline, table_spline2d

#: name -> the module that defines it, imported when the name is first looked up
_LAZY = {"simulate_forward": ".forward", "ForwardOptions": ".forward_problem", "simulate_inverse": ".inverse",
         "InverseOptions": ".inverse_problem", "use_compiled_inverse": ".inverse_compiled",
         "numba_available": ".jit", "spline1d_n": ".tables_compiled", "spline2d_n": ".tables_compiled"}

__all__ = [
    # called by generated code
    "merge_parameters", "prepare_call", "prepare_inverse_call", "points_shape", "stack", "stack2", "stack_rows",
    "full_rows", "sparse_matrix",
    "rpow", "power", "sqrt", "newton", "numeric_jacobian", "solve_decoupling", "zero_dynamics_jacobian",
    "simulate_forward", "simulate_inverse", "table_spline", "table_spline2d", "functions", "spline1d_n",
    "spline2d_n", "delayed",
    # for users and the tools
    "SimulationError", "ZeroDynamicsError", "Result", "LazyVariables", "ForwardOptions", "InverseOptions",
    "as_params", "solve_small", "use_compiled_inverse", "numba_available", "import_text",
]


def __getattr__(name: str):
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(import_module(_LAZY[name], __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
