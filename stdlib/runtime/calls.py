"""The arguments of a generated module's functions: parameters, known inputs, prescribed outputs.

A generated module's model functions take the parameters as one tuple ``P`` (PARAMETERS' order,
then the dependent ones), the known inputs as a tuple ``w`` (KNOWN's order) and, for inverse
modules, the prescribed outputs as a tuple ``Y`` (OUTPUTS' order, each (r + 1, ...): y and its
derivatives up to the relative degree). A batch of parameter sets is a parameter given as a 1-D
array (n_batch,); it broadcasts against arrays (n_batch, n_times).
"""
from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from ..common import SimulationError


def check_grid(t) -> np.ndarray:
    """``t`` as a float array; it must increase strictly and have two times at least."""
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2 or not (t[1:] > t[:-1]).all():
        raise ValueError("t must be a strictly increasing 1-D array of at least two times")
    return t


def parameter_name(name: str, defaults: Mapping[str, float], bindings: Mapping[str, str] | None = None) -> str:
    """The parameter of ``defaults`` that ``name`` sets: itself, or the one it is bound to by a
    plain binding (``engine.J_e = J_e``: an alias), followed along chains. A KeyError names the
    cause for a parameter computed from an expression (set the ones it is computed from) and for
    an unknown name (with the closest known one)."""
    bindings = bindings or {}
    seen: set[str] = set()
    while name not in defaults:
        binding = bindings.get(name)
        if binding is None:
            from difflib import get_close_matches   # (an error path: difflib is not imported before)
            hint = get_close_matches(name, [*defaults, *bindings], n=1)
            more = f" (did you mean {hint[0]!r}?)" if hint else ""
            raise KeyError(f"unknown parameter {name!r}{more}")
        if (binding not in defaults and binding not in bindings) or binding in seen:
            raise KeyError(f"parameter {name!r} is computed from its binding ({name} = {binding}): "
                           "set the parameters it is computed from")
        seen.add(name)
        name = binding
    return name


def as_params(defaults: Mapping[str, float], p: Mapping[str, object] | None,
              bindings: Mapping[str, str] | None = None) -> dict[str, object]:
    """Merge user parameters over the defaults; a parameter bound to another (an alias) sets that
    one; unknown and computed names are an error (``parameter_name``), arrays allowed."""
    merged: dict[str, object] = dict(defaults)
    given: dict[str, str] = {}
    for name, value in (p or {}).items():
        target = parameter_name(name, defaults, bindings)
        if target in given and target != name:
            raise KeyError(f"parameter {target!r} is given twice: as {given[target]!r} and as {name!r}")
        given[target] = name
        merged[target] = value
    return merged


def merge_parameters(defaults: Mapping[str, float], p: Mapping | None,
                     bindings: Mapping[str, str] | None = None) -> dict:
    """Defaults overridden by ``p`` (aliases by ``bindings``, see ``as_params``); values may be
    scalars or 1-D arrays of one batch length."""
    merged = as_params(defaults, p, bindings)
    n_batch = None
    # only the values given need checking: the defaults are floats (PARAMETERS of a generated module)
    for name in (parameter_name(n, defaults, bindings) for n in (p or ())):
        arr = np.asarray(merged[name], dtype=float)
        if arr.ndim > 1:
            raise ValueError(f"parameter {name!r}: expected a scalar or an array (n_batch,), got shape {arr.shape}")
        if arr.ndim == 1:
            if n_batch is None:
                n_batch = arr.shape[0]
            elif arr.shape[0] != n_batch:
                raise ValueError(f"parameter {name!r} has {arr.shape[0]} values, others have {n_batch}")
            merged[name] = arr
        else:
            merged[name] = float(arr)
    return merged


def check_parameters(module, P: tuple) -> None:
    """A run's parameter tuple ``P`` holds numbers: a computed parameter that is NaN or infinite (a
    binding ``log(-q)``, a function whose result is NaN) stops the run naming it, as does a NaN
    given (an infinite value given, a limit ``T_max = inf``, is the user's to choose)."""
    try:
        # one sum decides the common case (a NaN or an infinity makes it non-finite) at the cost of
        # a few additions: the check runs once per call of run_cycle, a sweep's inner loop
        if math.isfinite(sum(P)):
            return
    except (TypeError, ValueError):        # a batch of arrays, or an external object among them
        pass
    names = tuple(module.PARAMETERS) + tuple(getattr(module, "DEPENDENT_PARAMETERS", ()))
    if len(names) != len(P):
        return
    bindings = getattr(module, "PARAMETER_BINDINGS", {})
    for name, value in zip(names, P):
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            continue
        bad = np.isnan(arr) if name in module.PARAMETERS else ~np.isfinite(arr)
        if np.any(bad):
            how = f" = {bindings[name]}" if name in bindings else ""
            shown = arr.flat[int(np.argmax(bad.ravel()))]
            raise SimulationError(f"the parameter '{name}'{how} is {shown}: the model's parameters must be "
                                  "numbers (check the values it is computed from)")


def batch_size(P) -> int | None:
    """The number of parameter sets of a batch ``P`` (None: one set of scalars)."""
    for v in P:
        if isinstance(v, np.ndarray) and v.ndim >= 1:
            return v.shape[0]
    return None


def align_batch(P: tuple, trailing: int) -> tuple:
    """Reshape batch parameters (n_batch,) to broadcast with arrays (n_batch, n_times...)."""
    if trailing <= 1:
        return P
    shape_tail = (1,) * (trailing - 1)
    return tuple(v.reshape(v.shape[:1] + shape_tail) if isinstance(v, np.ndarray) and v.ndim == 1 else v
                 for v in P)


def one_set(P: tuple) -> tuple:
    """A batch of one parameter set (a sweep's chunk of one: arrays of one value) as scalars."""
    return tuple(float(v.reshape(-1)[0]) if isinstance(v, np.ndarray) else v for v in P)


def known_values(module, w) -> tuple:
    """Known inputs as a tuple in KNOWN order (defaults: their start values)."""
    names = module.KNOWN
    if w is None:
        w = {}
    if not isinstance(w, Mapping):
        arr = np.asarray(w, dtype=float)
        if len(names) and arr.shape[0] != len(names):
            raise ValueError(f"w: expected {len(names)} known inputs {names}, got {arr.shape[0]}")
        return tuple(arr[k] for k in range(len(names)))
    unknown = [k for k in w if k not in names]
    if unknown:
        from difflib import get_close_matches       # (an error path: difflib is not imported before)
        hint = get_close_matches(unknown[0], list(names), n=1)
        more = f" (did you mean {hint[0]!r}?)" if hint else ""
        raise KeyError(f"{unknown[0]!r} is not a known input of {module.MODEL}{more}; known inputs: {names}")
    return tuple(np.asarray(w[n], dtype=float) if n in w else module.KNOWN_START[k] for k, n in enumerate(names))


def prepare_call(module, x, u, w, p):
    """``(x, u, w, P)`` for a forward module's model functions from a public call's arguments."""
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float) if u is not None else np.asarray(module.INPUT_START, dtype=float)
    wt = known_values(module, w)
    P = module.parameters(p)
    P = align_batch(P, x.ndim - 1)
    return x, u, wt, P


def outputs_tuple(module, Y) -> tuple:
    """The prescribed outputs ``Y`` (dict name -> (r + 1, ...)) as a tuple in OUTPUTS order."""
    if not isinstance(Y, Mapping):
        raise TypeError("Y must be a dict: output name -> array (r+1, len(t)) of y, y', ..., y^(r)")
    unknown = [k for k in Y if k not in module.OUTPUTS]
    if unknown:
        raise KeyError(f"{unknown[0]!r} is not a prescribed output of {module.MODEL}; "
                       f"prescribed outputs: {module.OUTPUTS}")
    out = []
    for name, r in zip(module.OUTPUTS, module.RELATIVE_DEGREE):
        if name not in Y:
            raise KeyError(f"Y has no trajectory for the prescribed output {name!r}")
        arr = np.asarray(Y[name], dtype=float)
        if arr.ndim == 1:
            arr = arr[None]
        if arr.shape[0] < r + 1:
            raise ValueError(f"output {name!r} has relative degree {r}: Y[{name!r}] needs {r + 1} rows "
                             f"(y and its derivatives up to order {r}), got {arr.shape[0]}")
        out.append(arr[:r + 1])
    return tuple(out)


def prepare_inverse_call(module, Y, eta, w, p, t):
    """``(Y, eta, w, P, t)`` for an inverse module's model functions from a public call's arguments."""
    from .inverse_delays import with_delays     # (only where a module has delays of known signals)
    w = with_delays(module, t, Y, p, w)
    Yt = outputs_tuple(module, Y)
    trailing = Yt[0].ndim - 1
    P = align_batch(module.parameters(p), trailing)
    if eta is None:
        eta = np.asarray(module.ETA_OPERATING_POINT, dtype=float).reshape((len(module.ETA),) + (1,) * trailing)
    else:
        eta = np.asarray(eta, dtype=float)
    wt = known_values(module, w)
    return Yt, eta, wt, P, (0.0 if t is None else np.asarray(t, dtype=float))
