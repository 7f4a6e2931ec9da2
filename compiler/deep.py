"""Passes whose recursion depth is the user's: the walks over a model's expressions recurse once
per level of nesting, and a sum of a thousand terms is a thousand levels deep. They run in a
thread with a large stack and a raised recursion limit, so that every expression the parser
takes (at most ``mdlsim.dsl.parser.MAX_DEPTH`` levels) is compiled, never a RecursionError."""
from __future__ import annotations

import sys
import threading
from typing import Callable, TypeVar

T = TypeVar("T")

#: the stack of the thread the passes run in (address space: only the pages used are memory)
STACK_BYTES = 512 << 20
#: the recursion limit while they run (some 20 frames per level of nesting, at most, in the passes)
RECURSION_LIMIT = 100_000
_DEEP = threading.local()


def run_deep(fn: Callable[..., T], *args, **kwargs) -> T:
    """``fn(*args, **kwargs)`` in a thread with a STACK_BYTES stack under RECURSION_LIMIT (called
    from such a thread already: directly)."""
    if getattr(_DEEP, "inside", False):
        return fn(*args, **kwargs)
    outcome: dict = {}

    def target() -> None:
        _DEEP.inside = True
        try:
            outcome["value"] = fn(*args, **kwargs)
        except BaseException as err:          # noqa: BLE001 - raised again in the caller's thread
            outcome["error"] = err

    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(limit, RECURSION_LIMIT))
    previous = threading.stack_size(STACK_BYTES)
    try:
        thread = threading.Thread(target=target, name="mdlc-passes", daemon=True)
        thread.start()
    finally:
        threading.stack_size(previous)
    try:
        thread.join()
    finally:
        sys.setrecursionlimit(limit)
    if "error" in outcome:
        raise outcome["error"]
    return outcome["value"]
