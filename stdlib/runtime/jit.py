"""numba, where it is installed: compiling a generated module's functions, once, under a lock.

numba is installed with mdlsim; where it cannot be imported, every compiled path says so and the
NumPy or scipy path runs. numba caches a compiled function on disk by its source file, so a
module imported from text without a file is compiled in every process. A compile that takes
long (the first, before numba's cache holds it) is announced on stderr (``announced``).
"""
from __future__ import annotations

import contextlib
import os
import sys
import threading
import time
import warnings
from typing import Callable

#: one compile at a time: threads of a sweep share a module and its compiled functions
COMPILE_LOCK = threading.RLock()
NO_NUMBA = "numba cannot be imported (pip install numba)"
#: seconds after which a compile still running is announced: a first compile takes a minute or so,
#: a load from numba's cache a few seconds at most, even on a busy machine
COMPILE_NOTICE_AFTER = 10.0
#: seconds this process has spent importing numba and compiling (or loading from numba's cache)
_SPENT = {"seconds": 0.0}
_SPENT_LOCK = threading.Lock()
_DEPTH = threading.local()


@contextlib.contextmanager
def _counted():
    """Add the block's wall time to :func:`compile_seconds` (the outermost block only)."""
    depth = getattr(_DEPTH, "n", 0)
    _DEPTH.n = depth + 1
    started = time.perf_counter()
    try:
        yield
    finally:
        _DEPTH.n = depth
        if depth == 0:
            with _SPENT_LOCK:
                _SPENT["seconds"] += time.perf_counter() - started


def compile_seconds() -> float:
    """The seconds this process has spent so far importing numba and compiling functions or
    loading them from numba's cache: what a run's own wall time leaves out (the difference over
    the run)."""
    return _SPENT["seconds"]


def _say_compiling(what: str) -> None:
    sys.stderr.write(f"mdlsim: numba is compiling {what} (a first run: a minute or so, once; later runs "
                     "load it from numba's cache)\n")
    sys.stderr.flush()


@contextlib.contextmanager
def announced(what: str, after: float = COMPILE_NOTICE_AFTER):
    """Say on stderr that numba is compiling ``what`` if the block lasts over ``after`` seconds
    (a first compile does; a load from numba's cache does not), once per block; numba's warning
    that first-class function types are experimental (the kernels take the model's functions as
    values, on purpose) is not shown to the user."""
    timer = threading.Timer(after, _say_compiling, args=(what,))
    timer.daemon = True
    timer.start()
    try:
        with _counted(), warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="First-class function type feature is experimental")
            yield
    finally:
        timer.cancel()


def numba_available() -> bool:
    """Whether numba can be imported."""
    try:
        with _counted():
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
            with announced(f"a compiled inverse function ({py.__name__})"):
                fn = njit(*(() if signature is None else (signature,)), cache=disk_cache(py), error_model="numpy",
                          nogil=True)(py)
                out = call(fn)
        except Exception:            # a numba typing error: the NumPy passes stay
            entry[key] = False
            return False, None
        entry[key] = fn
        return True, out
