"""The inverse annotation of a class, read into an ``InverseSpec``.

``annotation(inverse(inputs={u}, outputs={y}, eta={z}))`` names the inputs to solve for, the
outputs that are prescribed and the zero-dynamics coordinates; each field is optional. A name may
be an array element (``T[3]``) or a whole array (``T``: all its elements, in order).
"""
from __future__ import annotations

from typing import Callable

from . import ast
from .diagnostics import suggest

INVERSE_FIELDS = ("inputs", "outputs", "eta")

Report = Callable[[str, ast.Span], None]


def _ignore(message: str, span: ast.Span) -> None:
    """A ``Report`` that drops what it is told."""


def read_inverse(annotation: ast.Annotation | None, report: Report = _ignore) -> ast.InverseSpec | None:
    """The ``InverseSpec`` of a class's annotation, None when it has no inverse annotation.

    What is wrong in it (a field that is unknown, given twice or not a list of names) is told to
    ``report`` with its place, and left out of the spec.
    """
    mod = annotation.get("inverse") if annotation is not None else None
    if mod is None:
        return None
    if mod.value is not None:
        report("inverse annotation must be written inverse(inputs={...}, outputs={...}, eta={...})", mod.span)
    fields: dict[str, tuple[str, ...]] = {}
    spans: list[tuple[str, str, ast.Span]] = []
    for sub in mod.nested:
        if sub.name not in INVERSE_FIELDS:
            report(f"unknown field '{sub.name}' in inverse annotation{suggest(sub.name, INVERSE_FIELDS)}; "
                   "expected inputs, outputs or eta", sub.span)
        elif sub.name in fields:
            report(f"'{sub.name}' is given twice in the inverse annotation", sub.span)
        else:
            names = _field_names(sub, report)
            if names is not None:
                fields[sub.name] = tuple(name for name, _ in names)
                spans.extend((sub.name, name, span) for name, span in names)
    return ast.InverseSpec(fields.get("inputs"), fields.get("outputs"), fields.get("eta"), mod.span, tuple(spans))


def _field_names(sub: ast.Modification, report: Report) -> list[tuple[str, ast.Span]] | None:
    """The names, with their spans, that the field ``sub`` lists (None when it is not a list)."""
    value = sub.value
    if isinstance(value, ast.ComponentRef):
        value = ast.ArrayLit((value,), value.span)
    if not isinstance(value, ast.ArrayLit) or sub.nested:
        report(f"inverse annotation field '{sub.name}' must be a list of variable names, e.g. {sub.name}={{v}}",
               sub.value.span if sub.value is not None else sub.span)
        return None
    names = []
    for element in value.elements:
        name = _element_name(element) if isinstance(element, ast.ComponentRef) else None
        if name is not None:
            names.append((name, element.span))
        else:
            report(f"inverse annotation field '{sub.name}' must list variable names, not expressions",
                   getattr(element, "span", sub.span))
    return names


def _element_name(ref: ast.ComponentRef) -> str | None:
    """The flat name a reference stands for: ``v``, ``engine.omega``, an array element with integer
    subscripts ``T[3]``, ``A[2,3]``, ``r[2].v`` (a whole array ``T`` stands for all its elements);
    None for other subscripts."""
    parts = []
    for part in ref.parts:
        subs = part.subscripts
        if not all(isinstance(s, ast.Number) and s.is_integer for s in subs):
            return None
        parts.append(part.name + (f"[{','.join(s.text for s in subs)}]" if subs else ""))
    return ".".join(parts)
