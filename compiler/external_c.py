"""The C code of an ``external "C"`` function compiled into a shared library (Modelica 12.9).

The ``Include`` code is the source (``#include "f.c"`` of a file in an ``IncludeDirectory``, or
the code itself); the system C compiler (``$CC``, else ``cc``) builds it with ``-shared -fPIC``,
linked with the ``Library`` libraries found in the ``LibraryDirectory`` folders, into
``$MDLSIM_CACHE/external/<hash>.so``, the hash of the code, of the files it includes with quotes
and of the command: a changed C file builds a new library. A missing file or compiler, a compile
error or a C function the library does not define is an error at the external clause naming it.
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import re
import shutil
import subprocess
from pathlib import Path

from mdlsim.dsl.diagnostics import DiagnosticSink

from .cache import cache_dir
from .ir import FlatFunction

#: the most lines of the compiler's output an error quotes
_QUOTED_LINES = 3
#: seconds a compile may take
_COMPILE_TIMEOUT = 120
_QUOTED_INCLUDE = re.compile(r'#\s*include\s*"([^"]+)"')


def included_files(func: FlatFunction) -> tuple[list[Path], list[str]]:
    """The files the Include code includes with quotes, and those not found (by name)."""
    ext = func.external
    found, missing = [], []
    for name in _QUOTED_INCLUDE.findall(ext.include):
        path = next((Path(d) / name for d in ext.include_dirs if (Path(d) / name).is_file()), None)
        (found.append(path) if path is not None else missing.append(name))
    return found, missing


def build(func: FlatFunction, sink: DiagnosticSink) -> str | None:
    """The path of ``func``'s shared library (built if not cached), or None after reporting."""
    ext = func.external
    wanted = os.environ.get("CC", "cc")
    compiler = shutil.which(wanted)
    if compiler is None:
        sink.add(f"the external function '{func.name}' needs a C compiler: '{wanted}' is not found (set CC)",
                 ext.span)
        return None
    files, missing = included_files(func)
    if missing:
        sink.add(f"the file '{missing[0]}' of the Include annotation of '{func.name}' is not found (looked in "
                 f"{', '.join(ext.include_dirs)})", ext.span)
        return None
    flags = [f"-I{d}" for d in ext.include_dirs]
    links = [f"-L{d}" for d in ext.library_dirs] + [f"-l{lib}" for lib in ext.libraries]
    digest = hashlib.sha256("\0".join([ext.include, *flags, *links, *(p.read_text(errors="replace") for p in files)])
                            .encode()).hexdigest()[:24]
    folder = cache_dir() / "external"
    library = folder / f"{digest}.so"
    if not library.is_file() and not _compile(func, compiler, (folder, digest, flags, links), files, sink):
        return None
    try:
        getattr(ctypes.CDLL(str(library)), ext.name)
    except OSError as exc:
        sink.add(f"the shared library of '{func.name}' cannot be loaded: {exc}", ext.span)
        return None
    except AttributeError:
        sink.add(f"the C function '{ext.name}' of '{func.name}' is not defined by its Include code or "
                 "libraries", ext.span)
        return None
    return str(library)


def _compile(func: FlatFunction, compiler: str, where: tuple, files: list[Path], sink: DiagnosticSink) -> bool:
    folder, digest, flags, links = where
    ext = func.external
    folder.mkdir(parents=True, exist_ok=True)
    source = folder / f"{digest}.c"
    source.write_text(ext.include + "\n")
    partial = folder / f"{digest}.{os.getpid()}.so"
    command = [compiler, "-shared", "-fPIC", "-O2", *flags, "-o", str(partial), str(source), *links]
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=_COMPILE_TIMEOUT)
    except subprocess.TimeoutExpired:
        sink.add(f"compiling the external C code of '{func.name}' took more than {_COMPILE_TIMEOUT} s", ext.span)
        return False
    if done.returncode != 0:
        lines = [ln for ln in done.stderr.splitlines() if "error" in ln] or done.stderr.splitlines()
        what = ", ".join(p.name for p in files) or "its Include code"
        sink.add(f"the external C code of '{func.name}' ({what}) does not compile: "
                 + " | ".join(lines[:_QUOTED_LINES]), ext.span)
        return False
    os.replace(partial, folder / f"{digest}.so")
    return True
