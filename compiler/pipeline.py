"""The compiler pipeline, pass by pass, and the cache of generated modules.

text → AST (mdlsim.dsl.parser) → flat model (flatten) → sympy (symbolic) → structure (structure) →
state space (statespace) → [inverse system (inversion)] → code (codegen). Generated modules are
deterministic and cached by the hash of everything they depend on (the model's source files,
the compiler version, the options); the cache is written atomically (temporary file, rename),
so concurrent compiles of one model never see a half-written module.
"""
from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
import tempfile
import threading
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

from typing import TYPE_CHECKING

from mdlsim.dsl.diagnostics import Diagnostic, MdlError

if TYPE_CHECKING:  # the passes are imported when a model is compiled, not when a cached one is loaded
    from mdlsim.dsl.loader import Loader

    from .flatten import FlatModel
    from .statespace import StateSpace
    from .structure import StructuredModel
    from .symbolic import SymbolicModel


def compiler_version() -> str:
    from importlib import metadata
    try:
        return metadata.version("mdlsim")
    except metadata.PackageNotFoundError:
        return "0+unknown"


@dataclass(frozen=True)
class Options:
    model: str | None = None                 # class to compile (default: the file's first class)
    inputs: tuple[str, ...] | None = None    # override of the inverse annotation
    outputs: tuple[str, ...] | None = None
    eta: tuple[str, ...] | None = None
    paths: tuple[str, ...] = ()
    at: tuple[tuple[str, float], ...] = ()   # operating point for the inversion's linearisation

    def key(self) -> str:
        return repr((self.model, self.inputs, self.outputs, self.eta, self.at))


@dataclass(frozen=True)
class Compiled:
    """Every intermediate result of one compilation (each pass's output)."""

    flat: "FlatModel"
    symbolic: "SymbolicModel"
    structured: "StructuredModel"
    statespace: "StateSpace"
    sources: tuple[str, ...]                 # files the model was read from
    source_hash: str


def _hash_sources(files) -> str:
    h = hashlib.sha256()
    for f in sorted(set(files)):
        h.update(f.encode())
        try:
            h.update(Path(f).read_bytes())
        except OSError:
            h.update(b"<missing>")
    return h.hexdigest()


def analyse_file(path: str | Path, options: Options = Options(), loader: "Loader | None" = None) -> Compiled:
    """Run the passes up to the state space."""
    from mdlsim.dsl.loader import Loader
    from mdlsim.stdlib import MDL_ROOT

    from . import flatten as _flatten
    from .statespace import to_statespace
    from .structure import analyse
    from .symbolic import to_symbolic

    path = Path(path)
    if not path.is_file():
        raise MdlError(Diagnostic("no such file" if not path.exists() else "not a file", file=str(path)))
    loader = loader or Loader(options.paths, stdlib_root=MDL_ROOT)
    flat = _flatten.flatten_file(str(path), options.model, loader)
    sym = to_symbolic(flat)
    st = analyse(sym)
    source = "command line" if (options.inputs or options.outputs) else "inverse annotation"
    ss = to_statespace(st, options.inputs, options.outputs, options.eta, source)
    files = tuple(sorted(set(loader_files(loader)) | {str(path)}))
    return Compiled(flat, sym, st, ss, files, _hash_sources(files))


def loader_files(loader: "Loader") -> list[str]:
    return list(loader._files)


def generate(path: str | Path, mode: str, options: Options = Options()) -> tuple[str, Compiled]:
    """The text of the generated module and the compilation it came from."""
    if mode not in ("forward", "inverse"):
        raise ValueError(f"mode must be 'forward' or 'inverse', not {mode!r}")
    compiled = analyse_file(path, options)
    version = compiler_version()
    regenerate = f"mdlc compile {path} --mode {mode} -o OUT.py"
    if mode == "forward":
        from .codegen.forward import generate_forward
        text = generate_forward(compiled.statespace, compiled.source_hash, version, regenerate)
    else:
        from .codegen.inverse import generate_inverse
        from .inversion import invert
        inverse = invert(compiled.statespace, dict(options.at))
        text = generate_inverse(inverse, compiled.source_hash, version, regenerate)
    return text, compiled


# ============================================================================ cache

def cache_dir() -> Path:
    root = os.environ.get("MDLSIM_CACHE")
    if root:
        return Path(root)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "mdlsim"


def write_atomic(path: Path, text: str) -> None:
    """Write via a temporary file in the same folder and an atomic rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


_MODULES: dict[str, ModuleType] = {}
_LOCK = threading.Lock()


_CODE_HASH: str | None = None


def compiler_fingerprint() -> str:
    """The version and a hash of the compiler's own sources: a cached module made by other
    compiler code (an editable install being worked on) is never served."""
    global _CODE_HASH
    if _CODE_HASH is None:
        # file names, sizes and modification times: a few stat calls, no reading (an edit changes
        # the time; the distribution's version is only read for `mdlc --version`)
        h = hashlib.sha256()
        root = Path(__file__).resolve().parent.parent
        for pkg in ("dsl", "compiler"):
            for folder in (root / pkg, root / pkg / "codegen"):
                if not folder.is_dir():
                    continue
                for entry in sorted(os.scandir(folder), key=lambda e: e.name):
                    if entry.name.endswith((".py", ".lark")) and entry.is_file():
                        st = entry.stat()
                        h.update(f"{pkg}/{entry.name}:{st.st_size}:{st.st_mtime_ns};".encode())
        _CODE_HASH = h.hexdigest()[:16]
    return _CODE_HASH


def _cache_key(path: Path, mode: str, options: Options) -> tuple[str, Path]:
    """A cheap key from the files the model depends on (recorded at the last compile)."""
    return f"{path.resolve()}|{mode}|{options.key()}|{compiler_fingerprint()}", path


def import_text(text: str, name: str, file: Path | None = None) -> ModuleType:
    spec = importlib.util.spec_from_loader(name, loader=None, origin=str(file) if file else None)
    module = importlib.util.module_from_spec(spec)
    if file is not None:
        module.__file__ = str(file)
    sys.modules[name] = module
    exec(compile(text, str(file) if file else f"<{name}>", "exec"), module.__dict__)
    return module


def load(path: str | Path, mode: str = "forward", options: Options = Options(), use_cache: bool = True):
    """The generated module for ``path`` (compiled, or taken from the cache when nothing changed)."""
    path = Path(path)
    index_key = hashlib.sha256(_cache_key(path, mode, options)[0].encode()).hexdigest()[:24]
    folder = cache_dir()
    index = folder / f"{index_key}.deps"
    if use_cache and index.is_file():
        try:
            deps = index.read_text().splitlines()
            digest = _hash_sources(deps)
            module_file = folder / f"{index_key}-{digest[:24]}.py"
            if module_file.is_file():
                with _LOCK:
                    mod = _MODULES.get(str(module_file))
                if mod is None:
                    mod = import_text(module_file.read_text(encoding="utf-8"), f"mdlsim_gen_{index_key}", module_file)
                    with _LOCK:
                        _MODULES[str(module_file)] = mod
                return mod
        except OSError:
            pass
    text, compiled = generate(path, mode, options)
    module_file = folder / f"{index_key}-{compiled.source_hash[:24]}.py"
    try:
        write_atomic(module_file, text)
        write_atomic(index, "\n".join(compiled.sources) + "\n")
    except OSError:
        module_file = None   # a read-only cache is not an error: compile in memory
    mod = import_text(text, f"mdlsim_gen_{index_key}", module_file)
    if module_file is not None:
        with _LOCK:
            _MODULES[str(module_file)] = mod
    return mod
