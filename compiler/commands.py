"""Sub-commands of ``mdlc`` beyond ``check`` (compile, info, simulate, sweep)."""
from __future__ import annotations


def register(sub, add_common) -> None:
    """Add the sub-commands to the argument parser (filled in as the compiler grows)."""
