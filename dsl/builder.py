"""The AST builder: one function per rule of grammar.lark, called as the parser reduces it.

Each function takes the reduced rule's children (a token as its index in the ``Tokens``, a rule
as the value its own function made), the index of its first token and of its last, and returns
the rule's value: an ``mdlsim.dsl.ast`` node, or one of the small types below for the parts of a
node that its parent puts together. Problems that only the parser can see (a misspelt keyword
read as a name, an ``end`` name that does not match) are reported to ``diagnostics``.
"""
from __future__ import annotations

import difflib
from dataclasses import dataclass, field, replace
from functools import lru_cache

from . import ast
from .ast import KEY_BITS, POSITION_BITS, Span, pack_span, packed_span, unpack_span
from .diagnostics import Diagnostic
from .inverse import read_inverse
from .scanner import Tokens, VirtualTok

#: a span held by the builder's own types: packed (``mdlsim.dsl.ast.pack_span``), as the nodes get it
PackedSpan = int
_STRING_ESCAPES = {"n": "\n", "t": "\t", "r": "\r", "\\": "\\", '"': '"', "'": "'",
                   "a": "\a", "b": "\b", "f": "\f", "v": "\v", "?": "?"}
_SECTION_KEYWORDS = ("equation", "algorithm", "protected", "public", "initial")


def _when_branches(children, kinds) -> tuple:
    """The branches of a when equation or statement: (condition, body) of the when, then of
    each elsewhen (children: WHEN, the condition, THEN, the body and the elsewhens, END, WHEN, the
    comment)."""
    body, branches = [], []
    for c in children[3:]:
        if type(c) is ElseWhen:
            branches.append((c.condition, c.body))
        elif isinstance(c, kinds):
            body.append(c)
    return ((children[1], tuple(body)),) + tuple(branches)


def unescape(body: str) -> str:
    """The value of a string literal's body: backslash escapes replaced."""
    if "\\" not in body:
        return body
    out, i = [], 0
    while i < len(body):
        ch = body[i]
        if ch == "\\" and i + 1 < len(body):
            out.append(_STRING_ESCAPES.get(body[i + 1], body[i + 1]))
            i += 2
        else:
            out.append(ch)
            i += 1
    return "".join(out)


@lru_cache(maxsize=512)
def _section_keyword(name: str) -> str | None:
    """The section keyword a type name is a misspelling of ('equations' -> 'equation'), if any."""
    match = difflib.get_close_matches(name.lower(), _SECTION_KEYWORDS, n=1, cutoff=0.8)
    return match[0] if match and name != match[0] else None


def _class_names(cls: ast.ClassDef) -> set[str]:
    """The names of ``cls`` and of the classes nested in it."""
    return {cls.name}.union(*(_class_names(c) for c in cls.classes))


# ----------------------------------------------------------------------------- parts of nodes

@dataclass(slots=True)
class Within:
    """``within name;`` (an empty name for ``within;``)."""

    name: str


@dataclass(slots=True)
class ClassKind:
    """The kind keyword of a class, ``expandable`` for ``expandable connector``."""

    kind: str
    expandable: bool


@dataclass(slots=True)
class ClassPrefix:
    """The prefixes of a class being parsed (the error recovery looks for it on the stack)."""

    partial: bool
    kind: str
    expandable: bool


@dataclass(slots=True)
class Composition:
    """The elements, equations and algorithms of a class body, sorted by kind."""

    extends: tuple[ast.Extends, ...] = ()
    imports: tuple[ast.Import, ...] = ()
    components: tuple[ast.Component, ...] = ()
    classes: tuple[ast.ClassDef, ...] = ()
    equations: tuple[ast.EquationItem, ...] = ()
    initial_equations: tuple[ast.EquationItem, ...] = ()
    algorithms: tuple[ast.Statement, ...] = ()
    annotation: ast.Annotation | None = None
    algorithm_sections: tuple[tuple[ast.Statement, ...], ...] = ()
    external: ast.External | None = None


@dataclass(slots=True)
class ClassSpecifier:
    """What a class specifier gives its class: name, description and body, or for a short class
    (``type Voltage = Real(unit="V")``) the base, its prefix and its modifications, or for an
    enumeration its literals."""

    name: str
    name_span: PackedSpan
    description: str = ""
    body: Composition = field(default_factory=Composition)
    short_base: str | None = None
    short_modifications: tuple[ast.Modification, ...] = ()
    short_prefix: ast.ShortPrefix | None = None
    enumeration: tuple[ast.EnumLiteral, ...] | None = None
    extends_class: bool = False


@dataclass(slots=True)
class Elements:
    """The elements of a public or protected section."""

    items: list


@dataclass(slots=True)
class EquationSection:
    """An ``equation`` or ``initial equation`` section: equations and annotations."""

    initial: bool
    items: list


@dataclass(slots=True)
class AlgorithmSection:
    """An ``algorithm`` section: statements and annotations; ``virtual`` when the error recovery
    inserted its keyword."""

    initial: bool
    items: list
    span: PackedSpan
    virtual: bool


@dataclass(slots=True)
class TypeName:
    """The type of a declaration (or the base of an extends clause or short class)."""

    name: str
    span: PackedSpan


@dataclass(frozen=True, slots=True)
class TypePrefix:
    """``flow``, ``stream``, the variability and the causality of a declaration."""

    flow: bool = False
    stream: bool = False
    variability: str | None = None
    causality: str | None = None


NO_PREFIX = TypePrefix()


class Subscripts(tuple):
    """``[e1, e2, :]``: the subscript expressions."""

    __slots__ = ()


class ClassModification(tuple):
    """``(a = 1, b(c = 2))``: the modifications."""

    __slots__ = ()


class Imports(list):
    """The imports of one ``import A.{B, C};``."""

    __slots__ = ()


class ForIndices(list):
    """``i in r, j in s`` of a for-equation, for-loop or comprehension."""

    __slots__ = ()


@dataclass(slots=True)
class Prefixes:
    """``redeclare``, ``final``, ``inner``, ``outer`` before an element."""

    final: bool = False
    redeclare: bool = False
    inner: bool = False
    outer: bool = False
    span: PackedSpan | None = None


@dataclass(slots=True)
class Constraint:
    """``constrainedby Name(modifications)`` of a replaceable element."""

    name: str
    modifications: tuple


@dataclass(slots=True)
class Condition:
    """``if condition`` of a conditional component."""

    expr: ast.Expr
    span: PackedSpan


@dataclass(slots=True)
class Modifier:
    """The modification of a declaration or of an argument: ``(nested) = value``."""

    nested: tuple[ast.Modification, ...]
    value: ast.Expr | None


@dataclass(slots=True)
class Comment:
    """The description string and the annotation after a declaration, equation or clause."""

    description: str
    annotation: ast.Annotation | None


@dataclass(slots=True)
class Declaration:
    """One declared name of a component clause, with what is written after it."""

    name: str
    name_span: PackedSpan
    span: PackedSpan
    dims: tuple
    modifications: tuple
    binding: ast.Expr | None
    comment: Comment
    condition: ast.Expr | None = None


@dataclass(slots=True)
class ExternalCall:
    """``y = f(a, b)`` of an external clause."""

    function: str
    result: object
    args: tuple


@dataclass(slots=True)
class CallArgs:
    """The positional and the named arguments of a call (``end``: the index of its ')')."""

    args: list
    named: list
    end: int = -1


@dataclass(slots=True)
class ElseIf:
    """``elseif condition then statements`` of an if statement."""

    condition: ast.Expr
    body: tuple


@dataclass(slots=True)
class Else:
    """``else statements`` of an if statement."""

    body: tuple


@dataclass(slots=True)
class ElseWhen:
    """``elsewhen condition then ...`` of a when equation or statement."""

    condition: ast.Expr
    body: tuple


#: the rules whose value is their first child (an item and its ';'): the driver passes it on
#: without calling the builder
FIRST_CHILD = frozenset(("element_item", "equation_item", "statement_item"))
_NO_ARGS = CallArgs([], [])
_NO_COMMENT = Comment("", None)
_NO_PREFIXES = Prefixes()
#: the values of the rules that match no token here (no description, no prefix): the driver
#: pushes them without calling the builder
EMPTY_VALUES = {"description": "", "type_prefix": NO_PREFIX, "element_prefixes": _NO_PREFIXES}
_STATEMENTS = (ast.Assignment, ast.IfStatement, ast.WhenStatement, ast.ForStatement, ast.WhileStatement,
               ast.CallStatement, ast.TupleAssignment, ast.Break, ast.Return)
_EQUATIONS = (ast.Equation, ast.Connect, ast.IfEquation, ast.WhenEquation, ast.ForEquation, ast.CallEquation)
_PREFIX_WORDS = {"FINAL": "final", "REDECLARE": "redeclare", "INNER": "inner", "OUTER": "outer"}
_VARIABILITIES = {"DISCRETE": "discrete", "PARAMETER": "parameter", "CONSTANT": "constant"}
_CAUSALITIES = {"INPUT": "input", "OUTPUT": "output"}


# ----------------------------------------------------------------------------- the builder

class AstBuilder:
    """Builds the AST of one text from the parser's reductions (a function per rule)."""

    def __init__(self, tokens: Tokens, file: str) -> None:
        self.file = file
        self.tokens = tokens
        self.types, self.texts = tokens.types, tokens.texts
        self.lines, self.columns = tokens.lines, tokens.columns
        self.end_lines, self.last_columns = tokens.end_lines, tokens.last_columns
        self.diagnostics: list[Diagnostic] = []
        #: type names that look like a misspelt section keyword ('equations'), reported at the end of the
        #: file unless it defines a class of that name (a class Equations used as a type)
        self._typos: list[tuple[str, str, PackedSpan]] = []
        #: the packed span of an empty place in the file (its file number, no line nor column)
        self.nowhere = pack_span(Span(file, 0, 0, 0, 0))

    # ------------------------------------------------------------------ helpers
    def _span(self, first: int, last: int) -> PackedSpan:
        """The packed span from token ``first`` to token ``last`` (an empty one when ``last < first``)."""
        if last < first:
            return self.nowhere
        return (self.nowhere | (self.lines[first] << POSITION_BITS | self.columns[first]) << KEY_BITS
                | self.end_lines[last] << POSITION_BITS | self.last_columns[last])

    def _tspan(self, tok: int) -> PackedSpan:
        """The packed span of token ``tok``."""
        return (self.nowhere | (self.lines[tok] << POSITION_BITS | self.columns[tok]) << KEY_BITS
                | self.end_lines[tok] << POSITION_BITS | self.last_columns[tok])

    def _span_from(self, start: PackedSpan | Span, last: int) -> PackedSpan:
        """The packed span from the start of ``start`` to token ``last``."""
        start = start if type(start) is int else pack_span(start)
        return start >> KEY_BITS << KEY_BITS | self.end_lines[last] << POSITION_BITS | self.last_columns[last]

    def _text(self, tok: int) -> str:
        return str(self.texts[tok])

    def _virtual(self, tok: int) -> bool:
        return type(self.texts[tok]) is VirtualTok

    def _report(self, message: str, span: PackedSpan | Span) -> None:
        self.diagnostics.append(Diagnostic(message, unpack_span(span) if type(span) is int else span))

    def _has(self, children: list, terminal: str) -> bool:
        """Whether a token of ``terminal`` is among ``children``."""
        return any(type(c) is int and self.types[c] == terminal for c in children)

    def _section_typo(self, type_name: str, span: PackedSpan) -> None:
        """'equations' (or 'algoritm', 'protect', ...) read as the type of a declaration."""
        keyword = _section_keyword(type_name)
        if keyword is not None:
            self._typos.append((type_name, keyword, span))

    def _misplaced_inverse(self, annotation: ast.Annotation | None, where: str) -> None:
        """The inverse annotation belongs to the class; written after an item it would be lost."""
        mod = annotation.get("inverse") if annotation is not None else None
        if mod is not None:
            self._report(f"the inverse annotation belongs to the class, not to {where}: write it as an "
                         "item of its own (is a ';' missing before 'annotation'?)", mod.span)

    # ------------------------------------------------------------------ files and classes
    def start(self, children, first, last):
        within = None
        classes = []
        for c in children:
            if type(c) is Within:
                within = c.name
            elif type(c) is ast.ClassDef:
                classes.append(c)
        defined = set().union(*(_class_names(c) for c in classes)) if classes else set()
        for type_name, keyword, span in self._typos:
            if type_name not in defined:
                self._report(f"unknown keyword '{type_name}' (did you mean '{keyword}'?)", span)
        return ast.StoredDefinition(self.file, within, tuple(classes))

    def within_clause(self, children, first, last):
        return Within(children[1] if len(children) > 1 else "")

    def top_class(self, children, first, last):
        return children[-1]

    def class_definition(self, children, first, last):
        prefix, spec = children[-2], children[-1]
        body = spec.body
        kind = "model" if prefix.kind == "class" else prefix.kind
        inverse = read_inverse(body.annotation) if kind != "function" else None   # (Modelica's own, in a function)
        return ast.ClassDef(
            kind=kind, name=spec.name, description=spec.description, extends=body.extends, imports=body.imports,
            components=body.components, classes=body.classes, equations=body.equations,
            initial_equations=body.initial_equations, algorithms=body.algorithms, annotation=body.annotation,
            inverse=inverse, partial=prefix.partial, expandable=prefix.expandable, short_base=spec.short_base,
            short_modifications=spec.short_modifications, span=self._span(first, last), name_span=spec.name_span,
            short_prefix=spec.short_prefix, enumeration=spec.enumeration,
            algorithm_sections=body.algorithm_sections, encapsulated=len(children) > 2, external=body.external,
            extends_class=spec.extends_class)

    def class_prefixes(self, children, first, last):
        kind = children[-1]
        return ClassPrefix(len(children) > 1, kind.kind, kind.expandable)

    def class_kind(self, children, first, last):
        # 'operator record' and 'operator function' are operator classes; 'pure'/'impure' functions are functions
        operator = len(children) > 1 and any(self.types[c] == "OPERATOR" for c in children)
        kind = "operator" if operator else self._text(children[-1]).lower()
        return ClassKind(kind, self.types[children[0]] == "EXPANDABLE")

    def long_class_specifier(self, children, first, last):
        name_tok, description, body, _end, end_tok = children
        self._check_end(name_tok, end_tok)
        return ClassSpecifier(self._text(name_tok), self._tspan(name_tok), description, body)

    def extends_class_specifier(self, children, first, last):
        name_tok, end_tok, body = children[1], children[-1], children[-3]
        self._check_end(name_tok, end_tok)
        return ClassSpecifier(self._text(name_tok), self._tspan(name_tok), children[-4], body, extends_class=True)

    def _check_end(self, name_tok: int, end_tok: int) -> None:
        """The name after 'end' is the class's."""
        name, end = self._text(name_tok), self._text(end_tok)
        if end != name and not self._virtual(end_tok) and not self._virtual(name_tok):
            self._report(f"'end {end}' does not match the class name '{name}' "
                         f"(expected 'end {name};')", self._tspan(end_tok))

    def short_class_specifier(self, children, first, last):
        name_tok = children[0]
        spec = ClassSpecifier(self._text(name_tok), self._tspan(name_tok))
        prefix, dims = NO_PREFIX, ()
        for c in children[1:]:
            if type(c) is TypeName:
                spec.short_base = c.name
            elif type(c) is ClassModification:
                spec.short_modifications = tuple(c)
            elif type(c) is Comment:
                spec.description = c.description
            elif type(c) is Subscripts:
                dims = tuple(c)
            elif type(c) is TypePrefix:
                prefix = c
        if prefix.stream:
            self._report("stream variables are not part of the .mdl language: use 'flow' and potential "
                         "variables", spec.name_span)
        if prefix is not NO_PREFIX or dims:
            spec.short_prefix = ast.ShortPrefix(prefix.flow, prefix.variability, prefix.causality, dims)
        return spec

    def enumeration_specifier(self, children, first, last):
        name_tok, literals, comment = children[0], children[2] if len(children) > 3 else [], children[-1]
        spec = ClassSpecifier(self._text(name_tok), self._tspan(name_tok), comment.description)
        spec.enumeration = tuple(literals)
        seen = set()
        for literal in spec.enumeration:
            if literal.name in seen:
                self._report(f"the enumeration literal '{literal.name}' is given twice", literal.span)
            seen.add(literal.name)
        return spec

    def open_enumeration(self, children, first, last):
        spec = self.enumeration_specifier(children[:2] + children[-1:], first, last)
        self._report("enumeration(:) (an enumeration whose literals a redeclaration gives) is not supported: "
                     "list the literals", self._span(first, last))
        return spec

    def enum_list(self, children, first, last):
        return list(children)

    def enumeration_literal(self, children, first, last):
        return ast.EnumLiteral(self._text(children[0]), children[1].description, self._tspan(children[0]))

    def composition(self, children, first, last):
        elements = list(children[0])
        equations, initial_equations, algorithms, annotations, sections = [], [], [], [], []
        external = None
        for section in children[1:]:
            if type(section) is Elements:
                elements.extend(section.items)
                continue
            if type(section) is ast.External:
                external = section
                continue
            if type(section) is EquationSection:
                target = initial_equations if section.initial else equations
            else:
                if section.initial and not section.virtual:
                    self._report("'initial algorithm' sections are not supported; use 'initial equation'",
                                 section.span)
                target = algorithms
                sections.append(tuple(item for item in section.items if type(item) is not ast.Annotation))
            for item in section.items:
                (annotations if type(item) is ast.Annotation else target).append(item)
        body = _sorted_elements(elements, annotations)
        body.equations, body.initial_equations = tuple(equations), tuple(initial_equations)
        body.algorithms, body.algorithm_sections, body.external = tuple(algorithms), tuple(sections), external
        return body

    def external_clause(self, children, first, last):
        language = next((unescape(self.texts[c][1:-1]) for c in children
                         if type(c) is int and self.types[c] == "STRING"), "")
        call = next((c for c in children if type(c) is ExternalCall), None)
        annotation = next((c for c in children if type(c) is ast.Annotation), None)
        if call is None:
            return ast.External(language, self._tspan(children[0]), annotation=annotation)
        return ast.External(language, self._tspan(children[0]), call.function, call.result, call.args, annotation)

    def external_call(self, children, first, last):
        refs = [c for c in children if type(c) is ast.ComponentRef]
        args = next((c for c in children if type(c) is CallArgs), CallArgs([], []))
        result = refs[0] if len(refs) == 2 else None
        return ExternalCall(refs[-1].dotted, result, tuple(args.args))

    def public_section(self, children, first, last):
        return Elements(children[-1])

    def protected_section(self, children, first, last):
        items = [tuple(replace(c, protected=True) for c in el) if type(el) is tuple else el for el in children[-1]]
        return Elements(items)

    def equation_section(self, children, first, last):
        return EquationSection(self._has(children, "INITIAL"), [c for c in children if type(c) is not int])

    def algorithm_section(self, children, first, last):
        virtual = any(type(c) is int and self._virtual(c) for c in children)
        return AlgorithmSection(self._has(children, "INITIAL"), [c for c in children if type(c) is not int],
                                self._span(first, last), virtual)

    def element_list(self, children, first, last):
        return list(children)

    def element_item(self, children, first, last):
        return children[0]

    def class_annotation(self, children, first, last):
        return children[0]

    def nested_class(self, children, first, last):
        return _with_prefixes(children[-1], children[0], None)

    def component_element(self, children, first, last):
        if children[0] is _NO_PREFIXES:
            return children[-1]                  # (the tuple of components of the clause)
        return tuple(_with_prefixes(c, children[0], None) for c in children[-1])

    def replaceable_class(self, children, first, last):
        constraint = children[3] if len(children) > 3 else None
        return _with_prefixes(children[2], children[0], constraint, self._tspan(children[1]))

    def replaceable_component(self, children, first, last):
        constraint = children[3] if len(children) > 3 else None
        span = self._tspan(children[1])
        return tuple(_with_prefixes(c, children[0], constraint, span) for c in children[2])

    def element_prefixes(self, children, first, last):
        if not children:
            return _NO_PREFIXES
        words = {_PREFIX_WORDS[self.types[c]] for c in children}
        return Prefixes("final" in words, "redeclare" in words, "inner" in words, "outer" in words,
                        self._span(first, last))

    def constraining_clause(self, children, first, last):
        mods = tuple(children[2]) if len(children) > 2 else ()
        return Constraint(children[1].name, mods)

    # ------------------------------------------------------------------ imports, extends
    def import_alias(self, children, first, last):
        return ast.Import(path=children[2], alias=self._text(children[1]), span=self._span(first, last))

    def import_all(self, children, first, last):
        if self._text(children[2]) != ".*":
            self._report("expected '.*' or ';' after the imported name", self._tspan(children[2]))
        return ast.Import(path=children[1], wildcard=True, span=self._span(first, last))

    def import_single(self, children, first, last):
        return ast.Import(path=children[1], span=self._span(first, last))

    def import_some(self, children, first, last):
        span = self._span(first, last)
        return Imports(ast.Import(path=f"{children[1]}.{name}", span=span) for name in children[2])

    def import_path(self, children, first, last):
        if len(children) == 1:
            return self._text(children[0])
        return f"{children[0]}.{self._text(children[1])}"

    def import_names(self, children, first, last):
        return [self._text(c) for c in children]

    def extends_clause(self, children, first, last):
        mods = next((tuple(c) for c in children[2:] if type(c) is ClassModification), ())
        return ast.Extends(children[1].name, mods, self._span(first, last))

    # ------------------------------------------------------------------ components
    def component_clause(self, children, first, last):
        # children: the type prefix, the type name, the subscripts?, the declarations
        prefix, type_name, type_span = children[0], children[1].name, children[1].span
        dims = tuple(children[2]) if len(children) > 3 else ()
        if prefix is NO_PREFIX and "." not in type_name:
            self._section_typo(type_name, type_span)
        if prefix.stream:
            self._report("stream variables are not part of the .mdl language: use 'flow' and potential "
                         "variables", self._span(first, first))
        variability, causality, flow, stream = prefix.variability, prefix.causality, prefix.flow, prefix.stream
        components = []
        for d in children[-1]:
            annotation = d.comment.annotation
            if annotation is not None:
                self._misplaced_inverse(annotation, "this declaration")
            components.append(ast.Component(
                d.name, type_name, variability, causality, flow, stream, dims + d.dims, d.modifications, d.binding,
                d.comment.description, annotation, False, False, d.span, type_span, d.name_span,
                condition=d.condition))
        return tuple(components)

    def type_prefix(self, children, first, last):
        return _type_prefix(tuple(map(self.types.__getitem__, children)))

    def type_specifier(self, children, first, last):
        return TypeName(children[0], self._span(first, last))

    def component_list(self, children, first, last):
        return list(children)

    def component_declaration(self, children, first, last):
        # children: the name, the subscripts?, the modifier?, the condition?, the comment
        name_tok = children[0]
        dims: tuple = ()
        nested: tuple = ()
        binding = condition = None
        for c in children[1:-1]:
            if type(c) is Subscripts:
                dims = tuple(c)
            elif type(c) is Condition:
                condition = c.expr
            else:
                nested, binding = c.nested, c.value
        return Declaration(self._text(name_tok), self._tspan(name_tok), self._span(first, last), dims, nested,
                           binding, children[-1], condition)

    component_declaration1 = component_declaration

    def condition_attribute(self, children, first, last):
        return Condition(children[1], self._span(first, last))

    def component_clause1(self, children, first, last):
        return self.component_clause(children[:2] + [[children[2]]], first, last)[0]

    # ------------------------------------------------------------------ modifications
    def mod_class(self, children, first, last):
        return Modifier(tuple(children[0]), children[1] if len(children) > 1 else None)

    def mod_value(self, children, first, last):
        return Modifier((), children[-1])

    def class_modification(self, children, first, last):
        return ClassModification(children[0] if children else ())

    def argument_list(self, children, first, last):
        return list(children)

    def element_modification(self, children, first, last):
        # children: EACH?, FINAL?, the name, the modifier?, the description
        each = final = False
        k = 0
        while type(children[k]) is int:          # EACH, FINAL (the name is a str)
            if self.types[children[k]] == "EACH":
                each = True
            else:
                final = True
            k += 1
        nested: tuple = ()
        value = None
        modifier = children[k + 1]
        if type(modifier) is Modifier:
            nested, value = modifier.nested, modifier.value
        return ast.Modification(children[k], nested, value, each, final, self._span(first, last))

    def _each_final(self, children) -> tuple[bool, bool]:
        """Whether ``each`` and ``final`` are among the tokens ``children``."""
        return self._has(children, "EACH"), self._has(children, "FINAL")

    def replaceable_modification(self, children, first, last):
        each, final = self._each_final(children)
        return ast.Redeclaration(children[-1], each, final, self._span(first, last))

    def redeclare_class(self, children, first, last):
        each, final = self._each_final(children)
        return ast.Redeclaration(children[-1], each, final, self._span(first, last))

    redeclare_component = redeclare_replaceable = redeclare_class

    def element_replaceable(self, children, first, last):
        constraint = children[2] if len(children) > 2 else None
        element = children[1]
        return _with_prefixes(element, _NO_PREFIXES, constraint, self._tspan(children[0]))

    def short_class_definition(self, children, first, last):
        return self.class_definition(children, first, last)

    # ------------------------------------------------------------------ equations and statements
    def equation_item(self, children, first, last):
        return children[0]

    def statement_item(self, children, first, last):
        return children[0]

    def equation(self, children, first, last):
        lhs, rhs, comment = children
        if comment.annotation is not None:
            self._misplaced_inverse(comment.annotation, "this equation")
        return ast.Equation(lhs, rhs, comment.description, self._span(first, last))

    def connect_clause(self, children, first, last):
        return ast.Connect(children[1], children[2], self._span(first, last))

    def for_equation(self, children, first, last):
        # FOR indices LOOP equations END FOR comment
        body = tuple(c for c in children[3:] if isinstance(c, _EQUATIONS))
        return ast.ForEquation(tuple(children[1]), body, self._span(first, last))

    def assignment(self, children, first, last):
        return ast.Assignment(children[0], children[2], self._span(first, last))

    def tuple_assignment(self, children, first, last):
        # (targets) := f(args) comment
        targets, ref, args = children[0], children[2], children[3]
        for target in targets:
            if target is not None and type(target) is not ast.ComponentRef:
                self._report("the outputs of a call are assigned to variables, not to expressions", target.span)
        call = ast.Call(ref, tuple(args.args), tuple(args.named), self._span_from(packed_span(ref), args.end))
        return ast.TupleAssignment(tuple(t if type(t) is ast.ComponentRef else None for t in targets),
                                   call, self._span(first, last))

    def break_statement(self, children, first, last):
        return ast.Break(self._span(first, last))

    def return_statement(self, children, first, last):
        return ast.Return(self._span(first, last))

    def for_statement(self, children, first, last):
        body = tuple(c for c in children[3:] if isinstance(c, _STATEMENTS))
        return ast.ForStatement(tuple(children[1]), body, self._span(first, last))

    def while_statement(self, children, first, last):
        body = tuple(c for c in children[3:] if isinstance(c, _STATEMENTS))
        return ast.WhileStatement(children[1], body, self._span(first, last))

    def if_statement(self, children, first, last):
        # IF condition THEN statements elseif* else? END IF comment
        body, branches, else_ = [], [], ()
        for c in children[3:]:
            if type(c) is ElseIf:
                branches.append((c.condition, c.body))
            elif type(c) is Else:
                else_ = c.body
            elif isinstance(c, _STATEMENTS):
                body.append(c)
        return ast.IfStatement(((children[1], tuple(body)),) + tuple(branches), else_, self._span(first, last))

    def elseif_statement(self, children, first, last):
        return ElseIf(children[1], tuple(c for c in children[3:] if isinstance(c, _STATEMENTS)))

    def else_statement(self, children, first, last):
        return Else(tuple(c for c in children[1:] if isinstance(c, _STATEMENTS)))

    def when_statement(self, children, first, last):
        # WHEN condition THEN statements elsewhen* END WHEN comment
        return ast.WhenStatement(_when_branches(children, _STATEMENTS), self._span(first, last))

    def elsewhen_statement(self, children, first, last):
        return ElseWhen(children[1], tuple(c for c in children[3:] if isinstance(c, _STATEMENTS)))

    def call_statement(self, children, first, last):
        return ast.CallStatement(self._call_of(children, first, last), self._span(first, last))

    def if_equation(self, children, first, last):
        # IF condition THEN equations elseif* else? END IF comment
        body, branches, else_ = [], [], ()
        for c in children[3:]:
            if type(c) is ElseIf:
                branches.append((c.condition, c.body))
            elif type(c) is Else:
                else_ = c.body
            elif isinstance(c, _EQUATIONS):
                body.append(c)
        return ast.IfEquation(((children[1], tuple(body)),) + tuple(branches), else_, self._span(first, last))

    def elseif_equation(self, children, first, last):
        return ElseIf(children[1], tuple(c for c in children[3:] if isinstance(c, _EQUATIONS)))

    def else_equation(self, children, first, last):
        return Else(tuple(c for c in children[1:] if isinstance(c, _EQUATIONS)))

    def when_equation(self, children, first, last):
        return ast.WhenEquation(_when_branches(children, _EQUATIONS), self._span(first, last))

    def elsewhen_equation(self, children, first, last):
        return ElseWhen(children[1], tuple(c for c in children[3:] if isinstance(c, _EQUATIONS)))

    def call_equation(self, children, first, last):
        return ast.CallEquation(self._call_of(children, first, last), self._span(first, last))

    def _call_of(self, children, first, last) -> ast.Call:
        """The call ``name(args)`` of a call equation or statement (children: the name, the
        arguments, the comment), with the span of the whole item."""
        ref, args, comment = children
        if comment.annotation is not None:
            self._misplaced_inverse(comment.annotation, "this equation")
        return ast.Call(ref, tuple(args.args), tuple(args.named), self._span(first, last))

    # ------------------------------------------------------------------ expressions
    def binary(self, children, first, last):
        left, op, right = children
        return ast.BinaryOp(self.texts[op], left, right, self._span(first, last))

    def unary(self, children, first, last):
        op, operand = children
        op = self._text(op)
        if op in (".-", ".+"):
            op = op[1:]
        return ast.UnaryOp(op, operand, self._span(first, last))

    def if_expression(self, children, first, last):
        exprs = [c for c in children if type(c) is not int]
        branches = [(exprs[0], exprs[1])] + exprs[2:-1]
        return ast.IfExpr(tuple(branches), exprs[-1], self._span(first, last))

    def elseif_expression(self, children, first, last):
        return (children[1], children[3])

    def number(self, children, first, last):
        tok = children[0]
        text = self.texts[tok]
        if text[0] == ".":
            self._report(f"a number starts with a digit in Modelica: write 0{text}", self._tspan(tok))
        return ast.Number(float(text), text, self._tspan(tok), text.isdigit())      # no '.' nor exponent

    def string(self, children, first, last):
        tok = children[0]
        return ast.String(unescape(self.texts[tok][1:-1]), self._tspan(tok))

    def true(self, children, first, last):
        return ast.Bool(True, self._tspan(children[0]))

    def false(self, children, first, last):
        return ast.Bool(False, self._tspan(children[0]))

    def call(self, children, first, last):
        ref, args = children
        return ast.Call(ref, tuple(args.args), tuple(args.named), self._span(first, last))

    def der_call(self, children, first, last):
        tok, args = children
        return ast.Call(self._builtin(tok, "der"), tuple(args.args), tuple(args.named), self._span(first, last))

    def initial_call(self, children, first, last):
        return ast.Call(self._builtin(children[0], "initial"), (), (), self._span(first, last))

    def _builtin(self, tok: int, name: str) -> ast.ComponentRef:
        """The reference to the built-in function ``name`` written as the keyword ``tok``."""
        return ast.ComponentRef(name, self._tspan(tok))

    def array(self, children, first, last):
        return ast.ArrayLit(tuple(children[0]), self._span(first, last))

    def comprehension(self, children, first, last):
        return ast.Comprehension(children[0], tuple(children[2]), self._span(first, last))

    def matrix(self, children, first, last):
        return ast.MatrixLit(tuple(tuple(row) for row in children), self._span(first, last))

    def end_index(self, children, first, last):
        return ast.End(self._tspan(children[0]))

    def range(self, children, first, last):
        if len(children) == 2:
            return ast.Range(children[0], children[1], None, self._span(first, last))
        return ast.Range(children[0], children[2], children[1], self._span(first, last))

    def parenthesized(self, children, first, last):
        items = children[0]
        if len(items) == 1 and items[0] is not None:
            return items[0]
        return ast.Tuple(tuple(items), self._span(first, last))

    def output_expression_list(self, children, first, last):
        return list(children)

    def empty_output(self, children, first, last):
        return None

    def for_indices(self, children, first, last):
        return ForIndices(children)

    def for_index(self, children, first, last):
        name_tok = children[0]
        return ast.ForIndex(self._text(name_tok), children[2] if len(children) > 2 else None,
                            self._span(first, last))

    def reduction_arguments(self, children, first, last):
        return CallArgs([ast.Comprehension(children[0], tuple(children[2]), self._span(first, last))], [])

    def expression_list(self, children, first, last):
        return list(children)

    def function_call_args(self, children, first, last):
        args = children[0] if children else CallArgs([], [])
        args.end = last
        return args

    def function_arguments(self, children, first, last):
        args = [c for c in children if type(c) is not ast.NamedArg]
        named = [c for c in children if type(c) is ast.NamedArg]
        return CallArgs(args, named)

    def named_argument(self, children, first, last):
        return ast.NamedArg(self._text(children[0]), children[1], self._span(first, last))

    def component_reference(self, children, first, last):
        # children: name tokens, each maybe followed by its subscripts
        parts = []
        for c in children:
            if type(c) is Subscripts:
                parts[-1] = ast.RefPart(parts[-1].name, tuple(c), packed_span(parts[-1]))
            else:
                parts.append(ast.RefPart(self._text(c), (), self._tspan(c)))
        return ast.ComponentRef(tuple(parts), self._span(first, last))

    def plain_reference(self, children, first, last):
        """The reference to a plain name (``component_reference`` of a lone name without
        subscripts, which the parser reduces with its token)."""
        tok = children[0]
        name = self.texts[tok]
        if type(name) is not str:                 # (a token the error recovery inserted)
            name = str(name)
        return ast.ComponentRef(name, self.nowhere | (self.lines[tok] << POSITION_BITS | self.columns[tok]) << KEY_BITS
                                | self.end_lines[tok] << POSITION_BITS | self.last_columns[tok])

    def array_subscripts(self, children, first, last):
        return Subscripts(children)

    def colon(self, children, first, last):
        return ast.ComponentRef((ast.RefPart(":"),), self._span(first, last))

    def name(self, children, first, last):
        texts = self.texts
        if len(children) == 1:
            return str(texts[children[0]])
        return ".".join([str(texts[c]) for c in children])

    def comment(self, children, first, last):
        if len(children) == 1 and not children[0]:
            return _NO_COMMENT
        return Comment(children[0], children[1] if len(children) > 1 else None)

    def description(self, children, first, last):
        if not children:
            return ""
        parts = []
        for tok in children:
            text = self.texts[tok]
            if self.types[tok] == "STRING":
                parts.append(unescape(text[1:-1]))
            elif text != "+":
                self._report("descriptions are joined with '+'", self._tspan(tok))
        return "".join(parts)

    def annotation(self, children, first, last):
        return ast.Annotation(tuple(children[1]), self._span(first, last))


@lru_cache(maxsize=None)
def _type_prefix(types: tuple[str, ...]) -> TypePrefix:
    """The ``TypePrefix`` of the terminals of a declaration's prefix keywords."""
    if not types:
        return NO_PREFIX
    variability = next((_VARIABILITIES[t] for t in types if t in _VARIABILITIES), None)
    causality = next((_CAUSALITIES[t] for t in types if t in _CAUSALITIES), None)
    return TypePrefix("FLOW" in types, "STREAM" in types, variability, causality)


def _with_prefixes(element, prefixes: Prefixes, constraint: Constraint | None, replaceable: PackedSpan | None = None):
    """A declaration or nested class with the prefixes written before it (``replaceable`` the
    span of that keyword, when it is one)."""
    if prefixes is _NO_PREFIXES and replaceable is None:
        return element
    extra = None
    if prefixes.redeclare or prefixes.inner or prefixes.outer or replaceable is not None:
        extra = ast.ElementPrefixes(prefixes.redeclare, replaceable is not None, prefixes.inner, prefixes.outer,
                                    constraint.name if constraint else None,
                                    constraint.modifications if constraint else (),
                                    next((s for s in (replaceable, prefixes.span) if s is not None), ast.NOWHERE))
    return replace(element, final=prefixes.final or element.final, prefixes=extra)


def _sorted_elements(elements: list, annotations: list) -> Composition:
    """The elements of a class body sorted by kind into a ``Composition``; the annotations (those
    of the sections, ``annotations``, then those among the elements) merged into one."""
    extends, imports, components, classes, merged = [], [], [], [], list(annotations)
    for el in elements:
        if type(el) is tuple:
            components.extend(el)
        elif type(el) is ast.Annotation:
            merged.append(el)
        elif type(el) is ast.Extends:
            extends.append(el)
        elif type(el) is ast.Import:
            imports.append(el)
        elif type(el) is Imports:
            imports.extend(el)
        elif type(el) is ast.ClassDef:
            classes.append(el)
    annotation = None
    if merged:
        annotation = ast.Annotation(tuple(m for a in merged for m in a.modifications), packed_span(merged[0]))
    return Composition(tuple(extends), tuple(imports), tuple(components), tuple(classes), annotation=annotation)
