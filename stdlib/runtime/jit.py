"""numba, where it is installed: compiling a generated module's functions, once, under a lock.

numba is optional (``pip install mdlsim[fast]``); without it every compiled path says so and the
NumPy or scipy path runs. numba caches a compiled function on disk by its source file, so a
module imported from text without a file is compiled in every process.
"""
from __future__ import annotations

import os
import threading
from typing import Callable

#: one compile at a time: threads of a sweep share a module and its compiled functions
COMPILE_LOCK = threading.RLock()
NO_NUMBA = "numba is not installed (pip install mdlsim[fast])"


def numba_available() -> bool:
    """Whether numba can be imported."""
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def disk_cache(py) -> bool:
    """Whether numba can cache ``py`` on disk: it caches a function by its source file, and a
    module exec'd without a file has none."""
    return os.path.isfile(getattr(getattr(py, "__code__", None), "co_filename", ""))


def jit_call(entry: dict, key: str, py, call: Callable, signature=None) -> tuple[bool, object]:
    """``(True, call(fn))`` with ``fn`` numba's compilation of ``py``, kept in ``entry[key]``; the
    first call is made inside the guard (without a ``signature`` numba compiles there). ``(False,
    None)`` where numba is missing or cannot compile ``py``: ``entry[key]`` becomes False and the
    NumPy passes stay."""
    fn = entry[key]
    if fn is False:
        return False, None
    if fn is not None:
        return True, call(fn)
    with COMPILE_LOCK:
        if entry[key] is not None:   # compiled by another thread meanwhile
            return jit_call(entry, key, py, call, signature)
        if not numba_available():
            entry[key] = False
            return False, None
        from numba import njit
        try:
            fn = njit(*(() if signature is None else (signature,)), cache=disk_cache(py), error_model="numpy")(py)
            out = call(fn)
        except Exception:            # a numba typing error: the NumPy passes stay
            entry[key] = False
            return False, None
        entry[key] = fn
        return True, out
