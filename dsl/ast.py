"""Typed abstract syntax tree of the .mdl language (docs/language.md).

Every node is a dataclass carrying the ``Span`` (a named tuple) of source text it came from, so
that every later pass can point a diagnostic at ``file:line:col``. Nodes are values: they compare
and hash by their fields, spans left out, and no pass changes one once the parser has made it (a
pass that needs another node makes a new one, e.g. with ``dataclasses.replace``). The classes
have slots, as a parsed model has many nodes and spans.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple, Union


class Span(NamedTuple):
    """A region of a source file; lines and columns start at 1, ``end_column`` is inclusive."""

    file: str
    line: int
    column: int
    end_line: int
    end_column: int

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.column}"


NOWHERE = Span("<builtin>", 0, 0, 0, 0)


# --------------------------------------------------------------------------- expressions

@dataclass(slots=True, unsafe_hash=True)
class Number:
    """A number literal; ``text`` as written, ``is_integer`` when it has no '.' or exponent."""

    value: float
    text: str
    span: Span = field(compare=False, default=NOWHERE)
    is_integer: bool = False


@dataclass(slots=True, unsafe_hash=True)
class Bool:
    """``true`` or ``false``."""

    value: bool
    span: Span = field(compare=False, default=NOWHERE)


@dataclass(slots=True, unsafe_hash=True)
class String:
    """A string literal, escapes replaced."""

    value: str
    span: Span = field(compare=False, default=NOWHERE)


@dataclass(slots=True, unsafe_hash=True)
class RefPart:
    """One dotted part of a component reference, ``name[subscripts]``."""

    name: str
    subscripts: tuple["Expr", ...] = ()
    span: Span = field(compare=False, default=NOWHERE)


@dataclass(slots=True, unsafe_hash=True)
class ComponentRef:
    """A (possibly dotted, possibly subscripted) reference such as ``engine.flange_b.tau``."""

    parts: tuple[RefPart, ...]
    span: Span = field(compare=False, default=NOWHERE)

    @property
    def dotted(self) -> str:
        """The name without subscripts, e.g. ``'gear.ratio'``."""
        return ".".join(p.name for p in self.parts)

    @property
    def has_subscripts(self) -> bool:
        return any(p.subscripts for p in self.parts)


@dataclass(slots=True, unsafe_hash=True)
class UnaryOp:
    """``-x``, ``+x``, ``not b``."""

    op: str                  # '-', '+', 'not'
    operand: "Expr"
    span: Span = field(compare=False, default=NOWHERE)


@dataclass(slots=True, unsafe_hash=True)
class BinaryOp:
    """``left op right``; element-wise operators (``.*``) keep their dot."""

    op: str                  # '+', '-', '*', '/', '^', '<', '<=', '>', '>=', '==', '<>', 'and', 'or'
    left: "Expr"
    right: "Expr"
    span: Span = field(compare=False, default=NOWHERE)


@dataclass(slots=True, unsafe_hash=True)
class IfExpr:
    """``if c1 then e1 elseif c2 then e2 else e3``: ``branches`` = ((c1, e1), (c2, e2))."""

    branches: tuple[tuple["Expr", "Expr"], ...]
    else_: "Expr"
    span: Span = field(compare=False, default=NOWHERE)


@dataclass(slots=True, unsafe_hash=True)
class NamedArg:
    """``name = value`` in a call."""

    name: str
    value: "Expr"
    span: Span = field(compare=False, default=NOWHERE)


@dataclass(slots=True, unsafe_hash=True)
class Call:
    """A function call ``f(a, b, name=c)``: built-ins (``der``, ``sqrt``, ...) or user functions."""

    func: ComponentRef
    args: tuple["Expr", ...]
    named_args: tuple[NamedArg, ...] = ()
    span: Span = field(compare=False, default=NOWHERE)
    output: int = 0          # which output of a function with several: k of (a, b) = f(x) (0: the first)
    element: tuple[int, ...] = ()   # of an array output: the element (0-based) this call stands for

    @property
    def name(self) -> str:
        return self.func.dotted


@dataclass(slots=True, unsafe_hash=True)
class ArrayLit:
    """``{e1, e2, ...}``."""

    elements: tuple["Expr", ...]
    span: Span = field(compare=False, default=NOWHERE)


@dataclass(slots=True, unsafe_hash=True)
class MatrixLit:
    """``[a, b; c, d]``: rows of elements, concatenated along the columns then the rows."""

    rows: tuple[tuple["Expr", ...], ...]
    span: Span = field(compare=False, default=NOWHERE)


@dataclass(slots=True, unsafe_hash=True)
class Range:
    """``start:stop`` or ``start:step:stop``."""

    start: "Expr"
    stop: "Expr"
    step: "Expr | None" = None
    span: Span = field(compare=False, default=NOWHERE)


@dataclass(slots=True, unsafe_hash=True)
class End:
    """``end`` in a subscript: the size of the dimension it indexes."""

    span: Span = field(compare=False, default=NOWHERE)


@dataclass(slots=True, unsafe_hash=True)
class ForIndex:
    """``i in range`` of a for-equation, for-loop or comprehension (``range`` None: ``for i``)."""

    name: str
    range: "Expr | None"
    span: Span = field(compare=False, default=NOWHERE)


@dataclass(slots=True, unsafe_hash=True)
class Comprehension:
    """``{expr for i in r, j in s}``, and the argument of a reduction ``sum(expr for i in r)``."""

    expr: "Expr"
    indices: tuple[ForIndex, ...]
    span: Span = field(compare=False, default=NOWHERE)


@dataclass(slots=True, unsafe_hash=True)
class Tuple:
    """``(a, b)``: the outputs of a call with several, on the left of an equation or assignment
    (an empty position is None: ``(a, , c)``)."""

    elements: tuple["Expr | None", ...]
    span: Span = field(compare=False, default=NOWHERE)


Expr = Union[Number, Bool, String, ComponentRef, UnaryOp, BinaryOp, IfExpr, Call, ArrayLit, MatrixLit, Range,
             End, Comprehension, Tuple]


# --------------------------------------------------------------------------- modifications

@dataclass(slots=True, unsafe_hash=True)
class Modification:
    """One element of a modifier list: ``name(nested...) = value``, e.g. ``gear(ratio=3.46)``.

    ``name`` may be dotted (``a.b = 1``); ``value`` is None when only nested modifiers are given.
    """

    name: str
    nested: tuple["Modification", ...] = ()
    value: Expr | None = None
    each: bool = False
    final: bool = False
    span: Span = field(compare=False, default=NOWHERE)


# --------------------------------------------------------------------------- annotations

@dataclass(slots=True, unsafe_hash=True)
class Annotation:
    """An ``annotation(...)``, kept as data (a modifier list); only ``inverse`` is interpreted."""

    modifications: tuple[Modification, ...]
    span: Span = field(compare=False, default=NOWHERE)

    def get(self, name: str) -> Modification | None:
        for mod in self.modifications:
            if mod.name == name:
                return mod
        return None


@dataclass(slots=True, unsafe_hash=True)
class InverseSpec:
    """The [ext] ``annotation(inverse(inputs={...}, outputs={...}, eta={...}))``.

    ``None`` in a field means "not given" (the default applies).
    """

    inputs: tuple[str, ...] | None
    outputs: tuple[str, ...] | None
    eta: tuple[str, ...] | None
    span: Span = field(compare=False, default=NOWHERE)
    #: span of each name, for diagnostics: (field, name) -> span
    name_spans: tuple[tuple[str, str, Span], ...] = field(compare=False, default=())


# --------------------------------------------------------------------------- elements

@dataclass(slots=True, unsafe_hash=True)
class ElementPrefixes:
    """What is written before a declaration or a nested class beyond ``final``: ``redeclare``,
    ``replaceable`` (with its ``constrainedby`` class and modifiers), ``inner``, ``outer``."""

    redeclare: bool = False
    replaceable: bool = False
    inner: bool = False
    outer: bool = False
    constrainedby: str | None = None
    constraint_modifications: tuple[Modification, ...] = ()
    span: Span = field(compare=False, default=NOWHERE)


@dataclass(slots=True, unsafe_hash=True)
class Component:
    """A declaration: ``parameter Real m(unit="kg") = 1700 "Vehicle mass";``."""

    name: str
    type_name: str                          # 'Real', 'Integer', 'Boolean', or a dotted class name
    variability: str | None = None          # 'parameter' | 'constant' | 'discrete' | None
    causality: str | None = None            # 'input' | 'output' | None
    flow: bool = False
    stream: bool = False
    dims: tuple[Expr, ...] = ()
    modifications: tuple[Modification, ...] = ()
    binding: Expr | None = None
    description: str = ""
    annotation: Annotation | None = None
    protected: bool = False
    final: bool = False
    span: Span = field(compare=False, default=NOWHERE)
    type_span: Span = field(compare=False, default=NOWHERE)
    name_span: Span = field(compare=False, default=NOWHERE)
    prefixes: "ElementPrefixes | None" = None          # redeclare, replaceable, inner, outer, ...
    condition: Expr | None = None                      # ``if cond`` of a conditional component


@dataclass(slots=True, unsafe_hash=True)
class Redeclaration:
    """``redeclare Real x[2]`` or ``redeclare model M = N`` in a modifier list (``element`` the
    new declaration: a ``Component`` or a short ``ClassDef``)."""

    element: "Component | ClassDef"
    each: bool = False
    final: bool = False
    span: Span = field(compare=False, default=NOWHERE)

    @property
    def name(self) -> str:
        return self.element.name


@dataclass(slots=True, unsafe_hash=True)
class Extends:
    """``extends Base(modifications);``"""

    base: str
    modifications: tuple[Modification, ...] = ()
    span: Span = field(compare=False, default=NOWHERE)


@dataclass(slots=True, unsafe_hash=True)
class Import:
    """``import A.B.C;`` (name C), ``import A.B.*;`` (wildcard), ``import X = A.B;`` (alias X)."""

    path: str
    alias: str | None = None
    wildcard: bool = False
    span: Span = field(compare=False, default=NOWHERE)

    @property
    def local_name(self) -> str | None:
        if self.wildcard:
            return None
        return self.alias or self.path.rsplit(".", 1)[-1]


# --------------------------------------------------------------------------- equations / statements

@dataclass(slots=True, unsafe_hash=True)
class Equation:
    """``lhs = rhs;``"""

    lhs: Expr
    rhs: Expr
    description: str = ""
    span: Span = field(compare=False, default=NOWHERE)


@dataclass(slots=True, unsafe_hash=True)
class Connect:
    """``connect(a, b);``"""

    a: ComponentRef
    b: ComponentRef
    span: Span = field(compare=False, default=NOWHERE)


@dataclass(slots=True, unsafe_hash=True)
class Assignment:
    """``target := value;`` in an algorithm section."""

    target: ComponentRef
    value: Expr
    span: Span = field(compare=False, default=NOWHERE)


@dataclass(slots=True, unsafe_hash=True)
class IfStatement:
    """``if c then ... elseif c2 then ... else ... end if;`` in an algorithm section."""

    branches: tuple[tuple[Expr, tuple["Statement", ...]], ...]
    else_: tuple["Statement", ...] = ()
    span: Span = field(compare=False, default=NOWHERE)


@dataclass(slots=True, unsafe_hash=True)
class WhenStatement:
    """``when c then ... elsewhen c2 then ... end when;`` in an algorithm section."""

    branches: tuple[tuple[Expr, tuple["Statement", ...]], ...]
    span: Span = field(compare=False, default=NOWHERE)


@dataclass(slots=True, unsafe_hash=True)
class CallStatement:
    """``f(args);`` in an algorithm section (``reinit``, ``assert``, ``terminate``)."""

    call: "Call"
    span: Span = field(compare=False, default=NOWHERE)


@dataclass(slots=True, unsafe_hash=True)
class IfEquation:
    """``if c then ... elseif c2 then ... else ... end if;`` among the equations."""

    branches: tuple[tuple[Expr, tuple["EquationItem", ...]], ...]
    else_: tuple["EquationItem", ...] = ()
    span: Span = field(compare=False, default=NOWHERE)


@dataclass(slots=True, unsafe_hash=True)
class WhenEquation:
    """``when c then ... elsewhen c2 then ... end when;`` among the equations."""

    branches: tuple[tuple[Expr, tuple["EquationItem", ...]], ...]
    span: Span = field(compare=False, default=NOWHERE)


@dataclass(slots=True, unsafe_hash=True)
class CallEquation:
    """``f(args);`` among the equations (``reinit``, ``assert``, ``terminate``)."""

    call: "Call"
    span: Span = field(compare=False, default=NOWHERE)


@dataclass(slots=True, unsafe_hash=True)
class ForEquation:
    """``for i in r loop equations end for;``"""

    indices: tuple[ForIndex, ...]
    equations: tuple["EquationItem", ...]
    span: Span = field(compare=False, default=NOWHERE)


@dataclass(slots=True, unsafe_hash=True)
class ForStatement:
    """``for i in r loop statements end for;``"""

    indices: tuple[ForIndex, ...]
    body: tuple["Statement", ...]
    span: Span = field(compare=False, default=NOWHERE)


@dataclass(slots=True, unsafe_hash=True)
class WhileStatement:
    """``while condition loop statements end while;``"""

    condition: Expr
    body: tuple["Statement", ...]
    span: Span = field(compare=False, default=NOWHERE)


@dataclass(slots=True, unsafe_hash=True)
class TupleAssignment:
    """``(a, b) := f(x);`` (an empty position is None)."""

    targets: tuple[ComponentRef | None, ...]
    call: Call
    span: Span = field(compare=False, default=NOWHERE)


@dataclass(slots=True, unsafe_hash=True)
class Break:
    """``break;``"""

    span: Span = field(compare=False, default=NOWHERE)


@dataclass(slots=True, unsafe_hash=True)
class Return:
    """``return;``"""

    span: Span = field(compare=False, default=NOWHERE)


Statement = Union[Assignment, IfStatement, WhenStatement, CallStatement, ForStatement, WhileStatement,
                  TupleAssignment, Break, Return]
EquationItem = Union[Equation, Connect, IfEquation, WhenEquation, CallEquation, ForEquation]


# --------------------------------------------------------------------------- classes

@dataclass(slots=True, unsafe_hash=True)
class EnumLiteral:
    """A literal of an enumeration type, ``a "description"``."""

    name: str
    description: str = ""
    span: Span = field(compare=False, default=NOWHERE)


@dataclass(slots=True, unsafe_hash=True)
class ShortPrefix:
    """What a short class definition says about the components of its type:
    ``connector RealInput = input Real;``, ``type Vector = Real[3];``."""

    flow: bool = False
    variability: str | None = None
    causality: str | None = None
    dims: tuple[Expr, ...] = ()


@dataclass(slots=True, unsafe_hash=True)
class External:
    """An ``external "C" y = f(a, size(a, 1)) annotation(Include = ...)`` clause of a function:
    ``function`` is the external name (``""``: the default call, Modelica 12.9.1), ``result`` the
    output it returns (None: none, or the default), ``args`` the arguments as written."""

    language: str = ""
    span: Span = field(compare=False, default=NOWHERE)
    function: str = ""
    result: ComponentRef | None = None
    args: tuple[Expr, ...] = ()
    annotation: Annotation | None = None


CLASS_KINDS = ("model", "block", "connector", "function", "record", "package", "type")


@dataclass(slots=True, unsafe_hash=True)
class ClassDef:
    """A class definition of any kind; ``type X = Real(unit="V")`` is a short class (``short_base``)."""

    kind: str
    name: str
    description: str = ""
    extends: tuple[Extends, ...] = ()
    imports: tuple[Import, ...] = ()
    components: tuple[Component, ...] = ()
    classes: tuple["ClassDef", ...] = ()
    equations: tuple[EquationItem, ...] = ()
    initial_equations: tuple[EquationItem, ...] = ()
    algorithms: tuple[Statement, ...] = ()
    annotation: Annotation | None = None
    inverse: InverseSpec | None = None
    partial: bool = False
    expandable: bool = False
    short_base: str | None = None
    short_modifications: tuple[Modification, ...] = ()
    span: Span = field(compare=False, default=NOWHERE)
    name_span: Span = field(compare=False, default=NOWHERE)
    short_prefix: ShortPrefix | None = None             # the type prefix and dimensions of a short class
    enumeration: tuple[EnumLiteral, ...] | None = None  # the literals of ``type E = enumeration(...)``
    algorithm_sections: tuple[tuple[Statement, ...], ...] = ()   # each algorithm section, in order
    encapsulated: bool = False
    final: bool = False
    prefixes: ElementPrefixes | None = None             # of a nested class: redeclare, replaceable, ...
    external: External | None = None
    extends_class: bool = False                         # ``class extends B ... end B;``

    def component(self, name: str) -> Component | None:
        for comp in self.components:
            if comp.name == name:
                return comp
        return None

    def nested(self, name: str) -> "ClassDef | None":
        for cls in self.classes:
            if cls.name == name:
                return cls
        return None


@dataclass(slots=True, unsafe_hash=True)
class StoredDefinition:
    """One parsed file: an optional ``within`` and its top-level class(es)."""

    file: str
    within: str | None
    classes: tuple[ClassDef, ...]
