"""Flattening: instantiate a model into a flat list of variables and equations.

``flatten(loader, classref)`` expands ``extends`` (with modifiers), instantiates components with
their nested modifiers (outer modifiers win over inner ones, as in Modelica), expands parameter
arrays with constant indices into scalars (``i[2]``), turns ``connect`` into equality of
potentials and a zero sum of flows per connection set (unconnected flows are zero), and resolves
user functions. Names in the result are fully qualified (``engine.flange_b.tau``). Every problem
found is collected, so that a model with several mistakes reports all of them.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Iterable, Mapping

import numpy as np

from mdlsim.dsl import ast
from mdlsim.dsl.ast import Span
from mdlsim.dsl.diagnostics import DiagnosticSink, MdlError, suggest
from mdlsim.dsl.loader import BUILTIN_TYPES, MODELICA, SUBSET_DOC, Loader, ResolvedClass, Scope
from mdlsim.stdlib import MDL_ROOT

from .array_builtins import BuiltinScalariser
from .arrays import MAX_ELEMENTS, ArrayError, Shapes, element_name, number, substitute
from . import algorithm_functions, algorithms, clock_partitions, conditional, if_equations, when_statements
from .clock_inference import CLOCKED_OPERATORS
from .external_clauses import external_clause
from .integer_events import held_integers
from .inner_outer import InnerScopes, check_fit, check_unmodified, is_outer
from .ir import FlatEquation, FlatFunction, FlatModel, FlatVariable, FlatWhen
from .when_clauses import WhenFlattener

#: attributes a modifier may set on a Real/Integer/Boolean variable
ATTRIBUTES = ("start", "fixed", "min", "max", "unit", "nominal", "displayUnit", "quantity",
              "stateSelect", "unbounded")
#: functions and operators every model may call
BUILTIN_FUNCTIONS = {
    "der": 1, "sqrt": 1, "exp": 1, "log": 1, "log10": 1, "sin": 1, "cos": 1, "tan": 1, "asin": 1,
    "acos": 1, "atan": 1, "atan2": 2, "sinh": 1, "cosh": 1, "tanh": 1, "abs": 1, "sign": 1, "min": 2,
    "max": 2, "noEvent": 1, "smooth": 2, "initial": 0, "integer": 1, "floor": 1, "ceil": 1,
    "pre": 1, "edge": 1, "change": 1, "sample": 2, "terminal": 0, "div": 2, "mod": 2, "rem": 2, "table1D": 3,
    "table2D": 5, "semiLinear": 3, "delay": 2,
}
#: Modelica's built-in operators that are not supported: each refused at its call by name, with why
UNSUPPORTED_OPERATORS = {
    "spatialDistribution": "it needs the history of a transported quantity",
    "cardinality": "it counts connections, which flattening does not keep (deprecated in Modelica)",
    "inStream": "stream connectors are not supported", "actualStream": "stream connectors are not supported",
    "getInstanceName": "instance names are not kept",
    "noClock": "a clocked value read without its clock: only periodic clocks and their conversion operators "
               "(sample, hold, previous, subSample, superSample, shiftSample) are supported",
    "backSample": "its value at a tick is the one its argument has at a later tick (it undoes a shiftSample): only "
                  "sample, hold, previous, subSample, superSample and shiftSample are supported",
    **{op: "state machines, Modelica chapter 17, are not supported"
       for op in ("transition", "initialState", "activeState", "ticksInState", "timeInState")},
}
#: homotopy(actual, simplified): the simulation uses the actual expression (Modelica 3.7.4)
HOMOTOPY_ARGUMENTS = ("actual", "simplified")
BUILTIN_NAMES = ("time",)
#: how many bindings of one parameter to another are followed to decide a structural condition
MAX_BINDING_DEPTH = 50
#: the array functions of Modelica 10.3 (their arguments are checked when the arrays are expanded)
ARRAY_FUNCTIONS = frozenset(("sum", "product", "size", "ndims", "zeros", "ones", "fill", "identity", "linspace",
                             "transpose", "cat", "scalar", "vector"))


def is_external_object(rc: ResolvedClass) -> bool:
    """Whether ``rc`` is an external-object class (extends ExternalObject, Modelica 12.9.7)."""
    return not rc.is_builtin and any(b.base == "ExternalObject" for b in rc.cls.extends)


# ============================================================================ modifications

@dataclass
class ModNode:
    """The effective modification of one element, values already qualified (flat)."""

    value: ast.Expr | None = None
    span: Span | None = None
    children: dict[str, "ModNode"] = field(default_factory=dict)
    used: bool = False
    #: ``redeclare Y x``: the new declaration of this element and the class it is written in
    redeclared: "tuple[ast.Component, ResolvedClass] | None" = None
    #: ``redeclare model X = W``: the classes this element's instance sees under the names X
    classes: dict[str, ResolvedClass] = field(default_factory=dict)


def merge(high: ModNode | None, low: ModNode | None) -> ModNode | None:
    """Outer modifications (high) override inner ones (low)."""
    if high is None:
        return low
    if low is None:
        return high
    out = ModNode(high.value if high.value is not None else low.value,
                  high.span if high.value is not None else low.span,
                  redeclared=high.redeclared or low.redeclared, classes={**low.classes, **high.classes})
    for name in list(low.children) + [n for n in high.children if n not in low.children]:
        out.children[name] = merge(high.children.get(name), low.children.get(name))
    return out


# ============================================================================ class contents

@dataclass(kw_only=True)
class Element:
    """A declared component and the class that declares it (for name lookup)."""

    component: ast.Component
    owner: ResolvedClass


@dataclass(kw_only=True)
class Contents:
    """A class's elements and equations, inherited ones included (in Modelica's order)."""

    cls: ResolvedClass
    elements: dict[str, Element]
    extends_mods: list[tuple[ast.Modification, ResolvedClass]]
    equations: list[tuple[ast.EquationItem, ResolvedClass]]
    initial_equations: list[tuple[ast.EquationItem, ResolvedClass]]
    inverse: ast.InverseSpec | None
    kind: str
    short_base: ResolvedClass | None = None         # type X = Real(...)
    short_mods: tuple[ast.Modification, ...] = ()
    algorithms: list[tuple[tuple[ast.Statement, ...], ResolvedClass]] = field(default_factory=list)
    classes: dict[str, ResolvedClass] = field(default_factory=dict)   # ``redeclare model X = W`` elements


@dataclass(frozen=True, kw_only=True)
class _Instance:
    """One element being instantiated: its declaration, the class declaring it, its flat name, the
    effective modification, and whether the top model declares it."""

    comp: ast.Component
    owner: ResolvedClass
    name: str
    mod: ModNode | None
    top_level: bool
    table: "_NameTable | None" = None       # the names of the instance that declares it
    classes: Mapping[str, ResolvedClass] = field(default_factory=dict)   # redeclared classes it sees


class Flattener:
    """Flattens model classes of one loader; ``sink`` collects the problems found."""

    def __init__(self, loader: Loader):
        self.loader = loader
        self.sink = DiagnosticSink()
        self._contents: dict[str, Contents] = {}
        self._functions: dict[str, FlatFunction] = {}
        self._function_stack: list[str] = []
        self.constants_in_progress: set[str] = set()     # package constants being evaluated (cycles)
        #: flat base name of each array variable -> its dimensions
        self.array_dims: dict[str, tuple[int, ...]] = {}
        #: array components declared in an instance but not instantiated yet (flat name -> instance):
        #: an extends-modifier of the class may use one (extends Base(A = S), S declared after)
        self._declared_arrays: dict[str, _Instance] = {}
        #: Boolean and Integer parameters declared in an instance but not instantiated yet (flat name ->
        #: element, its outer modification, the instance's names): a condition may use one
        self._declared_flags: dict[str, tuple[Element, ModNode | None, "_NameTable"]] = {}
        #: parameters of those that decided a structural condition: constants when instantiated
        self._fixed_later: set[str] = set()
        #: the inner elements of the enclosing instances (Modelica 5.4)
        self.inners = InnerScopes()
        #: outer elements without an inner one are errors, unless ``open_outers`` (``mdlc check`` of
        #: a class that is a component of others): then their messages are kept in ``missing_inners``
        self.open_outers = False
        self.missing_inners: list[str] = []
        self.arrays = BuiltinScalariser(Shapes(self._array_dims, self._constant_binding, self._result_dims))

    def _array_dims(self, name: str) -> tuple[int, ...] | None:
        """The dimensions of the array variable ``name``, also of one declared but not yet
        instantiated (from its declaration; None where they cannot be known yet)."""
        dims = self.array_dims.get(name)
        inst = self._declared_arrays.get(name) if dims is None else None
        if inst is None or any(isinstance(d, ast.ComponentRef) and d.dotted == ":" for d in inst.comp.dims):
            return dims
        try:
            return self._dimensions(inst, None)
        except ArrayError:
            return None

    def _result_dims(self, call: ast.Call) -> tuple[int, ...] | None:
        """The dimensions of the array output of a user function's call (its sizes, expressions
        of the inputs, evaluated with the call's arguments); None for a scalar output."""
        func = self._functions.get(call.name)
        if func is None or call.output >= len(func.outputs):
            return None
        dims = dict(func.array_variables).get(func.outputs[call.output])
        if dims is None:
            return None
        given = {name: arg for (name, _), arg in zip(func.inputs, call.args)}
        given.update({n.name: n.value for n in call.named_args})
        given.update({name: d for name, d in func.inputs if name not in given and d is not None})
        return tuple(self.arrays.integer(substitute(d, given)) for d in dims)

    def _constant_binding(self, name: str) -> ast.Expr | None:
        """The value of the parameter or constant of flat name ``name`` (sizes, ranges, indices)."""
        var = self.var_index.get(name) if hasattr(self, "var_index") else None
        if var is None or var.variability not in ("parameter", "constant"):
            return None
        return var.binding

    # ----------------------------------------------------------------- contents with extends
    def contents(self, rc: ResolvedClass, stack: tuple[str, ...] = (), span: Span | None = None) -> Contents:
        """The elements and equations of ``rc``, inherited ones included (cached per class)."""
        if rc.name in stack:
            cycle = " -> ".join(stack[stack.index(rc.name):] + (rc.name,))
            raise MdlError(_diag(f"extends cycle: {cycle}", span, rc.file))
        cached = self._contents.get(rc.name)
        if cached is not None and cached.cls.file == rc.file:
            return cached
        cls = rc.cls
        short_base = None
        if cls.short_base is not None:
            short_base = self.loader.lookup(cls.short_base, _outer_scope(rc), cls.name_span)
            if not short_base.is_builtin:
                contents = self._short_class(rc, short_base, stack)
                self._contents[rc.name] = contents
                return contents
        contents = Contents(cls=rc, elements={}, extends_mods=[], equations=[], initial_equations=[],
                            inverse=cls.inverse, kind=cls.kind, short_base=short_base,
                            short_mods=cls.short_modifications)
        for ext in cls.extends:
            self._inherit(contents, ext, stack)
        for nested in cls.classes:
            if nested.prefixes is not None and nested.prefixes.redeclare:     # redeclare model X = W
                contents.classes[nested.name] = self.loader.lookup(nested.name, rc.inner_scope, nested.name_span)
        for comp in cls.components:
            if comp.name in contents.elements and comp.prefixes is not None and comp.prefixes.redeclare:
                contents.elements[comp.name] = Element(component=comp, owner=rc)     # redeclare Y x
                continue
            if comp.name in contents.elements:
                first = contents.elements[comp.name]
                where = f" (first declared at line {first.component.span.line})" \
                    if first.component.span.file == comp.span.file else f" (inherited from {first.owner.name})"
                self.sink.add(f"duplicate declaration of '{comp.name}'{where}", comp.name_span)
                continue
            contents.elements[comp.name] = Element(component=comp, owner=rc)
        contents.equations.extend((e, rc) for e in cls.equations)
        contents.initial_equations.extend((e, rc) for e in cls.initial_equations)
        if cls.kind != "function":
            contents.algorithms.extend((section, rc) for section in cls.algorithm_sections)
        self._contents[rc.name] = contents
        return contents

    def _short_class(self, rc: ResolvedClass, base_rc: ResolvedClass, stack: tuple[str, ...]) -> Contents:
        """``type X = Base(modifiers)`` of a class: Base's contents under X's modifiers."""
        cls = rc.cls
        base = self.contents(base_rc, stack + (rc.name,), cls.name_span)
        contents = Contents(cls=rc, elements=dict(base.elements), extends_mods=list(base.extends_mods),
                            equations=list(base.equations), initial_equations=list(base.initial_equations),
                            inverse=cls.inverse or base.inverse, kind=cls.kind, short_base=base.short_base,
                            short_mods=cls.short_modifications + base.short_mods, algorithms=list(base.algorithms))
        if base.short_base is None:
            contents.extends_mods = list(base.extends_mods) + [(m, rc) for m in cls.short_modifications]
        return contents

    def _inherit(self, contents: Contents, ext: ast.Extends, stack: tuple[str, ...]) -> None:
        """Add what the base class of ``ext`` holds to ``contents`` (problems go to the sink)."""
        rc, cls = contents.cls, contents.cls.cls
        try:
            base_rc = self.loader.lookup(ext.base, rc.inner_scope, ext.span)
        except MdlError as err:
            self.sink.extend(err)
            return
        if base_rc.is_builtin:
            self.sink.add(f"cannot extend the built-in type '{ext.base}'", ext.span)
            return
        if base_rc.cls.kind in ("package", "function") and base_rc.cls.kind != cls.kind:
            self.sink.add(f"'{rc.name}' is a {cls.kind} and cannot extend the {base_rc.cls.kind} "
                          f"'{base_rc.name}'", ext.span)
            return
        try:
            base = self.contents(base_rc, stack + (rc.name,), ext.span)
        except MdlError as err:
            self.sink.extend(err)
            return
        for name, el in base.elements.items():
            if name in contents.elements:
                self.sink.add(f"'{name}' is inherited twice (from '{base_rc.name}' and another base class)",
                              ext.span)
            contents.elements[name] = el
        contents.extends_mods.extend(base.extends_mods)
        contents.extends_mods.extend((m, rc) for m in ext.modifications)
        contents.equations.extend(base.equations)
        contents.initial_equations.extend(base.initial_equations)
        contents.algorithms.extend(base.algorithms)
        contents.classes = {**base.classes, **contents.classes}
        contents.inverse = contents.inverse or base.inverse
        if base.short_base is not None and contents.short_base is None:
            contents.short_base = base.short_base

    # ----------------------------------------------------------------- instantiation
    def flatten(self, rc: ResolvedClass) -> FlatModel:
        """Instantiate the model class ``rc``; raises with every diagnostic found."""
        self.variables: list[FlatVariable] = []
        self.var_index: dict[str, FlatVariable] = {}
        #: the names the sizes of arrays refer to (parameters fixed by the compile)
        self.size_names: set[str] = set()
        self.equations: list[FlatEquation] = []
        self.initial: list[FlatEquation] = []
        self.whens: list[FlatWhen] = []
        self.connectors: dict[str, tuple[str, list[tuple[str, bool]]]] = {}   # name -> (class, [(var, flow)])
        self.connects: list[tuple[str, bool, str, bool, Span]] = []            # a, a_inside, b, b_inside
        self.instances: dict[str, str] = {"": rc.name}                          # prefix -> class name
        self.pending_refs: list[tuple[str, Span, str]] = []                     # flat name, span, local name
        self.unresolved: set[str] = set()       # components already reported (unknown type, ...): not again
        self.pending_connectors: list[tuple[str, Span, str]] = []              # flat name, span, as written
        self.removed: dict[str, str] = {}       # conditional components whose condition is false -> it
        self.clock_values: dict[str, ast.Expr] = {}   # Clock c = Clock(0.1): c -> its clock (qualified)
        self.array_dims.clear()
        self._declared_flags.clear()
        self._fixed_later.clear()
        self.inners.clear()
        self.missing_inners.clear()
        try:
            top = self.contents(rc)
        except MdlError as err:
            self.sink.extend(err)
            self.sink.raise_if_any()
            raise
        if top.kind in ("package", "function", "type"):
            raise MdlError(_diag(f"'{rc.name}' is a {top.kind}, not a model: there is nothing to simulate",
                                 rc.cls.name_span, rc.file))
        self._instantiate(rc, "", None, (), top_level=True)
        self._expand_connections()
        self._check_connectors()
        self._check_references()
        self.sink.raise_if_any()
        equations, partitions, added = clock_partitions.partitions(tuple(self.equations), self.var_index,
                                                                   self.sink, self.clock_values)
        for var in added:
            self._add_variable(var)
        clock_partitions.refuse_in_when(tuple(self.whens), tuple(self.initial), self.sink)
        self.sink.raise_if_any()
        model = FlatModel(name=rc.name, file=rc.file, variables=tuple(self.variables), partitions=partitions,
                          equations=equations, initial_equations=tuple(self.initial),
                          functions=tuple(self._functions[k] for k in sorted(self._functions)),
                          inverse=top.inverse, description=rc.cls.description, connections=len(self.connects),
                          whens=tuple(self.whens))
        return held_integers(model, _source_text)

    def _instantiate(self, rc: ResolvedClass, prefix: str, outer: ModNode | None, stack: tuple[str, ...],
                     top_level: bool = False, span: Span | None = None) -> None:
        """The elements and equations of an instance of ``rc`` named ``prefix``, under ``outer``
        (the modification); its outer elements stand for the enclosing instances' inner ones."""
        if rc.name in stack:
            self.sink.add(f"'{rc.name}' contains itself (through component '{prefix}')", span)
            return
        try:
            contents = self.contents(rc)
        except MdlError as err:
            self.sink.extend(err)
            return
        if contents.kind in ("function", "package"):
            self.sink.add(f"'{rc.name}' is a {contents.kind} and cannot be used as the type of a component", span)
            self.unresolved.add(prefix)
            return
        table = _NameTable(self, contents, prefix)
        found = self.inners.outers(contents.elements, prefix, self.sink.add, self._missing_inner)
        found = {name: (flat, inner_el) for name, (flat, inner_el) in found.items()
                 if check_fit(name, contents.elements[name], inner_el, self._type_of, self.sink.add)}
        table.outer = {name: flat for name, (flat, _) in found.items()}
        self.unresolved.update(_join(prefix, name) for name, el in contents.elements.items()
                               if is_outer(el.component) and name not in table.outer)
        # modifications written in extends clauses, qualified in this instance
        ext_mods = ModNode()
        for mod, owner in contents.extends_mods:
            ext_mods = merge(_mod_tree_from(mod, table, owner), ext_mods)
        if outer is not None:
            for name, node in outer.children.items():
                if name not in contents.elements:
                    self.sink.add(_unknown_modifier(name, rc.name, contents.elements), node.span)
        if contents.kind == "connector" or contents.kind == "record":
            self.connectors[prefix] = (rc.name, [])
        classes = self._seen_classes(contents, ext_mods, outer)
        modifications = {name: merge(outer.children.get(name) if outer else None, ext_mods.children.get(name))
                         for name in contents.elements}
        check_unmodified(found, contents.elements, modifications, self.sink.add)
        own = {name: el for name, el in contents.elements.items() if not is_outer(el.component)}
        self._declare_arrays(own, prefix, top_level, table)
        self.inners.push(own, prefix)
        try:
            self._elements(own, modifications, (table, classes, stack + (rc.name,), top_level), contents)
            self._instance_equations(contents, table)
        finally:
            self.inners.pop()

    def _type_of(self, el: Element) -> tuple:
        """(the class of ``el``'s type, short classes followed; its element names) for the fit of an
        inner element to an outer one; (None, ()) where it does not resolve (reported)."""
        inst = _Instance(comp=el.component, owner=el.owner, name=f"<type of {el.component.name}>", mod=None,
                         top_level=False)
        type_rc, _, _ = self._resolve_type(inst)
        if type_rc is None or type_rc.is_builtin or type_rc.cls.enumeration is not None:
            return type_rc, ()
        try:
            return type_rc, tuple(self.contents(type_rc).elements)
        except MdlError as err:
            self.sink.extend(err)
            return None, ()

    def _missing_inner(self, message: str, span: Span) -> None:
        if self.open_outers:
            self.missing_inners.append(message)
        else:
            self.sink.add(message, span)

    def _elements(self, elements: dict, modifications: dict, where: tuple, contents: Contents) -> None:
        """The elements of an instance (its outer ones aside): ``where`` = (its name table, the
        classes it sees redeclared, the stack of classes, top level?)."""
        table, classes, stack, top_level = where
        for name, el in elements.items():
            self._declare_flag(el, modifications[name], _join(table.prefix, name), table)
        conditional = []          # decided after the others: their conditions name parameters
        for name, el in elements.items():
            modified = modifications[name]
            inst = replace(self._element_instance(el, modified, _join(table.prefix, name), top_level, table),
                           classes=classes)
            if inst.comp.condition is not None:
                conditional.append(inst)
            else:
                self._component(inst, stack, contents)
        for inst in conditional:
            if self._present(inst):
                self._component(inst, stack, contents)

    def _instance_equations(self, contents: Contents, table: "_NameTable") -> None:
        """The equations, initial equations and algorithm sections of an instance."""
        for item, owner in contents.equations:
            self._equation(item, owner, table, self.equations)
        for item, owner in contents.initial_equations:
            self._equation(item, owner, table, self.initial)
        for section, owner in contents.algorithms:
            self._algorithm(section, owner, table)

    def _algorithm(self, section: tuple, owner: ResolvedClass, table: "_NameTable") -> None:
        """An algorithm section: its equations (:mod:`.algorithms`) and its when-statements' clauses
        (:mod:`.when_statements`)."""
        read = algorithms.Section(qualify=lambda e: table.qualify(e, owner), expand=self.arrays.expand,
                                  unroll=self.arrays.unrolled, sink=self.sink, variable=self.var_index.get,
                                  function=self._functions.get)
        others, whens = when_statements.split(section)
        if algorithm_functions.needs_function(others):
            name = f"{owner.name}.algorithm#{sum(1 for f in self._functions if '.algorithm#' in f) + 1}"
            func, equations = algorithm_functions.lifted(others, read, name)
            self._functions[name] = func
        else:
            equations = algorithms.equations_of(others, read)
        self.equations += equations
        if whens:
            outside = {e.lhs.parts[0].name for e in equations}
            self.whens += when_statements.whens_of(whens, read, len(self.whens), outside)

    def _element_instance(self, el: Element, modified: ModNode | None, name: str, top_level: bool,
                          table: "_NameTable") -> _Instance:
        """One element of an instance under its modification (``modified``, outer over extends')."""
        if modified is not None and el.component.final and (modified.value is not None or modified.children):
            self.sink.add(f"'{el.component.name}' is declared final in '{el.owner.name}' and cannot be modified",
                          modified.span)
            modified = None
        constraint = _constraint_modification(el, table)
        if modified is not None and modified.redeclared is not None:
            return _redeclared(el, merge(modified, constraint), name, top_level, table)
        return _Instance(comp=el.component, owner=el.owner, name=name,
                         mod=merge(modified, merge(_declared_modification(el, table), constraint)),
                         top_level=top_level, table=table)

    def _declare_flag(self, el: Element, modified: ModNode | None, name: str, table: "_NameTable") -> None:
        comp = el.component
        if comp.type_name in ("Boolean", "Integer") and comp.variability in ("parameter", "constant") \
                and not comp.dims:
            self._declared_flags[name] = (el, modified, table)

    def _flag(self, name: str) -> FlatVariable | None:
        """The flat variable ``name``; for a Boolean or Integer parameter declared but not
        instantiated yet (``Resistor R(useHeatPort = use)`` above ``parameter Boolean use``), one
        with its value (qualified only here, where a condition needs it)."""
        var = self.var_index.get(name)
        if var is not None or name not in self._declared_flags:
            return var
        el, modified, table = self._declared_flags[name]
        mod = merge(modified, _declared_modification(el, table))
        return FlatVariable(name=name, type=el.component.type_name, variability=el.component.variability,
                            causality="local", binding=mod.value if mod is not None else None)

    def _present(self, inst: _Instance) -> bool:
        """Whether a conditional component (``HeatPort heatPort if useHeatPort``, Modelica 4.4.5)
        exists: its condition decided by the parameters it names, which become constants. A
        removed one is remembered (its connect() equations are dropped, any other use refused)."""
        cond = inst.comp.condition
        try:
            value, used = conditional.decide(inst.table.qualify(cond, inst.owner), self._flag)
        except conditional.ConditionError as err:
            self.sink.add(f"the condition of the conditional component '{inst.comp.name}' must be a Boolean "
                          f"parameter expression: {err}", cond.span)
            self.unresolved.add(inst.name)
            return False
        self._fix_parameters(used)
        if not value:
            self.removed[inst.name] = _source_text(cond.span) or inst.comp.name
        return value

    def _removed(self, flat: str) -> str | None:
        """The removed conditional component ``flat`` is (inside), None if it is in none."""
        parts = flat.split(".")
        for k in range(1, len(parts) + 1):
            prefix = ".".join(parts[:k])
            for name in (prefix, prefix.split("[")[0]):
                if name in self.removed:
                    return name
        return None

    def _declare_arrays(self, elements: dict, prefix: str, top_level: bool, table) -> None:
        """The array parameters and constants of an instance (``elements``), before any element is
        instantiated: their sizes are known to the modifiers of its extends clauses (``_array_dims``)."""
        for name, el in elements.items():
            if el.component.dims and el.component.variability in ("parameter", "constant"):
                self._declared_arrays[_join(prefix, name)] = _Instance(
                    comp=el.component, owner=el.owner, name=_join(prefix, name), mod=None, top_level=top_level,
                    table=table)

    def _seen_classes(self, contents: Contents, ext_mods: ModNode, outer: ModNode | None) -> dict:
        """The classes an instance's components see under redeclared names (``redeclare model X
        = W``); a redeclared function or package is refused (its uses are not components)."""
        classes = {**contents.classes, **ext_mods.classes, **(outer.classes if outer else {})}
        for name, rc in list(classes.items()):
            if rc.cls.kind in ("function", "package"):
                self.sink.add(f"redeclaring the {rc.cls.kind} '{name}' is not supported (models, blocks, "
                              "connectors, records and types can be redeclared)", rc.cls.name_span)
                del classes[name]
        return classes

    def _component(self, inst: _Instance, stack: tuple[str, ...], parent: Contents) -> None:
        """A variable of a built-in type (through short type definitions), or a nested instance."""
        comp, name = inst.comp, inst.name
        if comp.type_name == "Clock":
            self._clock_variable(inst)
            return
        type_rc, type_mods, chain = self._resolve_type(inst)
        if type_rc is None:
            return
        enumeration = not type_rc.is_builtin and type_rc.cls.enumeration is not None
        if is_external_object(type_rc):
            self._external_object(inst, type_rc)
            return
        if type_rc.is_builtin or enumeration:       # a variable of an enumeration type: its literal's number
            mod = inst.mod
            for m, trc in type_mods:
                mod = merge(mod, _mod_tree_from(m, _NameTable(self, None, ""), trc))
            comp = _with_short_prefixes(comp, chain)
            self._scalar(replace(inst, comp=comp, mod=mod), "Integer" if enumeration else type_rc.name)
            if name not in self.var_index and name not in self.array_dims:
                self.unresolved.add(name)       # rejected with a diagnostic
            elif any(c.cls.kind == "connector" for c in chain):
                # connector RealInput = input Real: a connector that is one variable (each element
                # of an array of them, RealInput u[n], one connector: connect(c.y, sum.u[2]))
                dims = self.array_dims.get(name)
                elements = [element_name(name, tuple(i + 1 for i in k)) for k in np.ndindex(*dims)] if dims \
                    else [name]
                for element in elements:
                    self.connectors[element] = (chain[0].name, [("", comp.flow)])
            return
        for m, trc in type_mods:      # model Fast = Decay(k = 3): the short class's modifiers
            inst = replace(inst, mod=merge(inst.mod, _mod_tree_from(m, _NameTable(self, None, ""), trc)))
        if comp.dims:
            try:
                self._component_array(inst, type_rc, stack, parent)
            except ArrayError as err:
                self.sink.add(err.message, err.span or comp.name_span)
                self.unresolved.add(name)
            return
        if inst.mod is not None and inst.mod.value is not None:
            self.sink.add(f"component '{comp.name}' of type '{comp.type_name}' cannot be given a value; "
                          "modify its elements instead, e.g. " f"{comp.name}(x=...)", inst.mod.span)
        self.instances[name] = type_rc.name
        if parent.kind in ("connector", "record") and name.rpartition(".")[0] in self.connectors:
            self.sink.add("connectors containing other connectors or records are not supported", comp.span)
        self._instantiate(type_rc, name, inst.mod, stack, top_level=False, span=comp.span)

    def _external_object(self, inst: _Instance, type_rc: ResolvedClass) -> None:
        """``parameter VectorTable t = VectorTable(...)``: a parameter whose value is what the
        constructor returns (a handle of the object, which the external functions take)."""
        comp = inst.comp
        value = inst.mod.value if inst.mod is not None else None
        if comp.variability not in ("parameter", "constant") or comp.dims or value is None:
            self.sink.add(f"the external object '{comp.name}' ({type_rc.name}) must be a parameter bound to its "
                          f"constructor, parameter {comp.type_name} {comp.name} = {comp.type_name}(...) "
                          "(Modelica 12.9.7)", comp.name_span)
            self.unresolved.add(inst.name)
            return
        self._scalar(inst, "Real")

    def _clock_variable(self, inst: _Instance) -> None:
        """``Clock c = Clock(0.1)``: c stands for its periodic clock wherever it is used
        (``clock_partitions``); a clock array, input or output, or one without a value, is refused."""
        comp, value = inst.comp, inst.mod.value if inst.mod is not None else None
        what = ("an array of clocks" if comp.dims else f"a clock {comp.causality}" if comp.causality
                else "a parameter clock" if comp.variability else None)
        if what is None and value is None:
            what = "a Clock variable without its clock"
        if what is not None:
            self.sink.add(f"{what} is not supported: a clock is a variable bound to a periodic clock, "
                          "Clock c = Clock(0.1), used in sample(u, c)", comp.name_span)
            self.unresolved.add(inst.name)
            return
        self.clock_values[inst.name] = value

    def _component_array(self, inst: _Instance, type_rc: ResolvedClass, stack: tuple[str, ...],
                         parent: Contents) -> None:
        """An array of components, ``Resistor r[n](R = {1, 2, 3})``: one instance per element,
        ``r[1]``, ``r[2]``, each modifier value given for all elements or element by element."""
        dims = self._dimensions(inst, None)
        self.array_dims[inst.name] = dims
        element = replace(inst.comp, dims=())
        for k in np.ndindex(dims):
            index = tuple(i + 1 for i in k)
            mod = _element_modification(inst.mod, k, dims, self.arrays) if inst.mod is not None else None
            self._component(replace(inst, comp=element, name=element_name(inst.name, index), mod=mod), stack,
                            parent)

    def _resolve_type(self, inst: _Instance):
        """The component's class, short type definitions (type Torque = Real(unit="N.m")) followed
        down to a built-in, their modifiers and the short classes on the way; (None, (), ()) after
        reporting a lookup failure."""
        comp = inst.comp
        try:
            type_rc = inst.classes.get(comp.type_name) or \
                self.loader.lookup(comp.type_name, inst.owner.inner_scope, comp.type_span)
        except MdlError as err:
            self.sink.extend(err)
            self.unresolved.add(inst.name)
            return None, (), ()
        type_mods: list[tuple[ast.Modification, ResolvedClass]] = []
        seen = set()
        chain: list[ResolvedClass] = []
        while not type_rc.is_builtin and type_rc.cls.short_base is not None and type_rc.name not in seen:
            seen.add(type_rc.name)
            chain.append(type_rc)
            type_mods.extend((m, type_rc) for m in type_rc.cls.short_modifications)
            try:
                type_rc = self.loader.lookup(type_rc.cls.short_base, _outer_scope(type_rc), type_rc.cls.name_span)
            except MdlError as err:
                self.sink.extend(err)
                self.unresolved.add(inst.name)
                return None, (), ()
        return type_rc, type_mods, tuple(chain)

    def _attributes(self, mod: ModNode | None, type_name: str) -> tuple[tuple[str, ast.Expr], ...]:
        """The attributes (start, unit, ...) a modification sets on a variable of a built-in type."""
        attrs: list[tuple[str, ast.Expr]] = []
        for key, node in (mod.children.items() if mod is not None else ()):
            if key not in ATTRIBUTES:
                self.sink.add(f"unknown modifier '{key}' for a {type_name} variable"
                              f"{suggest(key, ATTRIBUTES)}; a {type_name} has the attributes "
                              + ", ".join(ATTRIBUTES[:6]), node.span)
                continue
            if node.children:
                self.sink.add(f"attribute '{key}' cannot have modifiers of its own", node.span)
            if node.value is not None:
                attrs.append((key, node.value))
        return tuple(attrs)

    def _scalar(self, inst: _Instance, type_name: str) -> None:
        """A variable of a built-in type (a parameter array: one variable per element); a binding of
        a non-parameter becomes an equation."""
        comp, name = inst.comp, inst.name
        attrs = self._attributes(inst.mod, type_name)
        variability = comp.variability or ("discrete" if type_name in ("Integer", "Boolean", "String")
                                           else "continuous")
        binding = inst.mod.value if inst.mod is not None else None
        connector = name.rpartition(".")[0]
        if connector in self.connectors and not comp.dims:
            self.connectors[connector][1].append((comp.name, comp.flow))

        def variable(flat_name: str, value: ast.Expr | None, attributes=attrs) -> FlatVariable:
            return FlatVariable(name=flat_name, type=type_name, variability=variability,
                                causality=comp.causality or "local", flow=comp.flow, binding=value,
                                attributes=attributes, description=comp.description, top_level=inst.top_level,
                                protected=comp.protected, span=comp.name_span)

        if comp.dims:
            try:
                self._array_variable(inst, variable, binding, attrs)
            except ArrayError as err:
                self.sink.add(err.message, err.span or comp.name_span)
                self.unresolved.add(name)
            return
        try:
            binding = self.arrays.expand(binding) if binding is not None else None
        except ArrayError as err:
            self.sink.add(err.message, err.span or comp.name_span)
            return
        if isinstance(binding, (ast.ArrayLit, np.ndarray)):
            self.sink.add(f"'{comp.name}' is a scalar but is given an array value", getattr(
                inst.mod.value, "span", comp.name_span))
            return
        if variability in ("parameter", "constant") or binding is None:
            self._add_variable(variable(name, binding))
        else:
            self._add_variable(variable(name, None))
            self.equations.append(FlatEquation(lhs=_ref(name, comp.name_span), rhs=binding,
                                               span=getattr(binding, "span", comp.span), origin="binding",
                                               text=f"{comp.name} = ..."))

    def _array_variable(self, inst: _Instance, variable, binding: ast.Expr | None, attrs) -> None:
        """An array variable: one flat variable per element, ``x[1]``, ``A[2,3]`` (Modelica 10.1);
        its value and attributes given element by element, or one for all (a scalar attribute)."""
        comp, name = inst.comp, inst.name
        value = self.arrays.expand(binding) if binding is not None else None
        if value is not None and not isinstance(value, np.ndarray):
            raise ArrayError(f"'{comp.name}' is an array but is given the scalar value", getattr(binding, "span", None))
        dims = self._dimensions(inst, value)
        if value is not None and value.shape != dims:
            raise ArrayError(f"'{comp.name}' has the size {list(dims)} but is given a value of size "
                             f"{list(value.shape)}", getattr(binding, "span", None))
        if int(np.prod(dims)) > MAX_ELEMENTS:
            raise ArrayError(f"'{comp.name}' has {int(np.prod(dims))} elements, more than {MAX_ELEMENTS}",
                             comp.name_span)
        expanded = [(key, self._attribute_values(key, a, dims)) for key, a in attrs]
        self.array_dims[name] = dims
        parameter = variable("", None).variability in ("parameter", "constant")
        for k in np.ndindex(dims):
            flat = element_name(name, tuple(i + 1 for i in k))
            element_attrs = tuple((key, a[k] if isinstance(a, np.ndarray) else a) for key, a in expanded)
            element_value = value[k] if value is not None else None
            if parameter or element_value is None:
                self._add_variable(variable(flat, element_value, element_attrs))
                continue
            self._add_variable(variable(flat, None, element_attrs))
            self.equations.append(FlatEquation(lhs=_ref(flat, comp.name_span), rhs=element_value,
                                               span=getattr(binding, "span", comp.span), origin="binding",
                                               text=f"{comp.name} = ..."))

    def _dimensions(self, inst: _Instance, value) -> tuple[int, ...]:
        """The sizes of an array declaration (``x[n, 2]``; ``x[:]`` takes its value's)."""
        dims = []
        for k, dim in enumerate(inst.comp.dims):
            if isinstance(dim, ast.ComponentRef) and dim.dotted == ":":
                if value is None or value.ndim <= k:
                    raise ArrayError(f"'{inst.comp.name}' is declared with size ':' and needs a value to take its "
                                     "size from", inst.comp.name_span)
                dims.append(value.shape[k])
                continue
            size = self._enumeration_size(dim, inst)
            if size is None:
                qualified = inst.table.qualify(dim, inst.owner) if inst.table else dim
                self.size_names.update(_names_in(qualified))
                size = self.arrays.integer(qualified)
            if size < 0:
                raise ArrayError(f"the size of '{inst.comp.name}' is negative ({size})", getattr(dim, "span", None))
            dims.append(size)
        return tuple(dims)

    def _enumeration_size(self, dim: ast.Expr, inst: _Instance) -> int | None:
        """A dimension that names an enumeration type (``Real C[Species]``, Modelica 10.1): its
        number of literals (its elements are indexed by them, ``C[Species.A]``, or by 1..n);
        ``Boolean``: 2. None for any other dimension."""
        if not isinstance(dim, ast.ComponentRef) or len(dim.parts) != 1 or dim.parts[0].subscripts:
            return None
        name = dim.parts[0].name
        if name == "Boolean":
            return 2
        if inst.table is not None and name in inst.table.element_names():
            return None
        rc = self.loader.try_lookup(name, inst.owner.inner_scope)
        if rc is None or rc.is_builtin or rc.cls.enumeration is None:
            return None
        return len(rc.cls.enumeration)

    def _attribute_values(self, key: str, value: ast.Expr, dims: tuple[int, ...]):
        """An attribute of an array variable: one value for all elements, or an array of them."""
        expanded = self.arrays.expand(value)
        if isinstance(expanded, np.ndarray) and expanded.shape != dims:
            raise ArrayError(f"the attribute '{key}' has the size {list(expanded.shape)}, the array "
                             f"{list(dims)}", getattr(value, "span", None))
        return expanded

    def _add_variable(self, var: FlatVariable) -> None:
        later = var.name in self._fixed_later and var.variability == "parameter"
        self.variables.append(replace(var, variability="constant") if later else var)
        self.var_index[var.name] = self.variables[-1]
        if later and var.binding is not None:
            self._fix_parameters(_names_in(var.binding))

    # ----------------------------------------------------------------- equations
    def _equation(self, item: ast.EquationItem, owner: ResolvedClass, table: "_NameTable", out: list) -> None:
        if isinstance(item, ast.ForEquation):
            self._for_equation(item, owner, table, out)
            return
        if isinstance(item, ast.IfEquation):
            chosen = if_equations.chosen_branch(item, lambda e: self._condition(table.qualify(e, owner)),
                                                self._structural_value)
            if chosen is not None:          # decided by Boolean/Integer parameters: only that branch
                body, parameters = chosen
                self._fix_parameters(parameters)
                for equation in body:
                    self._equation(equation, owner, table, out)
                return
            # each equation of the branches paired into one with an if-expression (Modelica 8.3.4),
            # then taken as any equation (qualified, arrays expanded) with origin "if-equation"
            for eq in if_equations.equations_of(item, lambda e: e, self.sink):
                before = len(out)
                self._equation(ast.Equation(lhs=eq.lhs, rhs=eq.rhs, span=eq.span), owner, table, out)
                out[before:] = [replace(f, origin="if-equation") for f in out[before:]]
            return
        if isinstance(item, ast.Equation) and isinstance(item.lhs, ast.Tuple):
            self._tuple_equation(item, owner, table, out)
            return
        if isinstance(item, (ast.WhenEquation, ast.CallEquation)):
            self._when(item, owner, table, out)
            return
        if isinstance(item, ast.Connect):
            a = table.connector_ref(item.a, owner)
            b = table.connector_ref(item.b, owner)
            if a is not None and b is not None:
                self.connects.append((a[0], a[1], b[0], b[1], item.span))
            return
        rhs = table.qualify(item.rhs, owner)
        if self._record_equation(item, rhs, (owner, table), out):
            return
        lhs = table.qualify(item.lhs, owner)
        try:
            left, right = self.arrays.expand(lhs), self.arrays.expand(rhs)
        except ArrayError as err:
            self.sink.add(err.message, err.span or item.span)
            return
        text = _source_text(item.span)
        if not isinstance(left, np.ndarray) and not isinstance(right, np.ndarray):
            out.append(FlatEquation(lhs=left, rhs=right, span=item.span, origin="equation", text=text))
            return
        if np.shape(left) != np.shape(right):
            self.sink.add(f"the two sides of this equation have the sizes {list(np.shape(left))} and "
                          f"{list(np.shape(right))}", item.span)
            return
        for k in np.ndindex(left.shape):            # an array equation: one equation per element
            out.append(FlatEquation(lhs=left[k], rhs=right[k], span=item.span, origin="equation", text=text))

    def _record_equation(self, item: ast.Equation, rhs: ast.Expr, where: tuple, out: list) -> bool:
        """``r = f(x)``, f's output a record: ``r.x = ``, ``r.y = `` its fields (whether it was one)."""
        owner, table = where
        fields = algorithms.record_output(rhs, self._functions.get) if isinstance(item.lhs, ast.ComponentRef) else None
        for k, name in enumerate(fields or ()):
            target = replace(item.lhs, parts=item.lhs.parts + (ast.RefPart(name, (), item.lhs.span),))
            out.append(FlatEquation(lhs=table.qualify(target, owner), rhs=replace(rhs, output=k), span=item.span,
                                    origin="equation", text=_source_text(item.span)))
        return bool(fields)

    def _condition(self, cond: ast.Expr) -> ast.Expr:
        """An if-equation's (qualified) condition with the array built-ins of known arrays
        evaluated (``size(a, 1) == 1``: the sizes are fixed when the model is compiled)."""
        try:
            value = self.arrays.expand(cond)
        except ArrayError:
            return cond
        return cond if isinstance(value, np.ndarray) else value

    def _structural_value(self, name: str, depth: int = 0) -> float | bool | None:
        """The literal value of a Boolean or Integer (or enumeration) parameter or constant, which
        can decide an if-equation when the model is compiled, also through a binding to another
        one (``useHeatPort = use``); None for anything else."""
        var = self._flag(name)
        if var is None or var.type not in ("Boolean", "Integer") or var.variability not in ("parameter", "constant"):
            return None
        return self._structural_literal(var.binding, depth)

    def _structural_literal(self, value: ast.Expr | None, depth: int) -> float | bool | None:
        """The literal value of a structural parameter's binding: a literal, another structural
        parameter, or an if-expression whose conditions they decide (the MSL's PID gives its
        Integrator ``initType = if initType == Init.SteadyState then Init.SteadyState else ...``)."""
        if depth >= MAX_BINDING_DEPTH:
            return None
        if isinstance(value, ast.ComponentRef) and len(value.parts) == 1 and not value.parts[0].subscripts:
            return self._structural_value(value.parts[0].name, depth + 1)
        if isinstance(value, ast.IfExpr):
            taken = if_equations.decided_branch([c for c, _ in value.branches],
                                                lambda name: self._structural_value(name, depth + 1))
            if taken is None:
                return None
            k = taken[0]
            return self._structural_literal(value.else_ if k is None else value.branches[k][1], depth + 1)
        if isinstance(value, ast.Bool):
            return value.value
        if isinstance(value, ast.Number):
            return value.value
        if isinstance(value, ast.UnaryOp) and value.op == "-" and isinstance(value.operand, ast.Number):
            return -value.operand.value
        return None

    def _structural_integer(self, name: str) -> float | None:
        """``_structural_value`` of an Integer parameter or constant that sizes an array (its value
        is fixed by the compile already) only; None before the variables are known (a function's
        defaults)."""
        var = getattr(self, "var_index", {}).get(name)
        if var is None or var.type != "Integer" or name not in self.size_names:
            return None
        return self._structural_value(name)

    def _fix_parameters(self, names) -> None:
        """The parameters that chose a branch of an if-equation become constants: another value
        would need other equations, so they cannot be set when the model runs; so do the
        parameters their values are bound to (``useHeatPort = use``)."""
        todo = list(names)
        while todo:
            name = todo.pop()
            var = self.var_index.get(name)
            if var is None and name in self._declared_flags:
                self._fixed_later.add(name)         # made a constant when it is instantiated
            if var is not None and var.variability == "parameter":
                fixed = replace(var, variability="constant")
                self.var_index[var.name] = fixed
                self.variables[self.variables.index(var)] = fixed
                todo.extend(_names_in(var.binding) if var.binding is not None else ())

    def _tuple_equation(self, item: ast.Equation, owner: ResolvedClass, table: "_NameTable", out: list) -> None:
        """``(a, b) = f(x)``: one equation per position given, ``a`` = the first output of ``f(x)``,
        ``b`` the second (an empty position, ``(a, , c)``, is skipped)."""
        call, targets = item.rhs, item.lhs.elements
        if not isinstance(call, ast.Call) or call.name in BUILTIN_FUNCTIONS or call.name in ARRAY_FUNCTIONS:
            self.sink.add("the right side of (a, b) = ... must be a call of a function with several outputs",
                          getattr(call, "span", item.span))
            return
        qualified = self.function(call.name, owner, call.func.span)
        if qualified is None:
            return
        outputs = self._functions[qualified].outputs if qualified in self._functions else ()
        if len(targets) > len(outputs):
            self.sink.add(f"'{call.name}' has {len(outputs)} output(s) ({', '.join(outputs)}), "
                          f"{len(targets)} are taken here", item.lhs.span)
            return
        for k, target in enumerate(targets):
            if target is not None:
                self._equation(ast.Equation(lhs=target, rhs=replace(call, output=k), span=item.span), owner, table,
                               out)

    def _when(self, item, owner: ResolvedClass, table: "_NameTable", out: list) -> None:
        """A when-equation or an ``assert(...)`` equation (:mod:`.when_clauses`), into ``self.whens``."""
        if out is self.initial:
            what = "when-equations" if isinstance(item, ast.WhenEquation) else f"'{item.call.name}(...)'"
            self.sink.add(f"{what} are not allowed in an initial equation section", item.span)
            return
        flattener = WhenFlattener(lambda e: table.qualify(e, owner), self._expand_scalar, self.sink)
        flat = flattener.when(item) if isinstance(item, ast.WhenEquation) else flattener.assertion(item)
        if flat is not None:
            self.whens.append(flat)

    def _expand_scalar(self, expr: ast.Expr):
        try:
            return self.arrays.expand(expr)
        except ArrayError as err:
            self.sink.add(err.message, err.span or getattr(expr, "span", None))
            return ast.Number(value=0.0, text="0", is_integer=True)

    def _for_equation(self, item: ast.ForEquation, owner: ResolvedClass, table: "_NameTable", out: list) -> None:
        """``for i in r loop ... end for``: the equations once per value of the index (Modelica 8.3.3)."""
        try:
            indices = tuple(replace(i, range=table.qualify(i.range, owner) if i.range is not None else None)
                            for i in item.indices)
            bodies = self.arrays.unrolled(item.equations, indices)
        except ArrayError as err:
            self.sink.add(err.message, err.span or item.span)
            return
        for body in bodies:
            for equation in body:
                self._equation(equation, owner, table, out)

    def _expand_connections(self) -> None:
        """Connection sets: equal potentials, zero sum of flows (inside +, outside -), Modelica 9.2."""
        # a connect() of a removed conditional component is removed with it (Modelica 4.4.5)
        self.connects = [c for c in self.connects if not self._removed(c[0]) and not self._removed(c[2])]
        sets, spans, inside_connected = self._connection_sets()
        for members in sorted(sets, key=lambda m: sorted(m)):
            members = sorted(members)
            span = spans[members[0]]
            for var, is_flow in self.connectors[members[0][0]][1]:
                if is_flow:
                    self.equations.append(_flow_sum(var, members, span))
                else:
                    first = members[0][0]
                    for c, _ in members[1:]:
                        a, b = _member(first, var), _member(c, var)
                        self.equations.append(FlatEquation(
                            lhs=_ref(a, span), rhs=_ref(b, span), span=span, origin="connect", text=f"{a} = {b}"))
        # flows of connectors that are not connected from the outside are zero
        for name, (cls, variables) in sorted(self.connectors.items()):
            if name in inside_connected:
                continue
            for var, is_flow in variables:
                if is_flow:
                    full = _member(name, var)
                    var_obj = self.var_index.get(full)
                    span = var_obj.span if var_obj else ast.NOWHERE
                    self.equations.append(FlatEquation(
                        lhs=_ref(full, span), rhs=ast.Number(0.0, "0", span, True), span=span,
                        origin="unconnected flow", text=f"{full} = 0 (not connected)"))

    def _connection_sets(self):
        """The connection sets of (connector, inside?) pairs (union-find), the span that first names
        each member, and the connectors connected from inside."""
        parent: dict[tuple[str, bool], tuple[str, bool]] = {}

        def find(x):
            while parent.get(x, x) != x:
                parent[x] = parent.get(parent[x], parent[x])
                x = parent[x]
            return x

        spans: dict[tuple[str, bool], Span] = {}
        for a, a_in, b, b_in, span in self.connects:
            if not self._connectable(a, b, span):
                continue
            ka, kb = (a, a_in), (b, b_in)
            parent.setdefault(ka, ka)
            parent.setdefault(kb, kb)
            spans.setdefault(ka, span)
            spans.setdefault(kb, span)
            ra, rb = find(ka), find(kb)
            if ra != rb:
                parent[ra] = rb
        sets: dict[tuple[str, bool], list[tuple[str, bool]]] = {}
        for key in parent:
            sets.setdefault(find(key), []).append(key)
        return list(sets.values()), spans, {name for name, inside in parent if inside}

    def _connectable(self, a: str, b: str, span: Span) -> bool:
        """Both sides are connectors (else reported by _check_connectors) with the same variables."""
        ta, tb = self.connectors.get(a), self.connectors.get(b)
        if ta is None or tb is None:
            return False
        if ta[0] != tb[0] and sorted(n for n, _ in ta[1]) != sorted(n for n, _ in tb[1]):
            self.sink.add(f"cannot connect '{a}' ({ta[0]}) to '{b}' ({tb[0]}): "
                          "the connectors have different variables", span)
            return False
        return True

    def _check_references(self) -> None:
        for flat, span, local in self.pending_refs:
            if flat in self.var_index or flat in self.array_dims or self._is_unresolved(flat) \
                    or flat in self.clock_values:
                continue
            removed = self._removed(flat)
            if removed is not None:
                self.sink.add(f"'{local}' is used here, but the conditional component '{removed}' is removed "
                              f"(its condition '{self.removed[removed]}' is false): a conditional component may "
                              "be used in connect() only", span)
                continue
            head, _, last = flat.rpartition(".")
            pool = [v.name.rpartition(".")[2] for v in self.variables if v.name.rpartition(".")[0] == head]
            if flat in self.instances:
                self.sink.add(f"'{local}' is a component of type '{self.instances[flat]}', not a variable", span)
            elif head in self.instances:
                cls = self.instances[head]
                self.sink.add(f"'{local}': '{cls}' has no variable '{last}'{suggest(last, pool)}", span)
            else:
                self.sink.add(f"undefined variable '{local}'", span)

    def _check_connectors(self) -> None:
        """Each side of a connect() is a connector (the first part was checked when qualified)."""
        for flat, span, local in self.pending_connectors:
            if flat in self.connectors or self._is_unresolved(flat) or self._removed(flat):
                continue
            head, _, last = flat.rpartition(".")
            if flat in self.instances:
                self.sink.add(f"connect() joins connectors: '{local}' is a component of type "
                              f"'{self.instances[flat]}', not a connector", span)
            elif flat in self.var_index:
                self.sink.add(f"connect() joins connectors: '{local}' is a variable, not a connector", span)
            elif head in self.instances:
                pool = [n.rpartition(".")[2] for n in self.connectors if n.rpartition(".")[0] == head]
                self.sink.add(f"'{local}': '{self.instances[head]}' has no connector '{last}'"
                              f"{suggest(last, pool)}", span)
            else:
                self.sink.add(f"undefined connector '{local}'", span)

    def _is_unresolved(self, flat: str) -> bool:
        """Whether ``flat`` is (inside) a component already reported as broken."""
        parts = flat.split(".")
        for k in range(1, len(parts) + 1):
            prefix = ".".join(parts[:k])
            if prefix in self.unresolved or prefix.split("[")[0] in self.unresolved:
                return True
        return False

    # ----------------------------------------------------------------- functions
    def function(self, name: str, owner: ResolvedClass, span: Span) -> str | None:
        """Resolve a called function; returns its qualified name (or None after reporting)."""
        try:
            rc = self.loader.lookup(name, owner.inner_scope, span)
        except MdlError as err:
            if any(d.span is not None and d.span.file != span.file for d in err.diagnostics):
                self.sink.extend(err)       # the function's own file has errors: those, where it is needed
                return None
            subset = self.loader.outside_subset(name, owner.inner_scope)
            if subset is None and name in UNSUPPORTED_OPERATORS:
                subset = f"the Modelica operator '{name}()' is not supported: {UNSUPPORTED_OPERATORS[name]}"
            self.sink.add(subset or f"unknown function '{name}'"
                          f"{suggest(name, list(BUILTIN_FUNCTIONS) + list(self._functions))}", span)
            return None
        if rc.cls.kind != "function" and is_external_object(rc):
            rc = self._object_function(rc, "constructor", span)     # VectorTable(...): its constructor
            if rc is None:
                return None
        if rc.cls.kind != "function":
            self.sink.add(f"'{name}' is a {rc.cls.kind}, not a function", span)
            return None
        seen = set()
        while rc.cls.short_base is not None and rc.name not in seen:     # function h = f: f
            seen.add(rc.name)
            if rc.cls.short_modifications:
                self.sink.add(f"a short function class with modifiers ('{rc.name}') is not supported", span)
                return None
            try:
                rc = self.loader.lookup(rc.cls.short_base, _outer_scope(rc), rc.cls.name_span)
            except MdlError as err:
                self.sink.extend(err)
                return None
        if rc.name in self._functions or rc.name in self._function_stack:
            return rc.name
        self._function_stack.append(rc.name)
        try:
            self._functions[rc.name] = self._flat_function(rc)
        finally:
            self._function_stack.pop()
        return rc.name

    def _object_function(self, rc: ResolvedClass, which: str, span: Span) -> ResolvedClass | None:
        """The ``constructor`` or ``destructor`` of the external-object class ``rc``."""
        try:
            found = self.loader.lookup(which, rc.inner_scope, span) if rc.cls.nested(which) is not None else None
        except MdlError:
            found = None
        if found is None or found.cls.kind != "function":
            self.sink.add(f"the external object '{rc.name}' has no function '{which}' (Modelica 12.9.7)", span)
            return None
        return found

    def _record_fields(self, el: Element) -> list[tuple[str, Element]] | None:
        """The scalar fields of a function variable of a record type (Modelica 12.2: a record is
        passed and returned by its fields), as function variables ``r.x`` with its causality;
        None: not a record."""
        comp = el.component
        try:
            t = self.loader.lookup(comp.type_name, el.owner.inner_scope, comp.type_span)
        except MdlError:
            return None
        if t.is_builtin or t.cls.kind != "record":
            return None
        if comp.dims:
            self.sink.add(f"an array of records as a function variable is not supported ('{comp.name}')", comp.span)
            return []
        out = []
        for name, field_el in self.contents(t).elements.items():
            fc = field_el.component
            if fc.type_name not in BUILTIN_TYPES or fc.dims:
                self.sink.add(f"the field '{name}' of the record '{t.name}' is not a scalar Real, Integer or Boolean: "
                              f"a record of such fields only is supported as a function variable ('{comp.name}')",
                              comp.type_span)
                return []
            out.append((f"{comp.name}.{name}", Element(component=replace(
                fc, name=f"{comp.name}.{name}", causality=comp.causality, protected=comp.protected,
                binding=None), owner=field_el.owner)))
        return out

    def _function_elements(self, contents: Contents, rc: ResolvedClass) -> tuple[dict, dict]:
        """A function's variables with its records' fields in their place; the records' fields."""
        declared_outputs = [n for n, el in contents.elements.items() if el.component.causality == "output"]
        elements, records = {}, {}
        for name, el in contents.elements.items():
            fields = self._record_fields(el) if el.component.type_name not in BUILTIN_TYPES else None
            if fields is None:
                elements[name] = el
            else:
                records[name] = tuple(f.rsplit(".", 1)[1] for f, _ in fields)
                elements.update(fields)
        if any(n in records for n in declared_outputs) and len(declared_outputs) > 1:
            self.sink.add(f"a record output of a function with several outputs is not supported ('{rc.name}'): "
                          "a record output must be the function's only output", rc.cls.name_span)
        return elements, records

    def _flat_function(self, rc: ResolvedClass) -> FlatFunction:
        contents = self.contents(rc)
        inputs, outputs, locals_, array_inputs, array_variables, real_inputs, integers = [], [], [], [], [], [], []
        objects: dict[str, ResolvedClass] = {}
        elements, records = self._function_elements(contents, rc)
        for name, el in elements.items():
            comp = el.component
            if comp.type_name not in BUILTIN_TYPES:
                try:
                    t = self.loader.lookup(comp.type_name, el.owner.inner_scope, comp.type_span)
                    ok = t.is_builtin or t.cls.short_base is not None or is_external_object(t)
                    if is_external_object(t):
                        objects[name] = t
                except MdlError as err:
                    self.sink.extend(err)
                    ok = True
                if not ok:
                    self.sink.add(f"function variables must be Real, Integer, Boolean or records of them "
                                  f"('{comp.name}')", comp.type_span)
            table = _FunctionNames(self, contents, records)
            if comp.type_name in ("Integer", "Boolean"):
                integers.append(name)
            if comp.dims:
                dims = tuple(table.qualify(d, el.owner) for d in comp.dims)
                (array_inputs if comp.causality == "input" else array_variables).append((name, dims))
            default = table.qualify(comp.binding, el.owner) if comp.binding is not None else None
            if comp.causality == "input":
                inputs.append((name, default))
                if comp.type_name not in ("Integer", "Boolean") and name not in objects:
                    real_inputs.append(name)
            elif comp.causality == "output":
                outputs.append(name)
                if default is not None:
                    locals_.append((name, default))
            else:
                locals_.append((name, default))
        if not outputs and not rc.cls.partial and rc.cls.external is None:
            # (a partial one, Modelica.Icons.Function, is a base; an external one may return nothing)
            self.sink.add(f"function '{rc.name}' has no output", rc.cls.name_span)
        if contents.equations:
            self.sink.add(f"function '{rc.name}' must use an algorithm section, not equations",
                          contents.equations[0][0].span)
        table = _FunctionNames(self, contents, records)
        statements = tuple(table.statement(s, rc) for s in rc.cls.algorithms)
        derivative, no_derivative = self._derivative_annotation(rc)
        external = None
        if rc.cls.external is not None:
            external = external_clause(self, rc, table, ([n for n, _ in inputs], outputs, dict(array_inputs)))
        locals_ = _dependency_order(locals_, rc, self.sink)
        return FlatFunction(name=rc.name, inputs=tuple(inputs), outputs=tuple(outputs), locals=tuple(locals_),
                            algorithm=statements, span=rc.cls.span, array_inputs=tuple(array_inputs),
                            array_variables=tuple(array_variables), real_inputs=tuple(real_inputs),
                            derivative=derivative, no_derivative=no_derivative, integer_variables=tuple(integers),
                            external=external, objects=tuple(objects), records=tuple(records.items()),
                            destructor=self._destructor(rc, [objects[n] for n in outputs if n in objects]))

    def _destructor(self, rc: ResolvedClass, made: list[ResolvedClass]) -> str | None:
        """The destructor of the object a constructor ``rc`` makes (flattened), else None."""
        if not made:
            return None
        if rc.cls.external is None or len(made) > 1:
            self.sink.add(f"'{rc.name}' returns an external object: only an external \"C\" constructor does "
                          "(Modelica 12.9.7)", rc.cls.name_span)
            return None
        found = self._object_function(made[0], "destructor", rc.cls.name_span)
        if found is None:
            return None
        return self.function(found.name, made[0], rc.cls.name_span)

    def _derivative_annotation(self, rc: ResolvedClass) -> tuple[str | None, tuple[str, ...]]:
        """``annotation(derivative(noDerivative = n, zeroDerivative = z) = f_der)`` of a function
        (the first-order one): f_der resolved and flattened, and the inputs it has no derivatives of."""
        annotation = rc.cls.annotation
        for mod in annotation.modifications if annotation is not None else ():
            if mod.name != "derivative" or not isinstance(mod.value, ast.ComponentRef):
                continue
            options = {m.name: m.value for m in mod.nested}
            order = options.get("order")
            if isinstance(order, ast.Number) and order.value != 1:
                continue
            skipped = tuple(m.value.dotted for m in mod.nested if m.name in ("noDerivative", "zeroDerivative")
                            and isinstance(m.value, ast.ComponentRef))
            return self._derivative_function(mod.value, rc), skipped
        return None, ()

    def _derivative_function(self, ref: ast.ComponentRef, rc: ResolvedClass) -> str | None:
        """The derivative function a derivative annotation names, flattened; None where it has
        errors (they are not the model's: a function that is inlined never uses it, and one that
        is not is then refused as having no derivative)."""
        sink, self.sink = self.sink, DiagnosticSink()
        known = set(self._functions)
        try:
            name = self.function(ref.dotted, rc, ref.span)
            failed = bool(self.sink.items)
        finally:
            self.sink = sink
        if failed:
            for added in set(self._functions) - known:
                del self._functions[added]
            return None
        return name


# ============================================================================ name qualification

class _NameTable:
    """Qualifies the names written in one class instance into flat names."""

    def __init__(self, flattener: Flattener, contents: Contents | None, prefix: str):
        self.f = flattener
        self.contents = contents
        self.prefix = prefix
        #: the instance's outer elements -> the flat names of the inner elements they stand for
        self.outer: dict[str, str] = {}

    def element_names(self) -> Iterable[str]:
        return self.contents.elements if self.contents else ()

    def qualify(self, expr: ast.Expr, owner: ResolvedClass) -> ast.Expr:
        q = self.qualify
        if isinstance(expr, (ast.Number, ast.Bool, ast.String)):
            return expr
        if isinstance(expr, ast.ComponentRef):
            return self.ref(expr, owner)
        if isinstance(expr, ast.UnaryOp):
            return replace(expr, operand=q(expr.operand, owner))
        if isinstance(expr, ast.BinaryOp):
            return replace(expr, left=q(expr.left, owner), right=q(expr.right, owner))
        if isinstance(expr, ast.IfExpr):
            return self.if_expression(expr, owner)
        if isinstance(expr, ast.ArrayLit):
            return replace(expr, elements=tuple(q(e, owner) for e in expr.elements))
        if isinstance(expr, ast.Call):
            return self.call(expr, owner)
        if isinstance(expr, ast.MatrixLit):
            return replace(expr, rows=tuple(tuple(q(e, owner) for e in row) for row in expr.rows))
        if isinstance(expr, ast.Range):
            return replace(expr, start=q(expr.start, owner), stop=q(expr.stop, owner),
                           step=q(expr.step, owner) if expr.step is not None else None)
        if isinstance(expr, ast.Comprehension):
            try:
                return self.comprehension(expr, owner)
            except ArrayError as err:
                self.f.sink.add(err.message, err.span or expr.span)
                return number(0.0, expr.span)
        if isinstance(expr, ast.End):
            self.f.sink.add("'end' stands for a size only inside the subscripts of an array", expr.span)
            return number(0.0, expr.span)
        raise TypeError(f"unexpected expression node {type(expr).__name__}")

    def if_expression(self, expr: ast.IfExpr, owner: ResolvedClass) -> ast.Expr:
        """An if-expression; where its conditions are decided when the model is compiled (literals,
        such as a for-index's value, and Integer parameters with literal values that size arrays:
        ``if i == n then 0 else T[i+1]``), the branch taken only, so that the others are not
        checked (T[n+1] is no error there); those parameters become constants. (Other parameters
        keep an if-expression switchable when the model runs.)"""
        q = self.qualify
        conditions = tuple(q(c, owner) for c, _ in expr.branches)
        decided = if_equations.decided_branch(conditions, self.f._structural_integer)
        if decided is not None:
            k, parameters = decided
            self.f._fix_parameters(parameters)
            return q(expr.else_ if k is None else expr.branches[k][1], owner)
        return replace(expr, branches=tuple((c, q(v, owner)) for c, (_, v) in zip(conditions, expr.branches)),
                       else_=q(expr.else_, owner))

    def comprehension(self, expr: ast.Comprehension, owner: ResolvedClass) -> ast.ArrayLit:
        """``{e for i in r}``: the array of ``e`` for each value of ``i`` (the ranges are constant)."""
        indices = tuple(replace(i, range=self.qualify(i.range, owner) if i.range is not None else None)
                        for i in expr.indices)
        bodies = self.f.arrays.unrolled(expr.expr, indices)
        return ast.ArrayLit(tuple(self.qualify(b, owner) for b in bodies), expr.span)

    def call(self, expr: ast.Call, owner: ResolvedClass) -> ast.Expr:
        name = expr.name
        args = tuple(self.qualify(a, owner) for a in expr.args)
        named = tuple(replace(n, value=self.qualify(n.value, owner)) for n in expr.named_args)
        if name in ARRAY_FUNCTIONS and len(expr.func.parts) == 1 and not named:
            return replace(expr, args=args)
        if name == "Integer" and len(expr.func.parts) == 1 and len(args) == 1 and not named:
            # Integer(E.b): an enumeration value is its literal's number already
            return replace(expr, func=replace(expr.func, parts=(replace(expr.func.parts[0], name="integer"),)),
                           args=args)
        if name == "homotopy" and len(expr.func.parts) == 1:
            return self._homotopy(expr, args, named)
        if name in BUILTIN_FUNCTIONS and len(expr.func.parts) == 1:
            arity = BUILTIN_FUNCTIONS[name]
            if named:
                self.f.sink.add(f"'{name}' takes no named arguments", named[0].span)
            if name == "smooth":
                if len(args) != 2:
                    self.f.sink.add("smooth(order, expr) takes 2 arguments", expr.span)
            elif name in ("min", "max") and len(args) in (1, 2) or len(args) == arity:
                pass
            elif name == "table1D" and len(args) == 2 or name == "table2D" and len(args) == 3:
                pass
            elif name == "sample" and len(args) == 1:          # sample(u): clocked, its clock inferred
                pass
            elif name == "delay" and len(args) == 3:           # delay(expr, delayTime, delayMax)
                pass
            else:
                self.f.sink.add(f"'{name}' takes {arity} argument{'s' if arity != 1 else ''}, "
                                f"{len(args)} given", expr.span)
            if name == "der" and args and not isinstance(args[0], (ast.ComponentRef, ast.BinaryOp, ast.UnaryOp,
                                                                  ast.Call, ast.Number)):
                self.f.sink.add("der() needs a variable or an expression of variables", expr.span)
            return replace(expr, args=args, named_args=named)
        if name in CLOCKED_OPERATORS and len(expr.func.parts) == 1:
            return replace(expr, args=args, named_args=named)     # clock_partitions checks them
        qualified = self.f.function(name, owner, expr.func.span)
        if qualified is None:
            return replace(expr, args=args, named_args=named)
        func = ast.ComponentRef((ast.RefPart(qualified, (), expr.func.span),), expr.func.span)
        args = self._record_arguments(self.f._functions.get(qualified), args, expr)
        return replace(expr, func=func, args=args, named_args=named)

    def _record_arguments(self, func: FlatFunction | None, args: tuple, call: ast.Call) -> tuple:
        """The arguments of a call with a record input in place of that input's fields (``f(r)``:
        ``r.x, r.y``; the argument a record instance)."""
        if func is None or not func.records:
            return args
        records = dict(func.records)
        declared: list = []
        for name, _ in func.inputs:
            head = name.split(".", 1)[0]
            entry = head if "." in name and head in records else name
            if not declared or declared[-1] != entry or entry not in records:
                declared.append(entry)
        out: list = []
        for k, arg in enumerate(args):
            if k < len(declared) and declared[k] in records:
                if not isinstance(arg, ast.ComponentRef) or len(arg.parts) != 1 or arg.parts[0].subscripts:
                    self.f.sink.add(f"the record input '{declared[k]}' of '{func.name}' must be given a record "
                                    "variable of the model (a record constructor or expression is not supported)",
                                    getattr(arg, "span", call.span))
                    continue
                self.f.pending_refs = [r for r in self.f.pending_refs if r[:2] != (arg.parts[0].name, arg.span)]
                out += [ast.ComponentRef(f"{arg.parts[0].name}.{f}", arg.span) for f in records[declared[k]]]
            else:
                out.append(arg)
        return tuple(out)

    def _homotopy(self, expr: ast.Call, args: tuple, named: tuple) -> ast.Expr:
        """``homotopy(actual, simplified)`` (positional or named): the actual expression, which is
        what a simulation uses (a tool may start its initialization from the simplified one)."""
        given = dict(zip(HOMOTOPY_ARGUMENTS, args))
        for n in named:
            if n.name not in HOMOTOPY_ARGUMENTS or n.name in given:
                self.f.sink.add(f"homotopy() takes actual and simplified, not {n.name!r} here", n.span)
                return expr
            given[n.name] = n.value
        if len(args) > 2 or set(given) != set(HOMOTOPY_ARGUMENTS):
            self.f.sink.add("homotopy(actual, simplified) takes 2 arguments", expr.span)
            return expr
        return given["actual"]

    def _element_ref(self, expr: ast.ComponentRef, owner: ResolvedClass, record: bool = True):
        """An element's flat name: constant subscripts become part of it (``x[2]``, ``A[1,3]``); a
        slice, or a subscript that is an array, stays on the last part for the scalariser. With
        ``record`` a reference (checked at the end), else the flat name (a str) or the slice."""
        flat = self.prefix
        last = len(expr.parts) - 1
        for k, part in enumerate(expr.parts):
            flat = self.outer[part.name] if k == 0 and part.name in self.outer else _join(flat, part.name)
            if not part.subscripts:
                continue
            subs = tuple(self._subscript(sub, flat, d, owner) for d, sub in enumerate(part.subscripts))
            indices = [self._constant_subscript(sub) for sub in subs]
            dims = self.f.array_dims.get(flat)
            if dims is not None and len(indices) < len(dims):
                indices.append(None)                # a row of a matrix: the scalariser picks it
            if all(i is not None for i in indices):
                _check_bounds(part, indices, self.f.array_dims.get(flat))
                flat = element_name(flat, tuple(indices))
            elif k == last:
                if record:
                    self.f.pending_refs.append((flat, expr.span, expr.dotted))
                return ast.ComponentRef((ast.RefPart(flat, subs, part.span),), expr.span)
            else:
                raise ArrayError(f"the index of '{part.name}' must be a constant integer", part.span)
        if not record:
            return flat
        self.f.pending_refs.append((flat, expr.span, expr.dotted))
        return _ref(flat, expr.span)

    def _subscript(self, sub: ast.Expr, base: str, dim: int, owner: ResolvedClass) -> ast.Expr:
        """One subscript of the array ``base``, qualified, with 'end' as the size of its dimension."""
        if isinstance(sub, ast.ComponentRef) and sub.dotted == ":":
            return sub
        dims = self.f.array_dims.get(base)
        if dims is not None and dim < len(dims):
            sub = _with_end(sub, number(dims[dim], getattr(sub, "span", None)))
        return self.qualify(sub, owner)

    def _constant_subscript(self, sub: ast.Expr) -> int | None:
        """The value of a subscript that is one constant integer (None: a slice, an array, or not
        constant, which the scalariser reports)."""
        if isinstance(sub, (ast.Range, ast.ArrayLit)) or isinstance(sub, ast.ComponentRef) and sub.dotted == ":":
            return None
        try:
            return self.f.arrays.integer(sub)
        except ArrayError:
            return None

    def ref(self, expr: ast.ComponentRef, owner: ResolvedClass) -> ast.Expr:
        first = expr.parts[0]
        if first.name in BUILTIN_NAMES and len(expr.parts) == 1 and first.name not in self.element_names():
            return expr
        if first.name == ":":
            return expr
        if first.name in self.element_names():
            try:
                return self._element_ref(expr, owner)
            except ArrayError as err:
                self.f.sink.add(err.message, err.span or expr.span)
                return expr
        # a constant in a package, e.g. Powertrain.Constants.g
        if len(expr.parts) > 1:
            pkg = ".".join(p.name for p in expr.parts[:-1])
            value = self._package_constant(self.f.loader.try_lookup(pkg, owner.inner_scope), expr.parts[-1].name,
                                           expr.span)
            if value is not None:
                return value
            subset = self.f.loader.outside_subset(expr.dotted, owner.inner_scope)
            if subset is not None:
                self.f.sink.add(subset, expr.span)
                return expr
        elif not first.subscripts:
            for rc, name in self._constant_scopes(first.name, owner):
                value = self._package_constant(rc, name)
                if value is not None:
                    return value
        pool = list(self.element_names()) + list(BUILTIN_NAMES)
        self.f.sink.add(f"undefined variable '{expr.dotted}'{suggest(first.name, pool)}", expr.span)
        return expr

    def _package_constant(self, rc: ResolvedClass | None, name: str, span: Span = ast.NOWHERE) -> ast.Expr | None:
        """The value of the constant ``name`` of the class ``rc`` (None: it has none); of a literal
        of an enumeration type, its number (1 for the first literal, Modelica's ``Integer(E.a)``)."""
        if rc is not None and not rc.is_builtin and rc.cls.enumeration is not None:
            literals = [lit.name for lit in rc.cls.enumeration]
            if name in literals:
                return ast.Number(span=span, text=str(literals.index(name) + 1), value=literals.index(name) + 1.0,
                                  is_integer=True)
            self.f.sink.add(f"'{name}' is not a literal of the enumeration '{rc.name}'{suggest(name, literals)}; "
                            "its literals are " + ", ".join(literals), span)
            return ast.Number(span=span, text="1", value=1.0, is_integer=True)
        comp = rc.cls.component(name) if rc is not None and not rc.is_builtin else None
        if comp is None or comp.variability != "constant" or comp.binding is None:
            return None
        if rc.cls.kind != "package":
            return _NameTable(self.f, self.f.contents(rc), "").qualify(comp.binding, rc)
        key = f"{rc.name}.{name}"
        if key in self.f.constants_in_progress:
            self.f.sink.add(f"the constant '{key}' is defined by itself", comp.span)
            return number(0.0, span)
        self.f.constants_in_progress.add(key)
        try:
            return _PackageNames(self.f, rc).qualify(comp.binding, rc)
        finally:
            self.f.constants_in_progress.discard(key)

    def _constant_scopes(self, name: str, owner: ResolvedClass):
        """Where a plain name that is no element of ``owner`` may be a constant (Modelica 5.3.1):
        the classes ``owner`` is nested in and their imports, innermost first, then the packages
        of its ``within``; (class, name) pairs."""
        loader, scope = self.f.loader, owner.inner_scope
        for outer in reversed(scope.enclosing):
            for imp in outer.cls.imports:
                if imp.wildcard:
                    yield loader.try_lookup(imp.path, scope), name
                elif imp.local_name == name and "." in imp.path:
                    yield loader.try_lookup(imp.path.rpartition(".")[0], scope), imp.path.rpartition(".")[2]
            if outer is not owner:
                yield outer, name
            if outer.cls.encapsulated:
                return
        prefix = scope.enclosing[0].package if scope.enclosing else ""
        while prefix:
            yield loader.try_lookup(prefix, Scope("", owner.file, owner.roots)), name
            prefix = prefix.rpartition(".")[0]

    def connector_ref(self, ref: ast.ComponentRef, owner: ResolvedClass) -> tuple[str, bool] | None:
        """(flat connector name, inside?) for one side of a connect(); an element of an array of
        components or connectors by constant subscripts (``connect(r[i].n, r[i + 1].p)`` in a for)."""
        first = ref.parts[0].name
        if first not in self.element_names():
            self.f.sink.add(f"undefined connector '{ref.dotted}'{suggest(first, self.element_names())}", ref.span)
            return None
        try:
            flat = self._element_ref(ref, owner, record=False)
        except ArrayError as err:
            self.f.sink.add(err.message, err.span or ref.span)
            return None
        if not isinstance(flat, str):
            self.f.sink.add("connect() of whole arrays or slices is not supported: connect the elements in a "
                            "for-equation", ref.span)
            return None
        inside = len(ref.parts) > 1
        self.f.pending_connectors.append((flat, ref.span, ref.dotted))
        return flat, inside


class _PackageNames(_NameTable):
    """Names in the value of a package's constant: the package's other constants stand for their
    values (``R = k*N_A`` in Modelica.Constants), not for variables of the model that uses it."""

    def __init__(self, flattener: Flattener, package: ResolvedClass):
        super().__init__(flattener, None, "")
        self.package = package

    def ref(self, expr: ast.ComponentRef, owner: ResolvedClass) -> ast.Expr:
        first = expr.parts[0]
        if len(expr.parts) == 1 and not first.subscripts:
            value = self._package_constant(self.package, first.name, expr.span)
            if value is not None:
                return value
        return super().ref(expr, owner)


def _dependency_order(locals_: list, rc: ResolvedClass, sink: DiagnosticSink) -> list:
    """A function's locals with bindings in the order those bindings can be computed (Modelica
    12.4.4: ``Real arr[c] = cat(1, arr0, arr2)`` declared before arr0 and arr2 is computed after
    them), declaration order otherwise; bindings that depend on each other are an error."""
    names = {n for n, _ in locals_}
    needs = {n: (algorithms.names_in(d) & names) - {n} if d is not None else set() for n, d in locals_}
    done: list = []
    placed: set = set()
    pending = list(locals_)
    while pending:
        ready = next((item for item in pending if needs[item[0]] <= placed), None)
        if ready is None:
            cycle = ", ".join(n for n, _ in pending)
            sink.add(f"the bindings of the variables {cycle} of the function '{rc.name}' depend on each other",
                     rc.cls.name_span)
            return done + pending
        pending.remove(ready)
        done.append(ready)
        placed.add(ready[0])
    return done


class _FunctionNames(_NameTable):
    """Names inside a function body are the function's own variables (not qualified)."""

    def __init__(self, flattener: Flattener, contents: Contents, records: Mapping[str, tuple] | None = None):
        super().__init__(flattener, contents, "")
        self.loop_names: list[str] = []         # the indices of the for-loops being read
        #: the function's variables of a record type and their fields (``r.x`` is a variable)
        self.records = dict(records or {})

    def _field(self, expr: ast.ComponentRef) -> ast.ComponentRef | None:
        """``r.x`` of a record variable ``r`` as the one variable ``r.x`` (None: not a record's)."""
        first = expr.parts[0].name
        if first not in self.records:
            return None
        if len(expr.parts) != 2 or expr.has_subscripts or expr.parts[1].name not in self.records[first]:
            self.f.sink.add(f"'{expr.dotted}': a record variable of a function is used by its fields "
                            f"({', '.join(first + '.' + f for f in self.records[first])}), not as a whole",
                            expr.span)
        return ast.ComponentRef(expr.dotted, expr.span)

    def ref(self, expr: ast.ComponentRef, owner: ResolvedClass) -> ast.Expr:
        name = expr.dotted
        field = self._field(expr)
        if field is not None:
            return field
        if name in self.element_names() and not expr.has_subscripts or name in self.loop_names or name == ":":
            return expr
        if len(expr.parts) == 1 and expr.parts[0].name in self.element_names():     # c[i] of an array input
            part = expr.parts[0]
            subscripts = tuple(self.qualify(sub, owner) for sub in part.subscripts)
            return replace(expr, parts=(replace(part, subscripts=subscripts),))
        if name in BUILTIN_NAMES:
            self.f.sink.add("functions cannot use 'time'; pass it as an input", expr.span)
            return expr
        if len(expr.parts) > 1:
            return super().ref(expr, owner)
        self.f.sink.add(f"undefined variable '{name}' in function{suggest(name, self.element_names())}",
                        expr.span)
        return expr

    def _check_target(self, target: ast.ComponentRef) -> None:
        """An assigned name must be a variable of the function, not an input."""
        first = target.parts[0].name
        if first in self.records:
            if self._field(target) is not None and self.contents.elements[first].component.causality == "input":
                self.f.sink.add(f"cannot assign to the input '{target.dotted}'", target.span)
            return
        if target.dotted not in self.element_names():
            self.f.sink.add(f"undefined variable '{target.dotted}'{suggest(target.dotted, self.element_names())}",
                            target.span)
        elif self.contents.elements[target.dotted].component.causality == "input":
            self.f.sink.add(f"cannot assign to the input '{target.dotted}'", target.span)

    def statement(self, stmt: ast.Statement, owner: ResolvedClass) -> ast.Statement:
        if isinstance(stmt, ast.Assignment):
            self._check_target(stmt.target)
            target = stmt.target if stmt.target.parts[0].name not in self.records else \
                ast.ComponentRef(stmt.target.dotted, stmt.target.span)
            return replace(stmt, target=target, value=self.qualify(stmt.value, owner))
        if isinstance(stmt, ast.TupleAssignment):
            for target in stmt.targets:
                if target is not None:
                    self._check_target(target)
            return replace(stmt, call=self.qualify(stmt.call, owner))
        if isinstance(stmt, ast.ForStatement):
            indices = tuple(replace(i, range=self.qualify(i.range, owner) if i.range is not None else None)
                            for i in stmt.indices)
            self.loop_names.extend(i.name for i in indices)
            try:
                body = tuple(self.statement(s, owner) for s in stmt.body)
            finally:
                del self.loop_names[len(self.loop_names) - len(indices):]
            return replace(stmt, indices=indices, body=body)
        if isinstance(stmt, ast.WhileStatement):
            return replace(stmt, condition=self.qualify(stmt.condition, owner),
                           body=tuple(self.statement(s, owner) for s in stmt.body))
        if isinstance(stmt, ast.CallStatement):
            return replace(stmt, call=self._assertion(stmt, owner))
        if isinstance(stmt, (ast.Break, ast.Return)):
            return stmt
        branches = tuple((self.qualify(c, owner), tuple(self.statement(s, owner) for s in body))
                         for c, body in stmt.branches)
        return replace(stmt, branches=branches, else_=tuple(self.statement(s, owner) for s in stmt.else_))


    def _assertion(self, stmt: ast.CallStatement, owner: ResolvedClass) -> ast.Call:
        """``assert(condition, message, level)`` in a function: the condition and the message's
        ``String(...)`` arguments qualified (``String`` and the level stay as written)."""
        call = stmt.call
        if call.name != "assert":
            self.f.sink.add(f"'{call.name}(...)' as a statement is not supported in functions (assert(...) is)",
                            stmt.span)
            return call
        if not 2 <= len(call.args) <= 3 or any(n.name != "level" for n in call.named_args):
            self.f.sink.add("assert() takes a condition, a message and optionally a level "
                            "(assert(x > 0, \"x must be positive\", AssertionLevel.warning))", stmt.span)
            return call
        return replace(call, args=(self.qualify(call.args[0], owner), self._message(call.args[1], owner))
                       + tuple(call.args[2:]))

    def _message(self, e: ast.Expr, owner: ResolvedClass) -> ast.Expr:
        """An assert's message: string literals, ``+`` and ``String(x)`` (x qualified)."""
        if isinstance(e, ast.BinaryOp) and e.op == "+":
            return replace(e, left=self._message(e.left, owner), right=self._message(e.right, owner))
        if isinstance(e, ast.Call) and e.name == "String" and len(e.func.parts) == 1:
            return replace(e, args=tuple(self.qualify(a, owner) for a in e.args),
                           named_args=tuple(replace(n, value=self.qualify(n.value, owner)) for n in e.named_args))
        return e if isinstance(e, ast.String) else self.qualify(e, owner)


# ============================================================================ helpers

def _redeclared(el: Element, modified: ModNode, name: str, top_level: bool, table: "_NameTable") -> _Instance:
    """The instance of an element that ``redeclare Y x(...)`` replaces: the new type and
    modifiers (the old declaration's are dropped, Modelica 7.3), its dimensions and prefixes kept
    unless the new declaration gives its own."""
    new, where = modified.redeclared
    old = el.component
    comp = replace(old, type_name=new.type_name, type_span=new.type_span, modifications=new.modifications,
                   binding=new.binding, dims=new.dims or old.dims, description=new.description or old.description)
    return _Instance(comp=comp, owner=where, name=name, mod=modified, top_level=top_level, table=table)


def _redeclaration_tree(mod: ast.Redeclaration, table: _NameTable, owner: ResolvedClass) -> ModNode:
    """``redeclare Y x(k = 1)`` (a node for x with the new declaration and its modifiers) or
    ``redeclare model X = W(k = 1)`` (the class X of the modified instance is W with its modifiers)."""
    element = mod.element
    if isinstance(element, ast.ClassDef):
        span = element.name_span
        rc = ResolvedClass(name=f"{owner.name}.{element.name}@{span.line}:{span.column}", cls=element,
                           file=owner.file, package=owner.name, roots=owner.roots,
                           enclosing=owner.enclosing + (owner,))
        return ModNode(None, mod.span, classes={element.name: rc})
    node = ModNode(None, mod.span, redeclared=(element, owner))
    for sub in element.modifications:
        node = merge(_mod_tree_from(sub, table, owner), node)
    if element.binding is not None:
        node.value, node.span = table.qualify(element.binding, owner), element.binding.span
    node.redeclared = (element, owner)
    return ModNode(None, mod.span, {element.name: node})


def _mod_tree_from(mod: ast.Modification, table: _NameTable, owner: ResolvedClass) -> ModNode:
    """A ``ModNode`` rooted above ``mod`` (dotted names expanded), values qualified in ``table``."""
    if isinstance(mod, ast.Redeclaration):
        return _redeclaration_tree(mod, table, owner)
    node = ModNode(table.qualify(mod.value, owner) if mod.value is not None else None, mod.span)
    for sub in mod.nested:
        sub_root = _mod_tree_from(sub, table, owner)
        node.classes.update(sub_root.classes)
        for name, child in sub_root.children.items():
            node.children[name] = merge(child, node.children.get(name))
    parts = mod.name.split(".")
    for part in reversed(parts):
        node = ModNode(None, mod.span, {part: node})
    return node


def _constraint_modification(el: Element, table: _NameTable) -> ModNode | None:
    """The modifiers of a replaceable declaration's ``constrainedby C(k = 5)`` (None without):
    they apply to the declaration and to any redeclaration of it, below the declaration's own and
    the redeclaration's modifiers (Modelica 7.3.2)."""
    prefixes = el.component.prefixes
    if prefixes is None or not prefixes.constraint_modifications:
        return None
    node = ModNode(None, el.component.span)
    for mod in prefixes.constraint_modifications:
        node = merge(_mod_tree_from(mod, table, el.owner), node)
    return node


def _declared_modification(el: Element, table: _NameTable) -> ModNode:
    """The modification written with a declaration (``J(start=1) = 2``), qualified in ``table``."""
    comp = el.component
    decl = ModNode(None, comp.span)
    for mod in comp.modifications:
        decl = merge(_mod_tree_from(mod, table, el.owner), decl)
    if comp.binding is not None:
        decl.value = table.qualify(comp.binding, el.owner)
        decl.span = comp.binding.span
    return decl


#: the MSL's switches of optional connectors, which the subset's classes leave out (useHeatPort:
#: of the mechanical dampers, useSupport: of EMF; the electrical Resistor and Conductor have their
#: conditional heat port, the rotational and translational sources and IdealGear their support)
MSL_LEFT_OUT = frozenset({"useHeatPort", "useSupport", "use_reset", "use_set", "homotopyType", "withFeedForward"})


def _unknown_modifier(name: str, cls: str, elements) -> str:
    """The message for a modifier of an element ``cls`` does not have; for a class of the
    Modelica subset, an element of the MSL's class that the subset leaves out (a conditional
    heat port's ``useHeatPort``, an Integrator's ``use_reset``) is named as such."""
    if cls.startswith(MODELICA + "."):
        hint = "" if name in MSL_LEFT_OUT else suggest(name, elements)
        return f"'{name}' of '{cls}' is not in mdlsim's Modelica subset ({SUBSET_DOC}){hint}"
    return f"unknown modifier '{name}': '{cls}' has no element '{name}'{suggest(name, elements)}"


def _flow_sum(var: str, members: list[tuple[str, bool]], span: Span) -> FlatEquation:
    """The sum of a flow over a connection set is zero (inside connectors +, outside -)."""
    total: ast.Expr | None = None
    for c, inside in members:
        ref = _ref(_member(c, var), span)
        if total is None:
            total = ref if inside else ast.UnaryOp("-", ref, span)
        else:
            total = ast.BinaryOp("+" if inside else "-", total, ref, span)
    return FlatEquation(lhs=total, rhs=ast.Number(0.0, "0", span, True), span=span, origin="connect",
                        text=f"sum of {var} in connection of " + ", ".join(c for c, _ in members))


def _outer_scope(rc: ResolvedClass):
    """The scope a class is written in (for resolving its own short base)."""
    return Scope(rc.package, rc.file, rc.roots, rc.enclosing)


def _names_in(expr: ast.Expr) -> set[str]:
    """The plain names an expression refers to (n in x[2*n])."""
    if isinstance(expr, ast.ComponentRef):
        return {expr.dotted}
    if isinstance(expr, ast.UnaryOp):
        return _names_in(expr.operand)
    if isinstance(expr, ast.BinaryOp):
        return _names_in(expr.left) | _names_in(expr.right)
    if isinstance(expr, ast.Call):
        return set().union(*(_names_in(a) for a in expr.args)) if expr.args else set()
    if isinstance(expr, ast.IfExpr):
        return _names_in(expr.else_).union(*(_names_in(c) | _names_in(e) for c, e in expr.branches))
    return set()


def _check_bounds(part: ast.RefPart, indices: list[int], dims: tuple[int, ...] | None) -> None:
    """Raise ``ArrayError`` when a constant index of an array variable is out of its bounds."""
    if dims is None:
        return
    if len(indices) != len(dims):
        raise ArrayError(f"'{part.name}' has {len(dims)} dimension(s), indexed with {len(indices)}", part.span)
    for k, n in zip(indices, dims):
        if not 1 <= k <= n:
            raise ArrayError(f"index {k} of '{part.name}' is out of its bounds 1..{n}", part.span)


def _element_modification(mod: ModNode, k: tuple[int, ...], dims: tuple[int, ...], arrays) -> ModNode:
    """The modification of element ``k`` (0-based) of an array of components: a value that is an
    array of the array's size is taken element by element, any other value is for every element."""
    value = mod.value
    if value is not None:
        expanded = arrays.expand(value)
        if isinstance(expanded, np.ndarray) and expanded.shape[:len(dims)] == dims:
            value = expanded[k]
            if isinstance(value, np.ndarray):
                value = _array_literal(value, mod.span)
    children = {name: _element_modification(child, k, dims, arrays) for name, child in mod.children.items()}
    return ModNode(value, mod.span, children)


def _array_literal(values: np.ndarray, span: Span) -> ast.ArrayLit:
    """An array of scalar expressions as nested {...} literals."""
    if values.ndim == 1:
        return ast.ArrayLit(tuple(values), span)
    return ast.ArrayLit(tuple(_array_literal(v, span) for v in values), span)


def _with_short_prefixes(comp: ast.Component, chain: tuple[ResolvedClass, ...]) -> ast.Component:
    """A component of a short class (``connector RealInput = input Real``) with the flow, the
    variability and the causality the class gives, where the declaration gives none."""
    prefixes = [c.cls.short_prefix for c in chain if c.cls.short_prefix is not None]
    if not prefixes:
        return comp
    pick = lambda attr: next((getattr(p, attr) for p in prefixes if getattr(p, attr)), None)  # noqa: E731
    return replace(comp, flow=comp.flow or bool(pick("flow")), variability=comp.variability or pick("variability"),
                   causality=comp.causality or pick("causality"))


def _with_end(node, size: ast.Number):
    """A subscript with each 'end' (not one inside a nested subscript) replaced by ``size``."""
    if isinstance(node, ast.End):
        return size
    if isinstance(node, ast.ComponentRef) or not hasattr(node, "__dataclass_fields__") or \
            isinstance(node, (ast.Span, ast.Number, ast.String, ast.Bool)):
        return node
    if isinstance(node, ast.Call):
        return replace(node, args=tuple(_with_end(a, size) for a in node.args))
    changes = {f: _with_end(getattr(node, f), size) for f in node.__dataclass_fields__ if f != "span"
               and not isinstance(getattr(node, f), (str, tuple))}
    return replace(node, **changes)


def _ref(name: str, span: Span) -> ast.ComponentRef:
    return ast.ComponentRef((ast.RefPart(name, (), span),), span)


def _member(connector: str, var: str) -> str:
    """The flat name of a connector's variable (the connector itself when it is one variable)."""
    return f"{connector}.{var}" if var else connector


def _join(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name


def _diag(message: str, span: Span | None, file: str | None = None):
    from mdlsim.dsl.diagnostics import Diagnostic
    return Diagnostic(message, span, file=file)


def _source_text(span: Span) -> str:
    from mdlsim.dsl.diagnostics import SOURCES
    line = SOURCES.line(span.file, span.line)
    if line is None:
        return ""
    if span.end_line == span.line:
        return line[span.column - 1:span.end_column].strip()
    return line[span.column - 1:].strip()


def flatten(loader: Loader, rc: ResolvedClass) -> FlatModel:
    """Flatten the model class ``rc`` (see the module docstring)."""
    return Flattener(loader).flatten(rc)


def flatten_file(path: str, model: str | None = None, loader: Loader | None = None) -> FlatModel:
    """Load ``path`` and flatten its model: the first top-level class, or the class ``model``
    names (a top-level class or one nested in it, ``Circuit.Test``, with or without the package of
    the file's ``within``)."""
    loader = loader or Loader(stdlib_root=MDL_ROOT)
    rc = loader.find_class(path, model)
    return flatten(loader, rc)
