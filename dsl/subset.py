"""What a parsed file may not hold although it parses: Modelica classes outside the .mdl
language (operator classes, expandable connectors), inverse annotations not written as
``inverse(inputs={...}, outputs={...}, eta={...})`` with lists of names, and the equations and
statements the compiler does not take yet (if- and when-equations, reinit, assert, terminate)
(docs/language.md).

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
    for item in cls.equations + cls.initial_equations + cls.algorithms:
        message = _not_yet(item)
        if message:
            out.append(Diagnostic(message, item.span))


#: the equations and statements that parse but are not compiled yet, and what they are called
_NOT_YET = {
    ast.IfEquation: "if-equations are not supported yet: write each equation with an if-expression "
                    "(y = if c then a else b)",
    ast.WhenEquation: "'when' (events) is not supported yet; use an if-expression",
    ast.WhenStatement: "'when' (events) is not supported yet; use an if-expression",
}


def _not_yet(item) -> str | None:
    if type(item) in _NOT_YET:
        return _NOT_YET[type(item)]
    if isinstance(item, (ast.CallEquation, ast.CallStatement)):
        return f"'{item.call.name}(...)' as an equation or statement is not supported yet"
    return None
