"""External objects (Modelica 12.9.7): what an external "C" constructor returns, under a handle.

A model's parameter of an external-object type holds a handle (a number, so that it passes
through the parameter tuple and the functions' arguments as every parameter does); the external
functions that take the object get its pointer back (``pointer``). The constructor runs where the
module's ``parameters()`` computes the parameter, at the start of a run; the run's ``scope()``
calls each object's destructor when the run ends, also when it fails. An object made outside a
run (the module's ``rhs()``, the compiler's own checks) lives until the process ends.
"""
from __future__ import annotations

import atexit
import ctypes
from contextlib import contextmanager

from ..common import SimulationError

#: handle -> (pointer, destructor (c_function's triple), the constructor's name)
_LIVE: dict[int, tuple] = {}
#: the handles made in each open scope (innermost last)
_SCOPES: list[list[int]] = []
_COUNTER = [0]


def new_object(pointer, destructor, made_by: str) -> float:
    """The handle of the object at ``pointer`` (a constructor's result), destroyed with its scope."""
    if not pointer:
        raise SimulationError(f"the external object's constructor '{made_by}' returned a null pointer")
    _COUNTER[0] += 1
    handle = _COUNTER[0]
    _LIVE[handle] = (ctypes.c_void_p(pointer), destructor, made_by)
    if _SCOPES:
        _SCOPES[-1].append(handle)
    return float(handle)


def pointer(handle) -> ctypes.c_void_p:
    """The pointer of the object ``handle`` (an error once it is destroyed)."""
    entry = _LIVE.get(int(handle)) if float(handle).is_integer() else None
    if entry is None:
        raise SimulationError(f"the external object {float(handle):g} does not exist (destroyed at the end of its "
                              "run, or not made by a constructor)")
    return entry[0]


def destroy(handle: int) -> None:
    entry = _LIVE.pop(handle, None)
    if entry is not None:
        fn = entry[1][0]
        fn(entry[0])


def live() -> int:
    """How many objects exist now."""
    return len(_LIVE)


@contextmanager
def scope():
    """The objects made inside are destroyed on leaving (in the reverse order of their making)."""
    made: list[int] = []
    _SCOPES.append(made)
    try:
        yield made
    finally:
        _SCOPES.pop()
        for handle in reversed(made):
            destroy(handle)


def released(result, made: list):
    """``result`` with its algebraic variables computed while the run's objects still exist (its
    scope destroys them as the run returns); ``stats["external_objects"]``: how many it made."""
    if made:
        result.algebraic._load()
        result.stats["external_objects"] = len(made)
    return result


@atexit.register
def _destroy_all() -> None:
    for handle in sorted(_LIVE, reverse=True):
        destroy(handle)
