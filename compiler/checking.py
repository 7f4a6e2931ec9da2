"""``mdlc check``: parse files, load and resolve every name, collect every diagnostic."""
from __future__ import annotations

from pathlib import Path

from dsl.diagnostics import Diagnostic, MdlError
from dsl.loader import Loader, ResolvedClass

from .flatten import Flattener


def _walk(rc: ResolvedClass):
    yield rc
    for nested in rc.cls.classes:
        child = ResolvedClass(f"{rc.name}.{nested.name}", nested, rc.file, rc.name, rc.roots,
                              rc.enclosing + (rc,))
        yield from _walk(child)


def check_class(flattener: Flattener, rc: ResolvedClass) -> None:
    """Resolve everything in one class; problems go to ``flattener.sink``."""
    kind = rc.cls.kind
    if kind == "package":
        return
    if kind == "function":
        flattener.function(rc.name, rc, rc.cls.name_span)
        return
    if kind == "type":
        flattener.contents(rc)
        return
    sub = Flattener(flattener.loader)
    try:
        sub.flatten(rc)
    except MdlError as err:
        flattener.sink.extend(err)


def check_files(files, paths=()) -> tuple[list[Diagnostic], list[str]]:
    """All diagnostics for ``files``, and a one-line summary per file when there are none."""
    loader = Loader(paths)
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
        flattener = Flattener(loader)
        count = 0
        for top in classes:
            for rc in _walk(top):
                check_class(flattener, rc)
                count += 1
        seen = set()
        for d in flattener.sink.items:
            key = (d.message, d.location)
            if key not in seen:
                seen.add(key)
                diagnostics.append(d)
        if not flattener.sink.items:
            names = ", ".join(f"{c.cls.kind} {c.name}" for c in classes)
            summary.append(f"{file}: ok ({names})")
    return diagnostics, summary
