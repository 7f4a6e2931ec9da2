"""Typed abstract syntax tree of the .mdl language (docs/language.md).

Every node is a dataclass carrying the ``Span`` (a named tuple) of source text it came from, so
that every later pass can point a diagnostic at ``file:line:col``. Nodes are values: they compare
and hash by their fields, spans left out, and no pass changes one once the parser has made it (a
pass that needs another node makes a new one, e.g. with ``dataclasses.replace``). The classes
have slots, as a parsed model has many nodes.

A node's span fields (``span``, ``type_span``, ``name_span``) take a ``Span`` or the same place
packed into one int (``pack_span``), which is what the parser gives them: an int is no object
for the cyclic garbage collector to go through, a ``Span`` is. Reading the field gives a
``Span`` either way (made from the int at the first reading, and kept).
"""
from __future__ import annotations

import threading
from dataclasses import dataclass, field, fields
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


# --------------------------------------------------------------------------- packed spans

#: bits of a line, and of a column, in a packed position (files of up to 16 million lines and
#: columns; the parser keeps ``Span`` objects for a longer text)
POSITION_BITS = 24
POSITION_LIMIT = 1 << POSITION_BITS
_COLUMN_MASK = POSITION_LIMIT - 1
#: bits of a packed position ``line << POSITION_BITS | column``; a packed span is
#: ``file number << 2 * KEY_BITS | first position << KEY_BITS | last position``
KEY_BITS = 2 * POSITION_BITS
KEY_MASK = (1 << KEY_BITS) - 1
FILE_SHIFT = 2 * KEY_BITS
#: the files of packed spans, by number (one entry per file name parsed in this process)
_FILES: list[str] = []
_FILE_NUMBERS: dict[str, int] = {}
_FILES_LOCK = threading.Lock()
_new_span = tuple.__new__


def file_number(file: str) -> int:
    """The number of ``file`` in packed spans (the same for the same name, in this process)."""
    number = _FILE_NUMBERS.get(file)
    if number is None:
        with _FILES_LOCK:
            number = _FILE_NUMBERS.get(file)
            if number is None:
                number = _FILE_NUMBERS[file] = len(_FILES)
                _FILES.append(file)
    return number


def pack_span(span: Span) -> int:
    """``span`` as one int (its lines and columns below ``POSITION_LIMIT``)."""
    return (file_number(span.file) << FILE_SHIFT | (span.line << POSITION_BITS | span.column) << KEY_BITS
            | span.end_line << POSITION_BITS | span.end_column)


def unpack_span(packed: int) -> Span:
    """The ``Span`` of a packed span."""
    first, last = packed >> KEY_BITS & KEY_MASK, packed & KEY_MASK
    return _new_span(Span, (_FILES[packed >> FILE_SHIFT], first >> POSITION_BITS, first & _COLUMN_MASK,
                            last >> POSITION_BITS, last & _COLUMN_MASK))


def span_keys(span: int | Span) -> tuple[int, int]:
    """The packed first and last positions (``line << POSITION_BITS | column``) of a span, packed or not."""
    if type(span) is int:
        return span >> KEY_BITS & KEY_MASK, span & KEY_MASK
    return span.line << POSITION_BITS | span.column, span.end_line << POSITION_BITS | span.end_column


def packed_span(node) -> int | Span:
    """What the span field of ``node`` holds: a packed span (an int), or a ``Span``."""
    return type(node).__dict__["_span"].__get__(node)


#: the fields of a node that hold a span
_SPAN_FIELDS = ("span", "type_span", "name_span")


def _span_property(slot) -> property:
    """The span field stored in the slot ``slot``: a ``Span`` or a packed span given, a ``Span``
    read."""
    get, put = slot.__get__, slot.__set__

    def read(node) -> Span:
        value = get(node)
        if type(value) is int:
            value = unpack_span(value)
            put(node, value)
        return value
    return property(read, put, doc="the node's place in its source file (a ``Span``)")


def _getstate(node) -> tuple:
    """The fields' values of ``node`` (spans as ``Span``: a file number is only valid in its process)."""
    return tuple(getattr(node, f.name) for f in fields(node))


def _setstate(node, state: tuple) -> None:
    for f, value in zip(fields(node), state):
        object.__setattr__(node, f.name, value)


def node(cls: type | None = None, /, **properties):
    """``dataclass(slots=True, unsafe_hash=True)`` for an AST node, the span fields stored in slots
    of their own (``_span``, ...) behind a property that makes a ``Span`` of a packed one.
    ``properties`` gives other fields stored so: field name -> a function of the class that
    makes its property (the slot is ``_name``). A class may write its ``__init__`` out (same
    parameters as the fields, tests/frontend checks them) to store into those slots directly:
    the nodes the parser makes most, which a property setter per span would slow by a third."""
    if cls is None:
        return lambda cls: node(cls, **properties)
    cls = dataclass(unsafe_hash=True)(cls)
    names = [f.name for f in fields(cls)]
    stored = {name: _span_property for name in names if name in _SPAN_FIELDS} | properties
    namespace = {k: v for k, v in cls.__dict__.items() if k not in names and k not in ("__dict__", "__weakref__")}
    namespace["__slots__"] = tuple(f"_{n}" if n in stored else n for n in names)
    namespace["__getstate__"], namespace["__setstate__"] = _getstate, _setstate
    new = type(cls)(cls.__name__, cls.__bases__, namespace)
    new.__qualname__ = cls.__qualname__
    for name, make in stored.items():
        setattr(new, name, make(new.__dict__[f"_{name}"]) if make is _span_property else make(new))
    return new


# --------------------------------------------------------------------------- expressions

@node
class Number:
    """A number literal; ``text`` as written, ``is_integer`` when it has no '.' or exponent."""

    value: float
    text: str
    span: Span = field(compare=False, default=NOWHERE)
    is_integer: bool = False

    def __init__(self, value: float, text: str, span: Span | int = NOWHERE, is_integer: bool = False) -> None:
        self.value = value
        self.text = text
        self._span = span
        self.is_integer = is_integer


@node
class Bool:
    """``true`` or ``false``."""

    value: bool
    span: Span = field(compare=False, default=NOWHERE)


@node
class String:
    """A string literal, escapes replaced."""

    value: str
    span: Span = field(compare=False, default=NOWHERE)

    def __init__(self, value: str, span: Span | int = NOWHERE) -> None:
        self.value = value
        self._span = span


@node
class RefPart:
    """One dotted part of a component reference, ``name[subscripts]``."""

    name: str
    subscripts: tuple["Expr", ...] = ()
    span: Span = field(compare=False, default=NOWHERE)


def _parts_property(cls: type) -> property:
    """``ComponentRef.parts``: the parts stored, or the one part of a plain name stored as the
    name (a str), made at the first reading (its span is the reference's), and kept."""
    get, put, span = cls.__dict__["_parts"].__get__, cls.__dict__["_parts"].__set__, cls.__dict__["_span"].__get__

    def read(ref) -> tuple[RefPart, ...]:
        parts = get(ref)
        if type(parts) is str:
            parts = (RefPart(parts, (), span(ref)),)
            put(ref, parts)
        return parts
    return property(read, put, doc="the dotted parts of the reference")


@node(parts=_parts_property)
class ComponentRef:
    """A (possibly dotted, possibly subscripted) reference such as ``engine.flange_b.tau``.

    ``parts`` may be given as a plain name (a str): a reference of one part without subscripts,
    whose span is the reference's, kept as the name (the parser makes them so, which saves a
    part and a tuple per name in a file); ``parts`` reads as the tuple of parts either way (made
    at the first reading, and kept: a pass reads a reference's parts again and again)."""

    parts: tuple[RefPart, ...] | str
    span: Span = field(compare=False, default=NOWHERE)

    def __init__(self, parts: tuple[RefPart, ...] | str, span: Span | int = NOWHERE) -> None:
        self._parts = parts
        self._span = span

    @property
    def dotted(self) -> str:
        """The name without subscripts, e.g. ``'gear.ratio'``."""
        parts = self._parts
        return parts if type(parts) is str else ".".join(p.name for p in parts)

    @property
    def has_subscripts(self) -> bool:
        parts = self._parts
        return type(parts) is not str and any(p.subscripts for p in parts)

    def __eq__(self, other):
        if other.__class__ is not self.__class__:
            return NotImplemented
        mine, theirs = self._parts, other._parts
        if type(mine) is str and type(theirs) is str:
            return mine == theirs
        return self.parts == other.parts


def _reference_hash(ref: ComponentRef) -> int:
    """The hash of a ``ComponentRef``: the dataclass's ``hash((ref.parts,))``, of a plain name
    without making its part (a tuple hashes its items' hashes, a part's is that of
    ``(name, subscripts)``)."""
    parts = ref._parts
    return hash((((parts, ()),),)) if type(parts) is str else hash((parts,))


ComponentRef.__hash__ = _reference_hash


@node
class UnaryOp:
    """``-x``, ``+x``, ``not b``."""

    op: str                  # '-', '+', 'not'
    operand: "Expr"
    span: Span = field(compare=False, default=NOWHERE)

    def __init__(self, op: str, operand: "Expr", span: Span | int = NOWHERE) -> None:
        self.op = op
        self.operand = operand
        self._span = span


@node
class BinaryOp:
    """``left op right``; element-wise operators (``.*``) keep their dot."""

    op: str                  # '+', '-', '*', '/', '^', '<', '<=', '>', '>=', '==', '<>', 'and', 'or'
    left: "Expr"
    right: "Expr"
    span: Span = field(compare=False, default=NOWHERE)

    def __init__(self, op: str, left: "Expr", right: "Expr", span: Span | int = NOWHERE) -> None:
        self.op = op
        self.left = left
        self.right = right
        self._span = span


@node
class IfExpr:
    """``if c1 then e1 elseif c2 then e2 else e3``: ``branches`` = ((c1, e1), (c2, e2))."""

    branches: tuple[tuple["Expr", "Expr"], ...]
    else_: "Expr"
    span: Span = field(compare=False, default=NOWHERE)


@node
class NamedArg:
    """``name = value`` in a call."""

    name: str
    value: "Expr"
    span: Span = field(compare=False, default=NOWHERE)


@node
class Call:
    """A function call ``f(a, b, name=c)``: built-ins (``der``, ``sqrt``, ...) or user functions."""

    func: ComponentRef
    args: tuple["Expr", ...]
    named_args: tuple[NamedArg, ...] = ()
    span: Span = field(compare=False, default=NOWHERE)
    output: int = 0          # which output of a function with several: k of (a, b) = f(x) (0: the first)
    element: tuple[int, ...] = ()   # of an array output: the element (0-based) this call stands for

    def __init__(self, func: ComponentRef, args: tuple["Expr", ...], named_args: tuple[NamedArg, ...] = (),
                 span: Span | int = NOWHERE, output: int = 0, element: tuple[int, ...] = ()) -> None:
        self.func = func
        self.args = args
        self.named_args = named_args
        self._span = span
        self.output = output
        self.element = element

    @property
    def name(self) -> str:
        return self.func.dotted


@node
class ArrayLit:
    """``{e1, e2, ...}``."""

    elements: tuple["Expr", ...]
    span: Span = field(compare=False, default=NOWHERE)


@node
class MatrixLit:
    """``[a, b; c, d]``: rows of elements, concatenated along the columns then the rows."""

    rows: tuple[tuple["Expr", ...], ...]
    span: Span = field(compare=False, default=NOWHERE)


@node
class Range:
    """``start:stop`` or ``start:step:stop``."""

    start: "Expr"
    stop: "Expr"
    step: "Expr | None" = None
    span: Span = field(compare=False, default=NOWHERE)


@node
class End:
    """``end`` in a subscript: the size of the dimension it indexes."""

    span: Span = field(compare=False, default=NOWHERE)


@node
class ForIndex:
    """``i in range`` of a for-equation, for-loop or comprehension (``range`` None: ``for i``)."""

    name: str
    range: "Expr | None"
    span: Span = field(compare=False, default=NOWHERE)


@node
class Comprehension:
    """``{expr for i in r, j in s}``, and the argument of a reduction ``sum(expr for i in r)``."""

    expr: "Expr"
    indices: tuple[ForIndex, ...]
    span: Span = field(compare=False, default=NOWHERE)


@node
class Tuple:
    """``(a, b)``: the outputs of a call with several, on the left of an equation or assignment
    (an empty position is None: ``(a, , c)``)."""

    elements: tuple["Expr | None", ...]
    span: Span = field(compare=False, default=NOWHERE)


Expr = Union[Number, Bool, String, ComponentRef, UnaryOp, BinaryOp, IfExpr, Call, ArrayLit, MatrixLit, Range,
             End, Comprehension, Tuple]


# --------------------------------------------------------------------------- modifications

@node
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

    def __init__(self, name: str, nested: tuple["Modification", ...] = (), value: Expr | None = None,
                 each: bool = False, final: bool = False, span: Span | int = NOWHERE) -> None:
        self.name = name
        self.nested = nested
        self.value = value
        self.each = each
        self.final = final
        self._span = span


# --------------------------------------------------------------------------- annotations

@node
class Annotation:
    """An ``annotation(...)``, kept as data (a modifier list); only ``inverse`` is interpreted."""

    modifications: tuple[Modification, ...]
    span: Span = field(compare=False, default=NOWHERE)

    def get(self, name: str) -> Modification | None:
        for mod in self.modifications:
            if mod.name == name:
                return mod
        return None


@node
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

@node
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


@node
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


@node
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


@node
class Extends:
    """``extends Base(modifications);``"""

    base: str
    modifications: tuple[Modification, ...] = ()
    span: Span = field(compare=False, default=NOWHERE)


@node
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

@node
class Equation:
    """``lhs = rhs;``"""

    lhs: Expr
    rhs: Expr
    description: str = ""
    span: Span = field(compare=False, default=NOWHERE)

    def __init__(self, lhs: Expr, rhs: Expr, description: str = "", span: Span | int = NOWHERE) -> None:
        self.lhs = lhs
        self.rhs = rhs
        self.description = description
        self._span = span


@node
class Connect:
    """``connect(a, b);``"""

    a: ComponentRef
    b: ComponentRef
    span: Span = field(compare=False, default=NOWHERE)


@node
class Assignment:
    """``target := value;`` in an algorithm section."""

    target: ComponentRef
    value: Expr
    span: Span = field(compare=False, default=NOWHERE)


@node
class IfStatement:
    """``if c then ... elseif c2 then ... else ... end if;`` in an algorithm section."""

    branches: tuple[tuple[Expr, tuple["Statement", ...]], ...]
    else_: tuple["Statement", ...] = ()
    span: Span = field(compare=False, default=NOWHERE)


@node
class WhenStatement:
    """``when c then ... elsewhen c2 then ... end when;`` in an algorithm section."""

    branches: tuple[tuple[Expr, tuple["Statement", ...]], ...]
    span: Span = field(compare=False, default=NOWHERE)


@node
class CallStatement:
    """``f(args);`` in an algorithm section (``reinit``, ``assert``, ``terminate``)."""

    call: "Call"
    span: Span = field(compare=False, default=NOWHERE)


@node
class IfEquation:
    """``if c then ... elseif c2 then ... else ... end if;`` among the equations."""

    branches: tuple[tuple[Expr, tuple["EquationItem", ...]], ...]
    else_: tuple["EquationItem", ...] = ()
    span: Span = field(compare=False, default=NOWHERE)


@node
class WhenEquation:
    """``when c then ... elsewhen c2 then ... end when;`` among the equations."""

    branches: tuple[tuple[Expr, tuple["EquationItem", ...]], ...]
    span: Span = field(compare=False, default=NOWHERE)


@node
class CallEquation:
    """``f(args);`` among the equations (``reinit``, ``assert``, ``terminate``)."""

    call: "Call"
    span: Span = field(compare=False, default=NOWHERE)


@node
class ForEquation:
    """``for i in r loop equations end for;``"""

    indices: tuple[ForIndex, ...]
    equations: tuple["EquationItem", ...]
    span: Span = field(compare=False, default=NOWHERE)


@node
class ForStatement:
    """``for i in r loop statements end for;``"""

    indices: tuple[ForIndex, ...]
    body: tuple["Statement", ...]
    span: Span = field(compare=False, default=NOWHERE)


@node
class WhileStatement:
    """``while condition loop statements end while;``"""

    condition: Expr
    body: tuple["Statement", ...]
    span: Span = field(compare=False, default=NOWHERE)


@node
class TupleAssignment:
    """``(a, b) := f(x);`` (an empty position is None)."""

    targets: tuple[ComponentRef | None, ...]
    call: Call
    span: Span = field(compare=False, default=NOWHERE)


@node
class Break:
    """``break;``"""

    span: Span = field(compare=False, default=NOWHERE)


@node
class Return:
    """``return;``"""

    span: Span = field(compare=False, default=NOWHERE)


Statement = Union[Assignment, IfStatement, WhenStatement, CallStatement, ForStatement, WhileStatement,
                  TupleAssignment, Break, Return]
EquationItem = Union[Equation, Connect, IfEquation, WhenEquation, CallEquation, ForEquation]


# --------------------------------------------------------------------------- classes

@node
class EnumLiteral:
    """A literal of an enumeration type, ``a "description"``."""

    name: str
    description: str = ""
    span: Span = field(compare=False, default=NOWHERE)


@node
class ShortPrefix:
    """What a short class definition says about the components of its type:
    ``connector RealInput = input Real;``, ``type Vector = Real[3];``."""

    flow: bool = False
    variability: str | None = None
    causality: str | None = None
    dims: tuple[Expr, ...] = ()


@node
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


@node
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


@node
class StoredDefinition:
    """One parsed file: an optional ``within`` and its top-level class(es)."""

    file: str
    within: str | None
    classes: tuple[ClassDef, ...]
