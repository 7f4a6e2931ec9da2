"""The compiler's passes in order, and ``load``, which serves a model's module from the cache
(``cache``) or compiles it:

text → AST (mdlsim.dsl.parser) → flat model (flatten) → sympy (symbolic) → structure (structure) →
state space (statespace) → [inverse system (inversion)] → code (codegen).

Generated modules are deterministic, so a cached module is the one a compile would make.
"""
from __future__ import annotations

import re
import warnings
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING

from mdlsim.dsl.ast import Span
from mdlsim.dsl.diagnostics import Diagnostic, MdlError
from mdlsim.stdlib.runtime import external_objects

from . import cache
from .cache import import_text, write_atomic
from .deep import run_deep

if TYPE_CHECKING:
    from mdlsim.dsl.loader import Loader

    from .flatten import FlatModel
    from .ir import InitialSystem
    from .statespace import StateSpace
    from .structure import StructuredModel
    from .symbolic import SymbolicModel

__all__ = ["Compiled", "Options", "analyse_file", "generate", "import_text", "load", "write_atomic"]

MODES = ("forward", "inverse")


def compiler_version() -> str:
    try:
        return metadata.version("mdlsim")
    except metadata.PackageNotFoundError:
        return "0+unknown"


@dataclass(frozen=True)
class Options:
    """What a compile of one file depends on besides the file."""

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
    initialization: "InitialSystem | None" = None

    @property
    def warnings(self) -> tuple[Diagnostic, ...]:
        """What the compile warns about: a parameter whose value is its start value, a state whose
        initial value is only its start value."""
        initial = self.initialization.warnings if self.initialization is not None else ()
        return tuple(self.symbolic.warnings) + tuple(initial)


def analyse_file(path: str | Path, options: Options = Options(), loader: "Loader | None" = None) -> Compiled:
    """Run the passes up to the state space (with the stack a deep expression needs: ``deep``)."""
    return run_deep(_analyse_file, path, options, loader)


def _analyse_file(path: str | Path, options: Options, loader: "Loader | None") -> Compiled:
    # the passes (and sympy) are imported by a compile, not by a module served from the cache
    from mdlsim.dsl.loader import Loader
    from mdlsim.stdlib import MDL_ROOT

    from .computed_parameters import computed_parameters
    from .flatten import flatten_file
    from .initialization import initialize
    from .statespace import to_statespace
    from .structure import analyse
    from .symbolic import to_symbolic

    path = Path(path)
    if not path.is_file():
        raise MdlError(Diagnostic("no such file" if not path.exists() else "not a file", file=str(path)))
    loader = loader or Loader(options.paths, stdlib_root=MDL_ROOT)
    flat = computed_parameters(flatten_file(str(path), options.model, loader))
    sym = to_symbolic(flat)
    st = analyse(sym)
    initial = initialize(st)
    source = "command line" if (options.inputs or options.outputs) else "inverse annotation"
    ss = to_statespace(st, options.inputs, options.outputs, options.eta, source)
    # a table's CSV file is a source too: a changed table recompiles the model
    files = tuple(sorted(set(loader.files_read()) | {str(path.resolve())} | set(sym.table_files)))
    return Compiled(flat, sym, st, ss, files, cache.hash_sources(files), initial)


def equation_places(equations, model_file: Path) -> tuple[str, ...]:
    """``File.mdl:LINE`` of each equation, for the comments of generated code: the library's files
    by their path in the library, the files beside the model by theirs, others by their name."""
    from mdlsim.stdlib import MDL_ROOT

    folders = (MDL_ROOT, model_file.resolve().parent)
    places = []
    for eq in equations:
        if not eq.span.file or not eq.span.line:
            places.append("")
            continue
        file = Path(eq.span.file).resolve()
        shown = next((file.relative_to(f).as_posix() for f in folders if file.is_relative_to(f)), file.name)
        places.append(f"{shown}:{eq.span.line}" + (" (differentiated)" if eq.origin == "differentiated" else ""))
    return tuple(places)


def generate(path: str | Path, mode: str, options: Options = Options()) -> tuple[str, Compiled]:
    """The text of the generated module and the compilation it came from (the external objects the
    compiler's own checks made destroyed after it)."""
    with external_objects.scope():
        return run_deep(_generate, path, mode, options)


def _generate(path: str | Path, mode: str, options: Options) -> tuple[str, Compiled]:
    from .codegen import Origin, generate_forward, generate_inverse
    from .initialization import for_inverse
    from .inversion import invert

    if mode not in MODES:
        raise ValueError(f"mode must be 'forward' or 'inverse', not {mode!r}")
    compiled = analyse_file(path, options)
    origin = Origin(source_hash=compiled.source_hash, version=compiler_version(),
                    regenerate=f"mdlc compile {path} --mode {mode} -o OUT.py",
                    equations=equation_places(compiled.structured.equations, Path(path)),
                    texts=tuple(getattr(eq, "text", "") for eq in compiled.structured.equations))
    if mode == "forward":
        text = generate_forward(compiled.statespace, origin, compiled.initialization)
    else:
        inverse = invert(compiled.statespace, dict(options.at))
        start = for_inverse(compiled.structured, compiled.initialization, inverse)
        text = generate_inverse(inverse, origin, compiled.initialization, start)
    check_generated(text, Path(path))
    return text, compiled


#: the comment that ends an equation's generated code: ``# File.mdl:LINE``
_PLACE = re.compile(r"# (\S+\.mdl):(\d+)")


def check_generated(text: str, model_file: Path) -> None:
    """The generated module must be Python that compiles: an expression nested deeper than
    Python's parser takes (about 200 levels of parentheses: 300 nested if-expressions) is
    refused at the equation it comes from, not left to fail as an internal error at import."""
    try:
        compile(text, str(model_file), "exec")
    except (SyntaxError, RecursionError, MemoryError) as err:
        lines = text.splitlines()
        line = min(getattr(err, "lineno", None) or len(lines), len(lines))
        place = next((m for m in (_PLACE.search(ln) for ln in reversed(lines[:line])) if m), None)
        span = None
        if place is not None:
            shown = model_file.parent / place.group(1)
            span = Span(str(shown if shown.is_file() else place.group(1)), int(place.group(2)), 1,
                        int(place.group(2)), 1)
        why = getattr(err, "msg", None) or type(err).__name__
        raise MdlError(Diagnostic(
            f"this equation's expression is nested too deeply for the generated Python code ({why}): "
            "write it with intermediate variables", span, file=str(model_file))) from None


def load(path: str | Path, mode: str = "forward", options: Options = Options(), use_cache: bool = True):
    """The generated module for ``path`` (compiled, or taken from the cache when nothing changed)."""
    path = Path(path)
    key = cache.index_key(path, mode, options.key(), options.paths)
    module = cache.lookup(key) if use_cache else None
    if module is not None:
        return module
    text, compiled = generate(path, mode, options)
    for warning in compiled.symbolic.warnings:      # (a state's start value: mdlc info and check say it)
        warnings.warn(f"{warning.location}: {warning.message}", UserWarning, stacklevel=2)
    return cache.store(key, text, compiled.sources, compiled.source_hash)
