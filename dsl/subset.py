"""What a parsed file may not hold although it parses: Modelica classes outside the .mdl
language (operator classes, expandable connectors), inverse annotations not written as
``inverse(inputs={...}, outputs={...}, eta={...})`` with lists of names, and the equations and
statements the compiler does not take yet (when-statements of functions, calls as statements)
(docs/language.md); and the constructs that parse but that the compiler does not handle yet
(``pending_errors``).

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
    if cls.kind != "function":       # a function's inverse(...) annotation is Modelica's own
        read_inverse(cls.annotation, lambda message, span: out.append(Diagnostic(message, span)))
    if cls.kind == "operator" or cls.expandable:
        what = "'operator' classes" if cls.kind == "operator" else "expandable connectors"
        out.append(Diagnostic(f"{what} are not part of the .mdl language (docs/language.md)", cls.name_span))
    for item in cls.equations + cls.initial_equations + cls.algorithms:
        if cls.kind == "function" and isinstance(item, ast.CallStatement) and item.call.name == "assert":
            continue                 # assert(...) in a function: the compiler's (compiler.function_asserts)
        if isinstance(item, ast.WhenStatement) and cls.kind != "function":
            continue                 # a model's: compiler.when_statements
        message = _not_yet(item)
        if message:
            out.append(Diagnostic(message, item.span))


#: the statements that parse but are not compiled yet, and what they are called (when-equations,
#: reinit, assert and terminate as equations are the compiler's: compiler.when_clauses)
_NOT_YET = {
    ast.WhenStatement: "a when-statement is not allowed in a function (Modelica 12.2)",
}


def _not_yet(item) -> str | None:
    if type(item) in _NOT_YET:
        return _NOT_YET[type(item)]
    if isinstance(item, ast.CallStatement):
        return f"'{item.call.name}(...)' as a statement is not supported yet"
    return None


#: constructs the parser reads that the compiler does not handle yet, by node type (none at present:
#: break and return, in functions and in models' algorithm sections, are the compiler's)
_PENDING: dict[type, str] = {}


def pending_errors(tree: ast.StoredDefinition) -> list[Diagnostic]:
    """The constructs of ``tree`` that parse but that the compiler does not handle yet, each with
    its place (``_PENDING``, inner/outer classes,
    conditional components in functions, external functions and 'class extends')."""
    out: list[Diagnostic] = []
    for cls in tree.classes:
        _pending(cls, out)
    return out


def _pending(cls: ast.ClassDef, out: list[Diagnostic]) -> None:
    def refuse(what: str, span: ast.Span) -> None:
        out.append(Diagnostic(f"{what} are not supported yet", span))

    for nested in cls.classes:
        _pending(nested, out)
    if cls.external is not None and cls.external.language not in ("C", ""):
        refuse(f"external \"{cls.external.language}\" functions (external \"C\" ones are supported)",
               cls.external.span)
    if cls.extends_class:
        refuse("'class extends' definitions", cls.name_span)
    if cls.short_prefix is not None and cls.short_prefix.dims:
        refuse("array types in short class definitions", cls.name_span)
    for element in cls.classes:      # inner and outer components: compiler.inner_outer
        if element.prefixes is not None:
            words = [w for w in ("inner", "outer") if getattr(element.prefixes, w)]
            if words:
                refuse(f"'{words[0]}' classes", element.prefixes.span)
    for comp in cls.components if cls.kind == "function" else ():
        if comp.condition is not None:
            refuse("conditional components (declared with 'if') in functions", comp.condition.span)
    seen: set[int] = set()
    for node in _nodes((cls.components, cls.extends, cls.equations, cls.initial_equations, cls.algorithms,
                        cls.short_modifications)):
        what = _PENDING.get(type(node)) if cls.kind != "function" else None
        if what is not None and id(node) not in seen:
            seen.add(id(node))
            refuse(what, node.span)


def _nodes(value):
    """Every AST node in ``value`` (nodes, tuples of them), depth first."""
    stack = [value]
    while stack:
        v = stack.pop()
        if isinstance(v, (tuple, list)):
            stack.extend(v)
        elif hasattr(v, "__dataclass_fields__") and not isinstance(v, (ast.ClassDef, ast.Span)):
            yield v
            stack.extend(getattr(v, f) for f in v.__dataclass_fields__ if f != "span")
