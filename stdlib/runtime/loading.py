"""Generated modules imported from their source text."""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType


def import_text(text: str, name: str, file: Path | None = None) -> ModuleType:
    """The module ``name`` made from the source ``text`` (registered in ``sys.modules``, so that
    numba can cache its functions); ``file``: the file it was read from, for tracebacks and for
    numba's cache (None: the module has no file)."""
    spec = importlib.util.spec_from_loader(name, loader=None, origin=str(file) if file else None)
    module = importlib.util.module_from_spec(spec)
    if file is not None:
        module.__file__ = str(file)
    sys.modules[name] = module
    exec(compile(text, str(file) if file else f"<{name}>", "exec"), module.__dict__)
    return module
