"""``inner`` and ``outer`` elements (Modelica specification 5.4), for :mod:`.flatten`: an element
declared ``outer`` in an instance is no element of its own but the element of the same name
declared ``inner`` in the nearest enclosing instance (a shared ambient temperature, a world or
ground component and its connectors). The flattener keeps a stack of the enclosing instances'
inner elements (name -> flat name); an outer element without an inner one, or with a
modification, is a located error (other tools add a default inner element with a warning: we do
not); ``inner outer`` elements are refused by name."""
from __future__ import annotations

from collections.abc import Mapping

from mdlsim.dsl import ast


def is_inner(component: ast.Component) -> bool:
    return component.prefixes is not None and component.prefixes.inner


def is_outer(component: ast.Component) -> bool:
    return component.prefixes is not None and component.prefixes.outer


def _join(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name


class InnerScopes:
    """The inner elements of the instances being instantiated, outermost first."""

    def __init__(self) -> None:
        self.stack: list[dict[str, str]] = []

    def clear(self) -> None:
        self.stack.clear()

    def push(self, elements: Mapping, prefix: str) -> None:
        """Enter an instance (``prefix``) with ``elements`` (name -> Element): its inner ones."""
        self.stack.append({name: (_join(prefix, name), el) for name, el in elements.items()
                           if is_inner(el.component)})

    def pop(self) -> None:
        self.stack.pop()

    def outers(self, elements: Mapping, prefix: str, report, missing) -> dict[str, tuple]:
        """The outer elements of an instance (``prefix``) entered next, each with the flat name and
        the Element of the inner element it stands for; ``report(message, span)`` for an error,
        ``missing`` (the same arguments) for an outer element without an inner one."""
        found: dict[str, str] = {}
        for name, el in elements.items():
            comp = el.component
            if not is_outer(comp):
                continue
            if is_inner(comp):
                report(f"'inner outer' elements are not supported ('{name}'): declare it 'inner' in the "
                       "model that shares it and 'outer' in the ones that use it", comp.prefixes.span)
                continue
            target = next((scope[name] for scope in reversed(self.stack) if name in scope), None)
            if target is None:
                where = f"'{prefix}'" if prefix else "the model itself"
                missing(f"the outer element '{name}' of {where} has no inner element: no enclosing instance "
                       f"declares 'inner {comp.type_name} {name}' (Modelica 5.4; mdlc adds no default)",
                       comp.name_span)
                continue
            found[name] = target
        return found


def check_unmodified(outers: Mapping[str, tuple], elements: Mapping, modifications: Mapping, report) -> None:
    """An outer element takes no value and no modification (Modelica 5.4): they belong to the
    inner element."""
    for name in outers:
        comp = elements[name].component
        mod = modifications.get(name)
        if comp.binding is not None or comp.modifications or (mod is not None and (mod.value is not None
                                                                                  or mod.children)):
            span = comp.binding.span if comp.binding is not None else \
                (mod.span if mod is not None and (mod.value is not None or mod.children) else comp.name_span)
            report(f"the outer element '{name}' cannot be given a value or a modification (Modelica 5.4): "
                   f"give it to the inner element '{outers[name][0]}'", span)


def check_fit(name: str, outer_el, inner_el, types, report) -> bool:
    """The inner element must fit the outer one (Modelica 5.4: its type a subtype of the outer's):
    a parameter or constant outer element needs one of the inner element too; a built-in type
    needs a built-in type; a class needs a class with (at least) the outer class's elements.
    ``types(element) -> (class, element names)``, (None, ()) where the type does not resolve
    (reported there)."""
    outer, inner = outer_el.component, inner_el.component
    fixed = ("parameter", "constant")
    if outer.variability in fixed and inner.variability not in fixed:
        report(f"the outer element '{name}' is a {outer.variability}, but the inner element it stands for "
               f"is not (declared at line {inner.span.line}): declare it 'inner {outer.variability}'", outer.name_span)
        return False
    (outer_rc, outer_names), (inner_rc, inner_names) = types(outer_el), types(inner_el)
    if outer_rc is None or inner_rc is None or outer_rc.name == inner_rc.name:
        return True
    if outer_rc.is_builtin != inner_rc.is_builtin:
        report(f"the outer element '{name}' is of type '{outer.type_name}', but the inner element it stands "
               f"for is of type '{inner.type_name}'", outer.type_span)
        return False
    lacking = [n for n in outer_names if n not in inner_names]
    if lacking:
        report(f"the inner element '{name}' of type '{inner.type_name}' does not fit the outer element of type "
               f"'{outer.type_name}': it has no element {', '.join(repr(n) for n in lacking)}", outer.type_span)
    return not lacking
