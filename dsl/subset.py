"""What a parsed file may not hold although it parses: Modelica classes outside the .mdl
language (operator classes, expandable connectors) and inverse annotations not written as
``inverse(inputs={...}, outputs={...}, eta={...})`` with lists of names (docs/language.md).

The loader runs ``subset_errors`` on every file it parses.
"""
from __future__ import annotations

from . import ast
from .diagnostics import Diagnostic
from .inverse import read_inverse


def subset_errors(tree: ast.StoredDefinition) -> list[Diagnostic]:
    """The diagnostics of ``tree``'s classes, each class after the classes nested in it."""
    out: list[Diagnostic] = []
    for cls in tree.classes:
        _check_class(cls, out)
    return out


def _check_class(cls: ast.ClassDef, out: list[Diagnostic]) -> None:
    for nested in cls.classes:
        _check_class(nested, out)
    read_inverse(cls.annotation, lambda message, span: out.append(Diagnostic(message, span)))
    if cls.kind == "operator" or cls.expandable:
        what = "'operator' classes" if cls.kind == "operator" else "expandable connectors"
        out.append(Diagnostic(f"{what} are not part of the .mdl language (docs/language.md)", cls.name_span))
