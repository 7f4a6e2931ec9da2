"""``mdlc check``: parse files, load and resolve every name, collect every diagnostic; a model meant
to be simulated as it is (``_closed``) is also analysed as a compile would, so that a model that
checks compiles."""
from __future__ import annotations

from pathlib import Path

from mdlsim.dsl.diagnostics import Diagnostic, DiagnosticSink, MdlError, suggest
from mdlsim.dsl.loader import Loader, ResolvedClass, names_used
from mdlsim.stdlib import MDL_ROOT
from mdlsim.stdlib.runtime import external_objects

from .flatten import Flattener
from .ir import FlatModel
from .statespace import whole_arrays
from .deep import run_deep


def _walk(rc: ResolvedClass):
    yield rc
    for nested in rc.cls.classes:
        child = ResolvedClass(f"{rc.name}.{nested.name}", nested, rc.file, rc.name, rc.roots,
                              rc.enclosing + (rc,))
        yield from _walk(child)


def check_class(flattener: Flattener, rc: ResolvedClass, component: bool = False) -> FlatModel | None:
    """Resolve everything in one class; problems go to ``flattener.sink``; the flat model of a
    model class that flattens. A ``component`` (a class another class of the file uses as a
    component's type or a base) that does not flatten on its own is left to the classes that use
    it, where it is flattened with their modifications: alone, ``parameter Real c[:]`` has no size
    and a parameter no value."""
    kind = rc.cls.kind
    if kind == "package":
        return None
    try:
        if kind == "function":
            flattener.function(rc.name, rc, rc.cls.name_span)
            return None
        if kind == "type":
            flattener.contents(rc)
            return None
        sub = Flattener(flattener.loader)
        sub.open_outers = True      # a class with outer elements and no inner ones is a component
        flat = sub.flatten(rc)
    except MdlError as err:
        if not (component and kind in ("model", "block", "class", "connector", "record")):
            flattener.sink.extend(err)
        return None
    check_inverse(flat, flattener.sink)
    if _closed(rc, sub) and not has_errors(flattener.sink):
        check_compiles(flat, flattener.sink)
    return flat


def _closed(rc: ResolvedClass, flattener: Flattener) -> bool:
    """Whether ``rc`` is a model meant to be simulated as it is: a model or block, not partial,
    not of the shipped library, with no physical connector of its own (one with a flow variable: a
    component to be connected in another model; Modelica checks such classes for local balance,
    which is not done here) and no outer element without an inner one (a component of a model
    that declares the inner one)."""
    if rc.cls.kind not in ("model", "block", "class") or rc.cls.partial or flattener.missing_inners:
        return False
    if Path(rc.file).resolve().is_relative_to(Path(MDL_ROOT).resolve()):
        return False        # the shipped library's classes are components, analysed where a model uses them
    return not any("." not in name and any(flow for _, flow in members)
                   for name, (_, members) in flattener.connectors.items())


def check_compiles(flat: FlatModel, sink: DiagnosticSink) -> None:
    """What a compile of a closed model refuses beyond flattening, into ``sink``: its symbolic
    form (types, functions), its balance and structure, its initial system, its state space and,
    with an inverse annotation, the inverse problem."""
    from .computed_parameters import computed_parameters
    from .initialization import initialize
    from .inversion import invert
    from .statespace import to_statespace
    from .structure import analyse
    from .symbolic import to_symbolic

    try:
        symbolic = to_symbolic(computed_parameters(flat))
        structured = analyse(symbolic)
        initial = initialize(structured)
        space = to_statespace(structured)
        if flat.inverse is not None:
            invert(space)
    except MdlError as err:
        sink.extend(err)
        return
    sink.items.extend(symbolic.warnings)    # a parameter whose value is its start value, as a compile warns
    sink.items.extend(initial.warnings)     # a state that starts from its start value, as a compile warns


def has_errors(sink: DiagnosticSink) -> bool:
    return any(d.severity == "error" for d in sink.items)


def check_inverse(flat: FlatModel, sink: DiagnosticSink) -> None:
    """The names of the inverse annotation: inputs are inputs of the model, outputs its outputs,
    eta its variables, none listed twice (the counts are the inversion's business)."""
    spec = flat.inverse
    if spec is None:
        return
    top = [v for v in flat.variables if v.top_level]
    inputs = [v.name for v in top if v.causality == "input"]
    outputs = [v.name for v in top if v.causality == "output"]
    unknowns = [v.name for v in flat.variables if not v.is_parameter]
    wanted = {"inputs": ("input", inputs), "outputs": ("output", outputs), "eta": ("variable", unknowns)}
    seen: set[tuple[str, str]] = set()
    declared = {v.name: v for v in flat.variables}
    for field, written, span in spec.name_spans:
        for name in whole_arrays((written,), declared):
            _check_inverse_name(flat, field, name, span, wanted[field], seen, sink)


def _check_inverse_name(flat: FlatModel, field: str, name: str, span, wanted: tuple, seen: set,
                        sink: DiagnosticSink) -> None:
    """One name of the field ``field`` of the inverse annotation (``wanted``: what it must be, and
    the names that are)."""
    what, pool = wanted
    if (field, name) in seen:
        sink.add(f"inverse annotation: '{name}' is listed twice in {field}", span)
        return
    seen.add((field, name))
    if name in pool:
        return
    var = flat.variable(name)
    if var is None:
        sink.add(f"inverse annotation: '{flat.name}' has no variable '{name}'{suggest(name, pool)}", span)
    elif field == "eta":
        sink.add(f"inverse annotation: '{name}' is a {var.variability}, not a variable the model "
                 "solves for, so it cannot be a zero-dynamics coordinate (eta)", span)
    else:
        sink.add(f"inverse annotation: '{name}' is not an {what} of '{flat.name}' "
                 f"(its {field} must be declared '{what} Real {name}'){suggest(name, pool)}", span)


def check_files(files, paths=()) -> tuple[list[Diagnostic], list[str]]:
    """All diagnostics for ``files``, and a one-line summary per file when there are none (with
    the stack a deep expression needs: ``deep``; the external objects its analysis made destroyed
    after it)."""
    with external_objects.scope():
        return run_deep(_check_files, files, paths)


def _check_files(files, paths) -> tuple[list[Diagnostic], list[str]]:
    loader = Loader(paths, stdlib_root=MDL_ROOT)
    diagnostics: list[Diagnostic] = []
    summary: list[str] = []
    for file in files:
        path = Path(file)
        if not path.is_file():
            diagnostics.append(Diagnostic("no such file" if not path.exists() else "not a file", file=str(file)))
            continue
        try:
            classes = loader.load_file(path)
        except MdlError as err:
            diagnostics.extend(err.diagnostics)
            continue
        if not classes:
            diagnostics.append(Diagnostic("the file defines no class", file=str(file)))
            continue
        flattener = Flattener(loader)
        whens = 0
        used = set().union(*(names_used(top.cls) for top in classes))
        for top in classes:
            for rc in _walk(top):
                for imp in rc.cls.imports:
                    problem = loader.check_import(imp, rc.inner_scope)
                    if problem:
                        flattener.sink.add(problem, imp.span)
                flat = check_class(flattener, rc, component=rc.cls.name in used)
                whens += len(flat.whens) if flat is not None and rc is top else 0
        seen = set()
        for d in sorted(flattener.sink.items, key=_position):
            key = (d.message, d.location)
            if key not in seen:
                seen.add(key)
                diagnostics.append(d)
        if not has_errors(flattener.sink):
            names = ", ".join(f"{c.cls.kind} {c.name}" for c in classes)
            hybrid = f"; hybrid: {whens} when-clause{'s' if whens != 1 else ''} or assert" if whens else ""
            summary.append(f"{file}: ok ({names}{hybrid})")
    return diagnostics, summary


def _position(d: Diagnostic):
    """Sort key: by file, then line and column (whole-model diagnostics first)."""
    if d.span is None:
        return (d.file or "", 0, 0)
    return (d.span.file, d.span.line, d.span.column)
