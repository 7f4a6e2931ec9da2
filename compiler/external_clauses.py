"""The ``external "C"`` clause of a function, flattened (Modelica 12.9): its call (the explicit
``y = f(a, size(a, 1))`` or the default one, 12.9.1), and the ``Include``, ``IncludeDirectory``,
``Library`` and ``LibraryDirectory`` annotations with ``modelica://Package/path`` URIs resolved
against the folder the package is loaded from (12.9.4, 13.5)."""
from __future__ import annotations

from pathlib import Path

from mdlsim.dsl import ast
from mdlsim.dsl.diagnostics import MdlError

from .ir import FlatExternal

_URI = "modelica://"


def _strings(annotation: ast.Annotation | None, name: str) -> list[tuple[str, ast.Span]]:
    out = []
    for mod in annotation.modifications if annotation is not None else ():
        if mod.name != name or mod.value is None:
            continue
        values = mod.value.elements if isinstance(mod.value, ast.ArrayLit) else (mod.value,)
        out += [(v.value, v.span) for v in values if isinstance(v, ast.String)]
    return out


def _resolve(flattener, rc, uri: str, span) -> str | None:
    """A folder of the annotation: ``modelica://P.Q/path`` in the folder of package P.Q, ``file://``
    as written, else relative to the function's file."""
    if uri.startswith("file://"):
        return uri[len("file://"):]
    if not uri.startswith(_URI):
        return str(Path(rc.file).resolve().parent / uri)
    package, _, rest = uri[len(_URI):].partition("/")
    try:
        found = flattener.loader.lookup(package, rc.inner_scope, span)
    except MdlError:
        flattener.sink.add(f"the package '{package}' of the URI '{uri}' is not found", span)
        return None
    return str(Path(found.file).resolve().parent / rest)


def _default_call(rc, inputs, outputs, arrays, span):
    """The default call (12.9.1.3): ``y = f(inputs...)``, an array followed by its sizes."""
    if len(outputs) > 1:
        return None, None, ()
    args = []
    for name in inputs:
        ref = ast.ComponentRef((ast.RefPart(name, (), span),), span)
        args.append(ref)
        for k in range(len(arrays.get(name, ()))):
            args.append(ast.Call(ast.ComponentRef((ast.RefPart("size_t", (), span),), span),
                                 (ref, ast.Number(k + 1, str(k + 1), span, True)), span=span))
    return rc.cls.name, (outputs[0] if outputs else None), tuple(args)


def external_clause(flattener, rc, table, signature) -> FlatExternal | None:
    """The flat external clause of the function ``rc`` (``signature``: its inputs, outputs and
    array inputs with their sizes)."""
    inputs, outputs, arrays = signature
    ext = rc.cls.external
    if ext.function:
        name, result = ext.function, ext.result.dotted if ext.result is not None else None
        args = tuple(table.qualify(a, rc) for a in ext.args)
    else:
        name, result, args = _default_call(rc, inputs, outputs, arrays, ext.span)
        if name is None:
            flattener.sink.add(f"the external function '{rc.name}' has several outputs: write its call "
                               "(external \"C\" f(x, y1, y2)) ", ext.span)
            return None
    ann = ext.annotation
    dirs = {}
    for field in ("IncludeDirectory", "LibraryDirectory"):
        dirs[field] = tuple(d for uri, span in _strings(ann, field)
                            if (d := _resolve(flattener, rc, uri, span)) is not None)
    return FlatExternal(name=name, result=result, args=args,
                        include="\n".join(v for v, _ in _strings(ann, "Include")),
                        include_dirs=dirs["IncludeDirectory"] or (str(Path(rc.file).resolve().parent),),
                        libraries=tuple(v for v, _ in _strings(ann, "Library")),
                        library_dirs=dirs["LibraryDirectory"], span=ext.span)
