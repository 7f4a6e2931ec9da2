"""Parse .mdl text into the typed AST of ``mdlsim.dsl.ast``.

lark compiles ``grammar.lark`` into an LALR(1) table; a single-regex tokenizer and a small driver
over that table build the AST directly (see "the parser object" below). ``parse(text, file)``
returns a ``StoredDefinition`` or raises ``MdlError`` with every syntax error it could find, each
phrased in a modeller's words with what was expected at that place.
"""
from __future__ import annotations

import functools
import gc
import re
import sys
import threading
from operator import itemgetter
from pathlib import Path


from . import ast
from .ast import Span
from .diagnostics import SOURCES, Diagnostic, DiagnosticSink, MdlError

GRAMMAR_FILE = Path(__file__).with_name("grammar.lark")

_STRING_ESCAPES = {"n": "\n", "t": "\t", "r": "\r", "\\": "\\", '"': '"', "'": "'",
                   "a": "\a", "b": "\b", "f": "\f", "v": "\v", "?": "?"}


def _unescape(body: str) -> str:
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


def _fast_constructor(cls):
    """A function that makes an instance of the frozen dataclass ``cls`` like ``cls(...)`` (same
    parameters and defaults) in about a third of the time: the instance is made as one of a
    mutable class with the same slots, filled by plain attribute stores, then given its class
    (the parser makes one per node and span; the ``mdlsim.dsl.ast`` classes have no ``__post_init__``)."""
    from dataclasses import MISSING, fields

    twin = type(f"_Mutable{cls.__name__}", (), {"__slots__": cls.__slots__})
    params, body, env = [], [], {"_new": object.__new__, "twin": twin, "cls": cls}
    for f in fields(cls):
        if f.default is MISSING:
            params.append(f.name)
        else:
            env[f"_default_{f.name}"] = f.default
            params.append(f"{f.name}=_default_{f.name}")
        body.append(f"    obj.{f.name} = {f.name}\n")
    exec(f"def new({', '.join(params)}):\n"
         f"    obj = _new(twin)\n"
         f"{''.join(body)}"
         f"    obj.__class__ = cls\n"
         f"    return obj\n", env)
    new = env["new"]
    new.__name__ = new.__qualname__ = f"new_{cls.__name__}"
    new.__doc__ = f"``{cls.__name__}(...)``, made fast (``_fast_constructor``)."
    return new


_new_span = _fast_constructor(Span)
_BinaryOp = _fast_constructor(ast.BinaryOp)
_Call = _fast_constructor(ast.Call)
_Component = _fast_constructor(ast.Component)
_ComponentRef = _fast_constructor(ast.ComponentRef)
_Equation = _fast_constructor(ast.Equation)
_Modification = _fast_constructor(ast.Modification)
_Number = _fast_constructor(ast.Number)
_RefPart = _fast_constructor(ast.RefPart)
_String = _fast_constructor(ast.String)


@functools.lru_cache(maxsize=512)
def _section_keyword(name: str) -> str | None:
    """The section keyword a type name is a misspelling of ('equations' -> 'equation'), if any."""
    import difflib

    sections = ("equation", "algorithm", "protected", "public", "initial")
    match = difflib.get_close_matches(name.lower(), sections, n=1, cutoff=0.8)
    return match[0] if match and name != match[0] else None


class _ClassPrefix(tuple):
    """``(partial, kind, expandable)`` of a class being parsed (recognised by the error recovery)."""


class _ToAst:
    """Builds ``mdlsim.dsl.ast`` nodes while the LALR parser reduces (inline transformer)."""

    def __init__(self) -> None:
        self.file = "<input>"
        self.sink: DiagnosticSink | None = None
        self.use(Tokens([], [], [], [], [], [], []))

    def use(self, tokens: "Tokens") -> None:
        """Build from ``tokens`` (children that are tokens are their indices in it)."""
        self.tokens = tokens
        self.types, self.texts = tokens.types, tokens.texts
        self.lines, self.columns = tokens.lines, tokens.columns
        self.end_lines, self.last_columns = tokens.end_lines, tokens.last_columns

    # ---------------------------------------------------------------- helpers
    def _span(self, first: int, last: int) -> Span:
        """The span from token ``first`` to token ``last`` (an empty span when ``last < first``)."""
        if last < first:
            return _new_span(self.file, 0, 0, 0, 0)
        return _new_span(self.file, self.lines[first], self.columns[first], self.end_lines[last],
                         self.last_columns[last])

    def _tspan(self, tok: int) -> Span:
        return _new_span(self.file, self.lines[tok], self.columns[tok], self.end_lines[tok], self.last_columns[tok])

    def _text(self, tok: int) -> str:
        return str(self.texts[tok])

    def _virtual(self, tok: int) -> bool:
        return type(self.texts[tok]) is _VirtualTok

    def _report(self, message: str, span: Span, notes=()) -> None:
        if self.sink is not None:
            self.sink.add(message, span, notes=tuple(notes))

    def _toks(self, children, *types):
        return [c for c in children if type(c) is int and self.types[c] in types]

    # ---------------------------------------------------------------- files and classes
    def start(self, children, first, last):
        within = None
        classes = []
        for c in children:
            if isinstance(c, tuple) and c and c[0] == "within":
                within = c[1]
            elif isinstance(c, ast.ClassDef):
                classes.append(c)
        return ast.StoredDefinition(self.file, within, tuple(classes))

    def within_clause(self, children, first, last):
        names = [c for c in children if isinstance(c, str)]
        return ("within", names[0] if names else "")

    def top_class(self, children, first, last):
        return children[-1]

    def class_definition(self, children, first, last):
        prefixes = children[-2]
        spec = children[-1]
        partial, kind, expandable = prefixes
        if kind == "class":
            kind = "model"
        fields = dict(spec)
        if kind == "operator" or expandable:
            what = "'operator' classes" if kind == "operator" else "expandable connectors"
            self._report(f"{what} are not part of the .mdl language (docs/language.md)", fields["name_span"])
        return ast.ClassDef(kind=kind, partial=partial, expandable=expandable, span=self._span(first, last), **fields)

    def class_prefixes(self, children, first, last):
        partial = bool(self._toks(children, "PARTIAL"))
        return _ClassPrefix((partial, children[-1][0], children[-1][1]))

    def class_kind(self, children, first, last):
        expandable = bool(self._toks(children, "EXPANDABLE"))
        return (self._text(children[-1]).lower(), expandable)

    def long_class_specifier(self, children, first, last):
        name_tok, description, comp, _end, end_tok = children
        name, end = self._text(name_tok), self._text(end_tok)
        if end != name and not self._virtual(end_tok) and not self._virtual(name_tok):
            self._report(f"'end {end}' does not match the class name '{name}' "
                         f"(expected 'end {name};')", self._tspan(end_tok))
        fields = dict(comp)
        fields.update(name=name, description=description, name_span=self._tspan(name_tok))
        return tuple(fields.items())

    def short_class_specifier(self, children, first, last):
        name_tok = children[0]
        base = None
        mods: tuple = ()
        description = ""
        for c in children[1:]:
            if isinstance(c, tuple) and c and c[0] == "type":
                base = c[1]
            elif isinstance(c, tuple) and c and c[0] == "classmod":
                mods = c[1]
            elif isinstance(c, tuple) and c and c[0] == "comment":
                description = c[1]
            elif isinstance(c, tuple) and c and c[0] == "subs":
                self._report("array types are not supported in short class definitions", self._tspan(name_tok))
        return (("name", self._text(name_tok)), ("name_span", self._tspan(name_tok)), ("short_base", base),
                ("short_modifications", mods), ("description", description))

    def base_prefix(self, children, first, last):
        return ("base_prefix", [self._text(c) for c in children])

    def composition(self, children, first, last):
        elements = list(children[0])
        equations, initial_equations, algorithms = [], [], []
        annotations = []
        for section in children[1:]:
            tag = section[0]
            if tag == "elements":
                elements.extend(section[1])
            elif tag == "equations":
                target = initial_equations if section[1] else equations
                for item in section[2]:
                    if isinstance(item, ast.Annotation):
                        annotations.append(item)
                    else:
                        target.append(item)
            elif tag == "algorithm":
                if section[1] and not section[4]:
                    self._report("'initial algorithm' sections are not supported; use 'initial equation'",
                                 section[3])
                for item in section[2]:
                    if isinstance(item, ast.Annotation):
                        annotations.append(item)
                    else:
                        algorithms.append(item)
        extends, imports, components, classes = [], [], [], []
        for el in elements:
            if isinstance(el, ast.Annotation):
                annotations.append(el)
            elif isinstance(el, ast.Extends):
                extends.append(el)
            elif isinstance(el, ast.Import):
                imports.append(el)
            elif isinstance(el, ast.ClassDef):
                classes.append(el)
            elif isinstance(el, list):
                components.extend(el)
        annotation = None
        if annotations:
            mods = tuple(m for a in annotations for m in a.modifications)
            annotation = ast.Annotation(mods, annotations[0].span)
        inverse = self._inverse(annotation) if annotation is not None else None
        return (("extends", tuple(extends)), ("imports", tuple(imports)), ("components", tuple(components)),
                ("classes", tuple(classes)), ("equations", tuple(equations)),
                ("initial_equations", tuple(initial_equations)), ("algorithms", tuple(algorithms)),
                ("annotation", annotation), ("inverse", inverse))

    def _inverse(self, annotation: ast.Annotation) -> ast.InverseSpec | None:
        mod = annotation.get("inverse")
        if mod is None:
            return None
        if mod.value is not None:
            self._report("inverse annotation must be written inverse(inputs={...}, outputs={...}, eta={...})",
                         mod.span)
        fields: dict[str, tuple[str, ...]] = {}
        spans: list[tuple[str, str, Span]] = []
        for sub in mod.nested:
            if sub.name not in ("inputs", "outputs", "eta"):
                from .diagnostics import suggest
                self._report(f"unknown field '{sub.name}' in inverse annotation"
                             f"{suggest(sub.name, ('inputs', 'outputs', 'eta'))}; "
                             "expected inputs, outputs or eta", sub.span)
                continue
            if sub.name in fields:
                self._report(f"'{sub.name}' is given twice in the inverse annotation", sub.span)
                continue
            value = sub.value
            if isinstance(value, ast.ComponentRef):
                value = ast.ArrayLit((value,), value.span)
            if not isinstance(value, ast.ArrayLit) or sub.nested:
                self._report(f"inverse annotation field '{sub.name}' must be a list of variable names, "
                             f"e.g. {sub.name}={{v}}", sub.value.span if sub.value is not None else sub.span)
                continue
            names = []
            for el in value.elements:
                if isinstance(el, ast.ComponentRef) and not el.has_subscripts:
                    names.append(el.dotted)
                    spans.append((sub.name, el.dotted, el.span))
                else:
                    self._report(f"inverse annotation field '{sub.name}' must list variable names, "
                                 "not expressions", getattr(el, "span", sub.span))
            fields[sub.name] = tuple(names)
        return ast.InverseSpec(fields.get("inputs"), fields.get("outputs"), fields.get("eta"), mod.span,
                               tuple(spans))

    def _section_typo(self, type_name: str, span: Span) -> None:
        """'equations' (or 'algoritm', 'protect', ...) read as the type of a declaration."""
        keyword = _section_keyword(type_name)
        if keyword is not None:
            self._report(f"unknown keyword '{type_name}' (did you mean '{keyword}'?)", span)

    def _misplaced_inverse(self, annotation: ast.Annotation | None, where: str) -> None:
        """The inverse annotation belongs to the class; written after an item it would be lost."""
        mod = annotation.get("inverse") if annotation is not None else None
        if mod is not None:
            self._report(f"the inverse annotation belongs to the class, not to {where}: write it as an "
                         "item of its own (is a ';' missing before 'annotation'?)", mod.span)

    def public_section(self, children, first, last):
        return ("elements", children[-1])

    def protected_section(self, children, first, last):
        out = []
        for el in children[-1]:
            if isinstance(el, list):
                out.append([_replace(c, protected=True) for c in el])
            else:
                out.append(el)
        return ("elements", out)

    def equation_section(self, children, first, last):
        initial = bool(self._toks(children, "INITIAL"))
        items = [c for c in children if type(c) is not int]
        return ("equations", initial, items)

    def algorithm_section(self, children, first, last):
        initial = bool(self._toks(children, "INITIAL"))
        items = [c for c in children if type(c) is not int]
        virtual = any(type(c) is int and self._virtual(c) for c in children)
        return ("algorithm", initial, items, self._span(first, last), virtual)

    def element_list(self, children, first, last):
        return list(children)

    def element_item(self, children, first, last):
        return children[0]

    def class_annotation(self, children, first, last):
        return children[0]

    def nested_class(self, children, first, last):
        return children[-1]

    # ---------------------------------------------------------------- imports, extends
    def import_alias(self, children, first, last):
        return ast.Import(path=children[2], alias=self._text(children[1]), span=self._span(first, last))

    def import_all(self, children, first, last):
        if self._text(children[2]) != ".*":
            self._report("expected '.*' or ';' after the imported name", self._tspan(children[2]))
        return ast.Import(path=children[1], wildcard=True, span=self._span(first, last))

    def import_single(self, children, first, last):
        return ast.Import(path=children[1], span=self._span(first, last))

    def extends_clause(self, children, first, last):
        base = children[1][1]
        mods: tuple = ()
        for c in children[2:]:
            if isinstance(c, tuple) and c and c[0] == "classmod":
                mods = c[1]
        return ast.Extends(base, mods, self._span(first, last))

    # ---------------------------------------------------------------- components
    def component_clause(self, children, first, last):
        # children: FINAL?, the type prefix (a dict), ("type", name, span), ("subs", dims)?, declarations
        final = type(children[0]) is int
        k = 1 if final else 0
        prefix = children[k]
        _, type_name, type_span = children[k + 1]
        dims = children[k + 2][1] if len(children) > k + 3 else ()
        if not prefix and "." not in type_name:
            self._section_typo(type_name, type_span)
        if prefix.get("stream"):
            self._report("stream variables are not part of the .mdl language: use 'flow' and potential "
                         "variables", self._span(first, first))
        variability, causality = prefix.get("variability"), prefix.get("causality")
        flow, stream = prefix.get("flow", False), prefix.get("stream", False)
        comps = []
        for name, name_span, span, more_dims, mods, binding, description, annotation in children[-1]:
            if annotation is not None:
                self._misplaced_inverse(annotation, "this declaration")
            comps.append(_Component(name, type_name, variability, causality, flow, stream, dims + more_dims,
                                    mods, binding, description, annotation, False, final, span, type_span,
                                    name_span))
        return comps

    def type_prefix(self, children, first, last):
        out: dict = {}
        types = self.types
        for tok in children:
            t = types[tok]
            if t in ("FLOW", "STREAM"):
                out[t.lower()] = True
            elif t in ("DISCRETE", "PARAMETER", "CONSTANT"):
                out["variability"] = t.lower()
            elif t in ("INPUT", "OUTPUT"):
                out["causality"] = t.lower()
        return out

    def type_specifier(self, children, first, last):
        return ("type", children[0], self._span(first, last))

    def component_list(self, children, first, last):
        return list(children)

    def component_declaration(self, children, first, last):
        # children: the name, ("subs", dims)?, ("mod", modifications, binding)?, ("comment", ...);
        # the fields of the declared component, made into one by ``component_clause``
        name_tok = children[0]
        dims: tuple = ()
        mods: tuple = ()
        binding = None
        for c in children[1:-1]:
            if c[0] == "subs":
                dims = c[1]
            else:
                _, mods, binding = c
        _, description, annotation = children[-1]
        return (self._text(name_tok), self._tspan(name_tok), self._span(first, last), dims, mods, binding, description,
                annotation)

    # ---------------------------------------------------------------- modifications
    def mod_class(self, children, first, last):
        mods = children[0][1]
        value = children[1] if len(children) > 1 else None
        return ("mod", mods, value)

    def mod_value(self, children, first, last):
        return ("mod", (), children[-1])

    def class_modification(self, children, first, last):
        return ("classmod", tuple(children[0]) if children else ())

    def argument_list(self, children, first, last):
        return list(children)

    def element_modification(self, children, first, last):
        # children: EACH?, FINAL?, the name, ("mod", nested, value)?, the description
        each = final = False
        while type(children[0]) is int:         # EACH, FINAL (the name is a str)
            if self.types[children[0]] == "EACH":
                each = True
            else:
                final = True
            children = children[1:]
        nested: tuple = ()
        value = None
        for c in children[1:]:
            if type(c) is tuple and c[0] == "mod":
                _, nested, value = c
        return _Modification(children[0], nested, value, each, final, self._span(first, last))

    # ---------------------------------------------------------------- equations and statements
    def equation_item(self, children, first, last):
        return children[0]

    def statement_item(self, children, first, last):
        return children[0]

    def equation(self, children, first, last):
        lhs, rhs, (_, description, annotation) = children
        if annotation is not None:
            self._misplaced_inverse(annotation, "this equation")
        return _Equation(lhs, rhs, description, self._span(first, last))

    def connect_clause(self, children, first, last):
        return ast.Connect(children[1], children[2], self._span(first, last))

    def assignment(self, children, first, last):
        return ast.Assignment(children[0], children[2], self._span(first, last))

    def if_statement(self, children, first, last):
        # IF cond THEN items* elseif* else? END IF comment
        cond = children[1]
        body, branches, else_ = [], [], ()
        for c in children[3:]:
            if isinstance(c, tuple) and c and c[0] == "elseif":
                branches.append((c[1], c[2]))
            elif isinstance(c, tuple) and c and c[0] == "else":
                else_ = c[1]
            elif isinstance(c, (ast.Assignment, ast.IfStatement)):
                body.append(c)
        return ast.IfStatement(((cond, tuple(body)),) + tuple(branches), tuple(else_), self._span(first, last))

    def elseif_statement(self, children, first, last):
        stmts = tuple(c for c in children[3:] if isinstance(c, (ast.Assignment, ast.IfStatement)))
        return ("elseif", children[1], stmts)

    def else_statement(self, children, first, last):
        return ("else", tuple(c for c in children[1:] if isinstance(c, (ast.Assignment, ast.IfStatement))))

    # ---------------------------------------------------------------- expressions
    def binary(self, children, first, last):
        left, op, right = children
        return _BinaryOp(str(self.texts[op]), left, right, self._span(first, last))

    def unary(self, children, first, last):
        op, operand = children
        op = self._text(op)
        if op in (".-", ".+"):
            op = op[1:]
        return ast.UnaryOp(op, operand, self._span(first, last))

    def if_expression(self, children, first, last):
        exprs = [c for c in children if type(c) is not int]
        cond, then = exprs[0], exprs[1]
        branches = [(cond, then)]
        for c in exprs[2:-1]:
            branches.append(c)
        return ast.IfExpr(tuple(branches), exprs[-1], self._span(first, last))

    def elseif_expression(self, children, first, last):
        return (children[1], children[3])

    def number(self, children, first, last):
        tok = children[0]
        text = str(self.texts[tok])
        if text[0] == ".":
            self._report(f"a number starts with a digit in Modelica: write 0{text}", self._tspan(tok))
        return _Number(float(text), text, self._tspan(tok), text.isdigit())      # no '.' nor exponent

    def string(self, children, first, last):
        tok = children[0]
        return _String(_unescape(self.texts[tok][1:-1]), self._tspan(tok))

    def true(self, children, first, last):
        return ast.Bool(True, self._tspan(children[0]))

    def false(self, children, first, last):
        return ast.Bool(False, self._tspan(children[0]))

    def call(self, children, first, last):
        ref, (args, named) = children
        return _Call(ref, tuple(args), tuple(named), self._span(first, last))

    def der_call(self, children, first, last):
        tok, (args, named) = children
        span = self._tspan(tok)
        ref = _ComponentRef((_RefPart("der", (), span),), span)
        return _Call(ref, tuple(args), tuple(named), self._span(first, last))

    def initial_call(self, children, first, last):
        span = self._tspan(children[0])
        ref = _ComponentRef((_RefPart("initial", (), span),), span)
        return _Call(ref, (), (), self._span(first, last))

    def array(self, children, first, last):
        return ast.ArrayLit(tuple(children[0]), self._span(first, last))

    def expression_list(self, children, first, last):
        return list(children)

    def function_call_args(self, children, first, last):
        return children[0] if children else ([], [])

    def function_arguments(self, children, first, last):
        args = [c for c in children if not isinstance(c, ast.NamedArg)]
        named = [c for c in children if isinstance(c, ast.NamedArg)]
        return (args, named)

    def named_argument(self, children, first, last):
        return ast.NamedArg(self._text(children[0]), children[1], self._span(first, last))

    def component_reference(self, children, first, last):
        # children: name tokens, each maybe followed by its ("subs", ...); the parts are built here
        parts = []
        for c in children:
            if type(c) is tuple:
                parts[-1] = _RefPart(parts[-1].name, c[1], parts[-1].span)
            else:
                parts.append(_RefPart(str(self.texts[c]), (), self._tspan(c)))
        return _ComponentRef(tuple(parts), self._span(first, last))

    def plain_reference(self, children, first, last):
        """The reference to a plain name (``component_reference`` of a lone ``_ref_part``)."""
        tok = children[0]
        span = self._tspan(tok)
        return _ComponentRef((_RefPart(str(self.texts[tok]), (), span),), span)

    def array_subscripts(self, children, first, last):
        return ("subs", tuple(children))

    def colon(self, children, first, last):
        return _ComponentRef((_RefPart(":"),), self._span(first, last))

    def name(self, children, first, last):
        texts = self.texts
        if len(children) == 1:
            return str(texts[children[0]])
        return ".".join([str(texts[c]) for c in children])

    def comment(self, children, first, last):
        description = children[0] if children else ""
        annotation = children[1] if len(children) > 1 else None
        return ("comment", description, annotation)

    def description(self, children, first, last):
        if not children:
            return ""
        parts = []
        for tok in children:
            text = str(self.texts[tok])
            if self.types[tok] == "STRING":
                parts.append(_unescape(text[1:-1]))
            elif text != "+":
                self._report("descriptions are joined with '+'", self._tspan(tok))
        return "".join(parts)

    def annotation(self, children, first, last):
        return ast.Annotation(children[1][1], self._span(first, last))


def _replace(obj, **changes):
    from dataclasses import replace
    return replace(obj, **changes)


# ------------------------------------------------------------------------- the parser object
#
# grammar.lark is compiled by lark into its LALR(1) table; the table is then driven by the small
# loop below instead of lark's own parser front end: a single-regex lexer (keywords are reserved
# words, so no lexer context is needed to tell them from names) whose tokens are parallel lists
# (``Tokens``, made by ``scan`` without a Python step per token) and reductions that build the
# AST directly. A token is its index on the stack, and stack entries carry the index of their
# first token instead of positions; spans are made from the token lists only when a node is
# built. The reductions that take only the entry just pushed (the unit chains of the expression
# precedence levels, a number or a plain name after its token) are done with the shift or the
# goto that pushed it, in one step (``_Tables``); nodes and spans are made by
# ``_fast_constructor``'s functions. On a syntax error the parser repairs the
# input locally (a section keyword before the unfinished item, or one token inserted, deleted or
# replaced) or skips to the next ';' or section, so that several errors in one file are all
# reported, without cascades (``_recover``).

_KEYWORDS = {kw: kw.upper() for kw in (
    "within final encapsulated partial class model record block expandable connector type package "
    "function operator end public protected initial equation algorithm import extends flow stream "
    "discrete parameter constant input output each connect if then elseif else or and not true false "
    "der annotation").split()}
#: Modelica keywords outside the .mdl language: reserved all the same (the files stay Modelica),
#: and reported in words when used
UNSUPPORTED_KEYWORDS = frozenset(
    "break constrainedby elsewhen enumeration external for impure in inner loop outer pure redeclare "
    "replaceable return when while".split())
_KEYWORD_TYPES = frozenset(_KEYWORDS.values())
_KEYWORDS.update((kw, "UNSUPPORTED") for kw in UNSUPPORTED_KEYWORDS)

_PUNCT = {"(": "LPAR", ")": "RPAR", "[": "LSQB", "]": "RSQB", "{": "LBRACE", "}": "RBRACE", ";": "SEMICOLON",
          ",": "COMMA", ".": "DOT", "=": "EQUAL", ":": "COLON", ":=": "ASSIGN",
          "<=": "REL_OP", ">=": "REL_OP", "==": "REL_OP", "<>": "REL_OP", "<": "REL_OP", ">": "REL_OP",
          "+": "ADD_OP", "-": "ADD_OP", ".+": "ADD_OP", ".-": "ADD_OP",
          "*": "MUL_OP", "/": "MUL_OP", ".*": "MUL_OP", "./": "MUL_OP", "^": "POW_OP", ".^": "POW_OP"}

# one match per token, with the blanks, line breaks and comments before it (group 1) and the token
# (group 2: a name or quoted name, a number, an operator or punctuation, a string, a character no
# token starts with, or the end of the text; as in grammar.lark, a quoted name stays on its line
# and a string need not); ``findall`` goes through the whole text in C. No piece can match a
# shorter way that lets the rest match, so the possessive quantifiers of Python 3.11 (``P``; a
# fifth faster: no backtracking points kept) match the same; ``Q`` takes a run of a string's plain
# characters at once where that is possessive (else one character at a time, which cannot
# backtrack exponentially on a string without its closing quote).
_TOKEN_TEMPLATE = r"""
    ((?:[ \t\f\r\n]+P|//[^\n]*P|/\*.*?\*/)*P)
    ( [A-Za-z_][A-Za-z0-9_]*P|'(?:[^'\\\r\n]|\\[^\n])+P'
    | (?:\d+P(?:\.\d*P)?|\.\d+P)(?:[eE][+-]?\d+P)?
    | :=|<=|>=|==|<>|\.[-+*/^]|[-+*/^()\[\]{};,.=:<>]
    | "(?:[^"\\]Q|\\.)*P"
    | [^ \t\f\r\n]
    | \Z )"""
_POSSESSIVE = sys.version_info >= (3, 11)
_TOKEN_RE = re.compile(_TOKEN_TEMPLATE.replace("P", "+" if _POSSESSIVE else "")
                       .replace("Q", "++" if _POSSESSIVE else ""), re.S | re.X)
_BLANKS = re.compile(r"[ \t\f\r]*")
_LINE_BREAK = re.compile("\n")
#: the terminal of a token text: keywords and punctuation by their text, the end by '', a lone
#: quote is a bad character (``_FIRST_CHAR`` would make it a string or a name)
_TOKEN_TYPES = {**_KEYWORDS, **_PUNCT, "": "$END", '"': "BADCHAR", "'": "BADCHAR"}
#: the terminal of any other token, by its first character (else BADCHAR)
_FIRST_CHAR = {**dict.fromkeys("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz_'", "IDENT"),
               **dict.fromkeys("0123456789.", "UNSIGNED_NUMBER"), '"': "STRING"}


class _TokenTypes(dict):
    """Token text -> terminal (``_TOKEN_TYPES``), the others found by ``_FIRST_CHAR`` once per
    text: one per file, as a name or number comes back many times in it. A number may begin with
    any decimal digit, as ``\\d`` in the pattern (and in grammar.lark) matches them all."""

    __slots__ = ()

    def __missing__(self, text: str) -> str:
        first = text[:1]
        type_ = self[text] = _FIRST_CHAR.get(first) or ("UNSIGNED_NUMBER" if first.isdecimal() else "BADCHAR")
        return type_


class Tok(str):
    """A token: its text, terminal ``type`` and position (lines and columns from 1, ``end_column``
    exclusive). The parser keeps its tokens as ``Tokens``; these are made for error recovery, the
    diagnostics and ``tokenize``."""

    __slots__ = ("type", "line", "column", "end_line", "end_column", "start_pos")


class _VirtualTok(Tok):
    """A token the error recovery inserted; it produces no diagnostics of its own."""

    __slots__ = ()


def _token(cls, text: str, type_: str, line: int, column: int, end_line: int, end_column: int,
           start_pos: int) -> Tok:
    tok = str.__new__(cls, text)
    tok.type, tok.line, tok.column, tok.end_line, tok.end_column, tok.start_pos = \
        type_, line, column, end_line, end_column, start_pos
    return tok


class Tokens:
    """The tokens of a text as parallel lists, one entry per token, the last one ``$END``: each
    token's ``types`` (terminal), ``texts`` (a ``_VirtualTok`` for one the error recovery
    inserted), ``lines`` and ``columns`` (of its first character, from 1), ``end_lines`` and
    ``last_columns`` (of its last character) and ``starts`` (offset in the text).

    The parser refers to a token by its index. ``tokens[i]`` is the token as a ``Tok``, made once;
    ``insert`` and item assignment (error recovery's repairs) change every list alike.
    """

    __slots__ = ("types", "texts", "lines", "columns", "end_lines", "last_columns", "starts", "_toks")

    def __init__(self, types, texts, lines, columns, end_lines, last_columns, starts) -> None:
        self.types, self.texts, self.lines, self.columns = types, texts, lines, columns
        self.end_lines, self.last_columns, self.starts = end_lines, last_columns, starts
        self._toks: list = [None] * len(types)

    def __len__(self) -> int:
        return len(self.types)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self.types)))]
        tok = self._toks[i]
        if tok is None:
            text = self.texts[i]
            tok = self._toks[i] = _token(Tok, text, self.types[i], self.lines[i], self.columns[i],
                                         self.end_lines[i], self.last_columns[i] + 1, self.starts[i])
        return tok

    def _set(self, i: int, tok: Tok, insert: bool) -> None:
        values = (tok.type, tok, tok.line, tok.column, tok.end_line, tok.end_column - 1, tok.start_pos, tok)
        for name, value in zip(self.__slots__, values):
            column = getattr(self, name)
            if insert:
                column.insert(i, value)
            else:
                column[i] = value

    def __setitem__(self, i: int, tok: Tok) -> None:
        self._set(i, tok, insert=False)

    def insert(self, i: int, tok: Tok) -> None:
        self._set(i, tok, insert=True)


def scan(text: str) -> Tokens:
    """The tokens of ``text`` (``Tokens``), ending with a ``$END`` token.

    One regex ``findall`` splits the text into tokens and what goes before each; the types come
    from the token texts, the offsets from their lengths and the lines and columns from the line
    breaks' offsets, all in C (``map``, NumPy). Characters that start no token become ``BADCHAR``
    tokens, which the parser reports: one for each run of them on a line (blanks between them
    included), placed at its first character.
    """
    import numpy as np

    pairs = _TOKEN_RE.findall(text)
    if len(pairs) > 1 and not pairs[-2][1]:       # the end, matched after the last blanks and again
        del pairs[-1]
    before = list(map(itemgetter(0), pairs))
    texts = list(map(itemgetter(1), pairs))
    n = len(texts)
    types = list(map(_TokenTypes(_TOKEN_TYPES).__getitem__, texts))
    lengths = np.fromiter(map(len, texts), np.int64, n)
    ends = np.cumsum(np.fromiter(map(len, before), np.int64, n) + lengths)
    starts = ends - lengths
    ends -= 1                                     # the offset of each token's last character
    breaks = np.fromiter((m.start() for m in _LINE_BREAK.finditer(text)), np.int64)
    line_before = np.concatenate(([-1], breaks))  # the offset of the line break before each line
    first_line = np.searchsorted(breaks, starts)  # (lines counted from 0)
    last_line = np.searchsorted(breaks, ends)
    lines = (first_line + 1).tolist()
    end_lines = (last_line + 1).tolist()
    columns = (starts - line_before[first_line]).tolist()
    last_columns = (ends - line_before[last_line]).tolist()
    end_lines[-1], last_columns[-1] = lines[-1], columns[-1] - 1       # ($END is empty)
    tokens = Tokens(types, texts, lines, columns, end_lines, last_columns, starts.tolist())
    if "BADCHAR" in types:
        _join_bad_characters(tokens, before)
    return tokens


def _join_bad_characters(tokens: Tokens, before: list[str]) -> None:
    """Make each run of BADCHAR tokens with only blanks between them one token (``scan``)."""
    keep = []
    previous = -1                                 # the BADCHAR token a run begins with, if any
    for k, type_ in enumerate(tokens.types):
        if type_ != "BADCHAR":
            previous = -1
        elif previous >= 0 and _BLANKS.fullmatch(before[k]):
            tokens.texts[previous] += before[k] + tokens.texts[k]
            tokens.end_lines[previous] = tokens.end_lines[k]
            continue
        else:
            previous = k
        keep.append(k)
    if len(keep) < len(tokens.types):
        for name in Tokens.__slots__[:-1]:
            column = getattr(tokens, name)
            column[:] = [column[k] for k in keep]
        tokens._toks = [None] * len(keep)


def tokenize(text: str) -> list[Tok]:
    """The tokens of ``text`` as ``Tok`` objects, ending with a ``$END`` token (``scan``)."""
    tokens = scan(text)
    return [tokens[k] for k in range(len(tokens))]


class _ParseFailure(Exception):
    """A syntax error: ``token`` came where the parser expected one of ``expected``."""

    def __init__(self, token: Tok, expected: set[str], tokens: "Tokens", i: int, item_start: int,
                 open_class: str | None):
        super().__init__(f"unexpected {token.type}")
        self.token, self.expected, self.open_class = token, expected, open_class
        self.before = tokens[max(0, i - 4):i]    # the tokens just before it, nearest last
        self.after = tokens[i + 1:i + 2]         # the token after it (none at the end)
        self.item = tokens[item_start:i]         # the unfinished item (declaration, equation, ...) it ends
        self.unclosed = _unclosed(self.item)     # the innermost '(', '[' or '{' left open in it
        self.previous = self.before[-1] if self.before else None
        self.repair = ""                     # how the parser went on: 'insert SEMICOLON', 'skip', ...
        self.resume = 0                      # index of the token it went on with


class _Splice(list):
    """The value of a helper rule (``_x``, ``__x_star_N``) whose children are spliced into the parent."""


#: nonterminals that begin a new item (declaration, equation, statement, class): error recovery
#: resumes in a state that expects one of them
_ITEM_RULES = ("element_item", "equation_item", "statement_item", "top_class")
#: terminals error recovery tries to insert, most plausible first
_INSERT_ORDER = ("SEMICOLON", "RPAR", "RSQB", "RBRACE", "COMMA", "IDENT", "UNSIGNED_NUMBER", "MUL_OP",
                 "ADD_OP", "EQUAL", "THEN", "IF", "END", "ELSE")
_VIRTUAL_TEXT = {"IDENT": "_", "UNSIGNED_NUMBER": "0", "STRING": '""', "REL_OP": "<", "ADD_OP": "+",
                 "MUL_OP": "*", "POW_OP": "^", **{v: k for k, v in _PUNCT.items() if v not in
                                                  ("REL_OP", "ADD_OP", "MUL_OP", "POW_OP")}}
_CLOSERS = ("SEMICOLON", "RPAR", "RSQB", "RBRACE")
#: how many tokens after a repair must parse for the repair to be taken (fewer up to a ";")
_CHECK_TOKENS = 12
_MAX_ERRORS = 20


class _Tables:
    """Lark's LALR table for grammar.lark, recoded with plain strings and per-rule reduction plans.

    ``actions[state][terminal]`` is ``(True, next_state)`` for a shift and ``(False, plan)`` for a
    reduction, ``gotos[state][rule name]`` the state after a reduction to that rule. A plan is
    ``(size, rule name, callback name, kept indices or None for all, mode, pass-through)``; mode 0
    is a unit rule that passes its only child through (the expression precedence chain), 1 a helper
    rule whose children are spliced into its parent, 2 a rule with a callback. These are the tables
    error recovery simulates the parser on (``consumed``).

    The driver (``_lr_parse``) runs on a recoding of them that takes several steps at once (lists
    indexed by the state):

    * ``run[state][terminal]`` is ``(True, next_state, follow)`` for a shift and ``(False, step)``
      for a reduction, a step being ``(size, rule name, function, kept indices or None, kind)``:
      kind 0 passes its only child through, 1 splices (a helper rule), 2 calls the ``_ToAst``
      function, 3 calls it unless there is exactly one child, which passes through (``?rule``).
    * ``after[state][symbol]`` is ``(next_state, follow)``: the goto on ``symbol`` (a rule, or a
      terminal in ``follow`` of a shift). ``follow`` is None or maps a look-ahead to ``(state,
      steps)``: the reductions that come next with that look-ahead and take only the entry just
      pushed (the unit chains of the expression precedence levels, ``number`` after its token, a
      plain name's part and reference, ``comment`` after an empty ``description``, ...) are done
      at once: the entry's value goes through the ``steps``, functions ``(transformer, [value],
      first token, last token) -> value`` for the reductions that are not pass-throughs, and the
      top state becomes ``state``. Their gotos are from the same state below, so they depend on
      it, the symbol and the look-ahead only.
    """

    def __init__(self) -> None:
        data = _cached_tables()
        self.actions: dict[int, dict] = data["actions"]
        self.gotos: dict[int, dict] = data["gotos"]
        self.start_states: dict[str, int] = data["start_states"]
        self.end_states: dict[str, int] = data["end_states"]
        #: states where a new item may begin (error recovery resumes there)
        self.item_states = frozenset(s for s, g in self.gotos.items() if any(r in g for r in _ITEM_RULES))
        steps = {}
        for acts in self.actions.values():
            for shift, arg in acts.values():
                if not shift and arg not in steps:
                    size, origin, name, keep, mode, inline1 = arg
                    kind = 0 if mode == 0 else 1 if mode == 1 else 3 if inline1 else 2
                    steps[arg] = (size, origin, getattr(_ToAst, name, None) if kind >= 2 else None, keep, kind)
        #: state -> the look-aheads on which it reduces one entry (where a follow chain begins)
        self._size1 = {state: [t for t, (shift, arg) in acts.items() if not shift and arg[0] == 1]
                       for state, acts in self.actions.items()}
        self._chains: dict[tuple, tuple] = {}       # the step functions of each chain, made once
        # (lists indexed by the state: faster to index than a dict)
        n_states = max(self.actions) + 1
        self.after: list[dict[str, tuple]] = [{} for _ in range(n_states)]
        for below, gotos in self.gotos.items():
            self.after[below] = {sym: self._follow(below, goto, steps) for sym, goto in gotos.items()}
        self.run: list[dict[str, tuple]] = [{} for _ in range(n_states)]
        for state, acts in self.actions.items():
            self.run[state] = {t: (True,) + self._follow(state, arg, steps, shifted=True) if shift
                               else (False, steps[arg]) for t, (shift, arg) in acts.items()}

    def _follow(self, below: int, top: int, steps: dict, shifted: bool = False) -> tuple:
        """``(top, follow)`` of ``after``: the size-1 reductions of the entry pushed on ``below``
        (in state ``top``) for each look-ahead (not at the end of the input after a shift)."""
        follow = {}
        for t in self._size1[top]:
            if shifted and t == "$END":
                continue
            state, chain = top, []
            while True:
                act = self.actions[state].get(t)
                if act is None or act[0] or act[1][0] != 1:
                    break
                step = steps[act[1]]
                if step[4] != 0 and not (step[4] == 3 and step[3] is None):   # not a pass-through
                    chain.append(step)
                state = self.gotos[below][step[1]]
            chain = tuple(chain)
            functions = self._chains.get(chain)
            if functions is None:
                functions = self._chains[chain] = _step_functions(chain)
            follow[t] = (state, functions)
        return top, follow or None

    def consumed(self, states: list[int], types, end_state: int) -> int:
        """How many of the terminals ``types`` the parser in ``states`` can take (simulated);
        ``len(types)`` also when the input is accepted on the way."""
        stack = list(states)
        actions, gotos = self.actions, self.gotos
        for n, t in enumerate(types):
            while True:
                act = actions[stack[-1]].get(t)
                if act is None:
                    return n
                if act[0]:
                    stack.append(act[1])
                    break
                size, origin = act[1][0], act[1][1]
                if size:
                    del stack[-size:]
                goto = gotos[stack[-1]][origin]
                stack.append(goto)
                if goto == end_state and t == "$END":
                    return len(types)
        return len(types)

    def accepts(self, states: list[int], types, end_state: int) -> bool:
        """Whether the parser in ``states`` can take all the terminals ``types`` (simulated)."""
        return self.consumed(states, types, end_state) == len(types)


_TABLE_FORMAT = 1


def _build_tables(grammar: str) -> dict:
    """The tables of ``_Tables`` from lark's LALR(1) analysis of the grammar (about 0.1 s)."""
    from lark import Lark
    from lark.parsers.lalr_analysis import Shift

    lark = Lark(grammar, parser="lalr", lexer="contextual", maybe_placeholders=False,
                start=["start", "expression"])
    table = lark.parser.parser.parser.parse_table
    plans = {}
    for rule in lark.rules:
        keep = tuple(k for k, sym in enumerate(rule.expansion) if not getattr(sym, "filter_out", False))
        origin = str(rule.origin.name)
        inline1 = bool(rule.options.expand1) and not rule.alias
        if origin.startswith("_"):
            mode = 1
        elif inline1 and len(rule.expansion) == 1 and keep == (0,):
            mode = 0
        else:
            mode = 2
        spliced = any(str(sym.name).startswith("_") and not sym.is_term for sym in rule.expansion)
        plain = keep == tuple(range(len(rule.expansion))) and not spliced
        plans[rule] = (len(rule.expansion), origin, str(rule.alias or origin), None if plain else keep,
                       mode, inline1)
    actions: dict[int, dict] = {}
    gotos: dict[int, dict] = {}
    for state, acts in table.states.items():
        a, g = {}, {}
        for sym, (kind, arg) in acts.items():
            sym = str(sym)
            if kind is not Shift:
                a[sym] = (False, plans[arg])
            elif sym.isupper() or sym == "$END":            # a terminal: shift
                a[sym] = (True, arg)
            else:                                           # a rule: goto
                g[sym] = arg
        actions[state], gotos[state] = a, g
    return {"actions": actions, "gotos": gotos,
            "start_states": {str(k): v for k, v in table.start_states.items()},
            "end_states": {str(k): v for k, v in table.end_states.items()}}


def _cached_tables() -> dict:
    """``_build_tables``, kept in ``dsl/__pycache__`` (marshal, keyed by the grammar text and the
    table format) so that a new process does not redo the LALR analysis; without a writable cache
    the tables are simply built."""
    import hashlib
    import marshal
    import os

    grammar = GRAMMAR_FILE.read_bytes()
    key = hashlib.sha256(grammar + bytes([_TABLE_FORMAT])).hexdigest()[:16]
    cache = GRAMMAR_FILE.parent / "__pycache__" / f"grammar.{key}.lalr"
    try:
        data = marshal.loads(cache.read_bytes())
        if isinstance(data, dict) and data.keys() == {"actions", "gotos", "start_states", "end_states"}:
            return data
    except (OSError, ValueError, EOFError, TypeError):
        pass
    data = _build_tables(grammar.decode("utf-8"))
    try:
        cache.parent.mkdir(exist_ok=True)
        tmp = cache.with_name(f"{cache.name}.{os.getpid()}.tmp")
        tmp.write_bytes(marshal.dumps(data))
        os.replace(tmp, cache)
        for stale in cache.parent.glob("grammar.*.lalr"):   # tables of earlier grammars
            if stale != cache:
                stale.unlink()
    except OSError:
        pass
    return data


@functools.lru_cache(maxsize=1)
def _tables() -> _Tables:
    return _Tables()


def _lr_parse(tokens: Tokens, start: str, transformer: "_ToAst", errors: list) -> object:
    """Drive the LALR table over ``tokens``, building the AST with ``transformer``; syntax errors go
    to ``errors`` and parsing goes on after each (see ``_recover``). A token's value on the stack
    is its index.

    The stack is three lists made long enough at the start, entry ``k`` (0 the start state) at
    index ``k`` of each, ``top`` the index of the top entry: a reduction then only moves ``top``
    (a list's slices would have to be deleted). ``firsts[k]`` is the index of the first token of
    entry ``k``; an entry ends where the next one begins (the top one just before the look-ahead),
    so an empty entry begins at the token after it.
    """
    tables = _tables()
    run, after = tables.run, tables.after
    end_state = tables.end_states[start]
    types = tokens.types                # (error recovery changes the lists in place)
    # a shift pushes one entry per token, so only empty entries can need more room (``_room``)
    states: list[int] = [0] * (len(types) + _STACK_SLACK)
    values: list = [None] * len(states)
    firsts: list[int] = [0] * len(states)
    state = states[0] = tables.start_states[start]
    top = 0
    transformer.use(tokens)
    splice = _Splice
    i = 0
    ttype = types[0]
    while True:
        try:
            action = run[state][ttype]
        except KeyError:                    # a syntax error: recovered on the stack as lists
            stack = (states[:top + 1], values[1:top + 1], firsts[1:top + 1])
            if not _recover(tables, tokens, i, *stack, errors, end_state):
                return None
            top = len(stack[0]) - 1
            states[:top + 1], values[1:top + 1], firsts[1:top + 1] = stack
            i = errors[-1].resume
            _room(states, values, firsts, top + 2 + len(types) - i)
            ttype = types[i]
            state = states[top]
            continue
        if action[0]:
            # a shift, and the reductions of the token alone that its look-ahead calls for
            _, state, follow = action
            value = i
            i += 1
            ttype = types[i]
            if follow is not None:
                chain = follow.get(ttype)
                if chain is not None:
                    state, steps = chain
                    for step in steps:
                        value = step(transformer, [value], i - 1, i - 1)
            top += 1
            states[top] = state
            values[top] = value
            firsts[top] = i - 1
            continue
        size, origin, fn, keep, kind = action[1]
        if size:
            bottom = top - size + 1
            if keep is None:
                children = values[bottom:top + 1]
            else:
                children = []
                for k in keep:
                    v = values[bottom + k]
                    if type(v) is splice:
                        if children:
                            children.extend(v)
                        else:
                            children = v
                    else:
                        children.append(v)
            first = firsts[bottom]
            top = bottom - 1
        else:
            children = []
            first = i
            need = top + 2 + len(types) - i
            if len(states) < need:
                _room(states, values, firsts, need)
        if kind == 2:
            value = fn(transformer, children, first, i - 1)
        elif kind == 1:
            value = children if type(children) is splice else splice(children)
        elif kind == 0 or len(children) == 1:
            value = children[0]
        else:
            value = fn(transformer, children, first, i - 1)
        state, follow = after[states[top]][origin]
        if follow is not None:
            chain = follow.get(ttype)
            if chain is not None:
                state, steps = chain
                for step in steps:
                    value = step(transformer, [value], first, i - 1)
        top += 1
        states[top] = state
        values[top] = value
        firsts[top] = first
        if state == end_state and ttype == "$END":
            return value


_STACK_SLACK = 64


def _room(states: list, values: list, firsts: list, size: int) -> None:
    """Make the stack lists of ``_lr_parse`` at least ``size`` long."""
    more = size - len(states)
    if more > 0:
        states.extend([0] * more)
        values.extend([None] * more)
        firsts.extend([0] * more)


def _step_functions(chain: tuple) -> tuple:
    """The steps (of ``_Tables.run``) of size 1 in ``chain`` as functions ``(transformer, [value],
    first token, last token) -> value``, most of them ``_ToAst``'s callbacks themselves; a name's
    part and its reference go in one."""
    out = []
    for k, (_, origin, fn, keep, kind) in enumerate(chain):
        if origin == "component_reference" and k and chain[k - 1][1] == "_ref_part":
            out[-1] = _ToAst.plain_reference
        elif kind == 1 and keep is None:
            out.append(_splice_step)
        elif keep is None:
            out.append(fn)
        else:
            out.append(functools.partial(_step, fn, keep, kind))
    return tuple(out)


def _splice_step(transformer: "_ToAst", children: list, first: int, last: int) -> _Splice:
    """The value of a helper rule of one child (that keeps it)."""
    return _Splice(children)


def _step(fn, keep: tuple, kind: int, transformer: "_ToAst", children: list, first: int, last: int):
    """``children``, one value, reduced by a step of size 1 that keeps ``keep`` of it (the general
    case)."""
    if not keep:
        children = []
    elif type(children[0]) is _Splice:
        children = children[0]
    if kind == 1:
        return children if type(children) is _Splice else _Splice(children)
    if kind == 3 and len(children) == 1:
        return children[0]
    return fn(transformer, children, first, last)


def _recover(tables: _Tables, tokens: Tokens, i: int, states: list, values: list, firsts: list,
             errors: list, end_state: int) -> bool:
    """Record the syntax error at ``tokens[i]`` and repair the input so that parsing can go on.

    Tried in order, each accepted only if the following tokens then parse: put the unfinished item
    in the section it belongs to (a missing 'equation'); insert one token (a missing ';' or ')'),
    delete the offending one (a stray ')'), replace it (':=' for '='); else skip to the next ';'
    (or section keyword, or 'end Name;') and drop the unfinished item. Sets ``errors[-1].resume``
    to the index of the token to go on with; False means give up.
    """
    tok = tokens[i]
    accepts = tables.accepts
    # the state's terminals, less those only LALR's merged look-aheads admit here
    expected = {k for k in tables.actions[states[-1]] if (k.isupper() or k == "$END")
                and accepts(states, [k], end_state)}
    item_states = tables.item_states
    depths = [d for d in range(len(states) - 1, -1, -1) if states[d] in item_states]
    item_depth = depths[0] if depths else 0
    item_start = firsts[item_depth] if item_depth < len(firsts) else i
    open_class = _open_class(values, tokens)
    repeated = bool(errors) and errors[-1].token is tok     # a repair did not get past it: skip
    if repeated:
        failure = errors[-1]
    else:
        failure = _ParseFailure(tok, expected, tokens, i, item_start, open_class[0] if open_class else None)
        errors.append(failure)
    if len(errors) >= _MAX_ERRORS:
        return False
    after = _window(tokens, i)
    # an item of another section: an equation among the declarations ('equation' missing), ...
    if depths and item_start < i and tok.type != "UNSUPPORTED" and not repeated:
        item = tokens.types[item_start:i] + after     # through the token in error
        in_function = open_class is not None and open_class[1] == "function"
        for keyword in ("ALGORITHM" if in_function else "EQUATION", "PUBLIC"):
            if tables.accepts(states[:item_depth + 1], [keyword] + item, end_state):
                del states[item_depth + 1:], values[item_depth:], firsts[item_depth:]
                tokens.insert(item_start, _virtual(keyword, tokens[item_start]))
                failure.repair, failure.resume = "section " + keyword, item_start
                failure.item_token = tokens[item_start + 1]
                return True
    rest = _window(tokens, i + 1)
    candidates = [t for t in _INSERT_ORDER if t in expected] + sorted(expected.difference(_INSERT_ORDER))
    candidates = [t for t in candidates if t not in ("$END", "BADCHAR")]
    if tok.type == "UNSUPPORTED" or repeated:              # skip the whole construct
        candidates = []
    # local repairs, each scored by how many of the following tokens then parse: the first that
    # lets all of them parse (a missing closer, a stray token, another missing token, a wrong one),
    # else the best insertion of a closer that lets at least three parse
    consumed = tables.consumed
    inserts = [(consumed(states, [t] + after, end_state) - 1, len(after), "insert", t) for t in candidates]
    closers = [r for r in inserts if r[3] in _CLOSERS]
    repairs = closers[:]
    keyword = tok.type in _KEYWORD_TYPES
    if tok.type not in ("$END", "SEMICOLON") and candidates and rest and not (keyword and len(rest) < 2):
        repairs.append((consumed(states, rest, end_state), len(rest), "delete", None))
    repairs += [r for r in inserts if r[3] not in _CLOSERS]
    if tok.type not in ("$END", "SEMICOLON") and candidates and rest:
        repairs += [(consumed(states, [t] + rest, end_state) - 1, len(rest), "replace", t) for t in candidates]
    full = [r for r in repairs if r[0] >= r[1]]
    partial = [r for r in closers if r[0] >= 3]
    best = full[0] if full else max(partial, key=lambda r: r[0], default=None)
    if best is not None:
        _, _, how, t = best
        if how == "insert":
            tokens.insert(i, _virtual(t, tok))
            failure.resume = i
        elif how == "replace":
            tokens[i] = _virtual(t, tok)
            failure.resume = i
        else:
            failure.resume = i + 1
        failure.repair = f"{how} {t}" if t else how
        return True
    # else panic mode: resume after the next ';' or at the next section keyword, in a state where
    # an item may begin, dropping the unfinished item
    for p in _resume_points(tokens, i):
        types = _window(tokens, p)
        for d in depths:
            if accepts(states[:d + 1], types, end_state):
                del states[d + 1:], values[d:], firsts[d:]
                failure.resume = p
                if not repeated:
                    failure.repair = "skip"
                return True
    return False


def _window(tokens: Tokens, i: int) -> list[str]:
    """The types of the tokens a repair at ``tokens[i]`` must let parse: a few, up to the next ';'."""
    out = []
    for t in tokens.types[i:i + _CHECK_TOKENS]:
        out.append(t)
        if t == "SEMICOLON":
            break
    return out


_SECTION_TYPES = frozenset(("EQUATION", "ALGORITHM", "PUBLIC", "PROTECTED", "INITIAL", "END"))


def _resume_points(tokens: Tokens, i: int, limit: int = 400):
    """Token indices where parsing may resume after an error at ``tokens[i]``."""
    n = len(tokens)
    types = tokens.types
    for p in range(i + 1, min(n, i + limit)):
        t = types[p]
        if types[p - 1] == "SEMICOLON" or t in _SECTION_TYPES or t == "$END":
            yield p
    if i + limit < n:
        yield n - 1


_OPENERS = {"LPAR": "RPAR", "LSQB": "RSQB", "LBRACE": "RBRACE"}
_CLOSING = {v: k for k, v in _OPENERS.items()}


def _unclosed(tokens: list[Tok]) -> Tok | None:
    """The innermost opening bracket among ``tokens`` that is not closed in them."""
    depth = 0
    for tok in reversed(tokens):
        if tok.type in _CLOSING:
            depth += 1
        elif tok.type in _OPENERS:
            if depth == 0:
                return tok
            depth -= 1
    return None


def _virtual(ttype: str, at: Tok) -> Tok:
    text = _VIRTUAL_TEXT.get(ttype, ttype.lower())
    return _token(_VirtualTok, text, ttype, at.line, at.column, at.line, at.column + 1, at.start_pos)


def _open_class(values: list, tokens: Tokens) -> tuple[str, str] | None:
    """(name, kind) of the innermost class whose body the parser is in (for 'missing end A;')."""
    for k in range(len(values) - 2, -1, -1):
        name = values[k + 1]
        if type(values[k]) is _ClassPrefix and type(name) is int and tokens.types[name] == "IDENT":
            return str(tokens.texts[name]), values[k][1]
    return None


_LOCK = threading.Lock()
_TRANSFORMER = _ToAst()
_NO_TOKENS = _TRANSFORMER.tokens


def _skip_young_collection() -> None:
    """Move the objects the collector tracks into its oldest generation without going through
    them: the AST's (hundreds of thousands of nodes and spans) would otherwise all be visited by
    the young collection that the next allocation after ``gc.enable()`` sets off (0.13 s for a
    10,000-line file), which finds nothing to free in them. ``gc.freeze()`` then ``gc.unfreeze()``
    does it (two list splices); the full collections still go through them. Not done when the
    program has frozen objects of its own, which unfreezing would put back."""
    if gc.get_freeze_count() == 0:
        gc.freeze()
        gc.unfreeze()


def parse(text: str, file: str = "<input>", start: str = "start"):
    """Parse the text of one .mdl file; raise ``MdlError`` listing every syntax error found."""
    from .syntax_errors import describe_failure, precheck

    if text.startswith("\ufeff"):        # a byte order mark, as some editors write
        text = text[1:]
    SOURCES.add(file, text)
    sink = DiagnosticSink()
    failures: list[_ParseFailure] = []
    gc_was_enabled = gc.isenabled()
    gc.disable()          # tokens and nodes are many small objects and no cycles: skip GC passes
    try:
        tokens = scan(text)
        # an unterminated comment leaves its '/*', an unterminated string or quoted name a lone
        # quote, which is a bad character: else there is nothing for ``precheck`` to find
        if "BADCHAR" in tokens.types or "/*" in text:
            sink.items.extend(precheck(text, file))
        if sink.items:
            raise MdlError(sink.items)
        with _LOCK:
            _TRANSFORMER.file = file
            _TRANSFORMER.sink = sink
            try:
                tree = _lr_parse(tokens, start, _TRANSFORMER, failures)
            finally:
                _TRANSFORMER.sink = None
                _TRANSFORMER.use(_NO_TOKENS)
        del tokens
    finally:
        if gc_was_enabled:
            _skip_young_collection()
            gc.enable()
    syntax = [describe_failure(f, file) for f in failures]
    if len(failures) >= _MAX_ERRORS:
        last = syntax[-1]
        syntax[-1] = _replace(last, notes=last.notes + (f"(stopped after {_MAX_ERRORS} errors; the rest of "
                                                        "the file was not checked)",))
    if syntax:
        # problems found while building the AST (e.g. an 'end' name mismatch) come in source order;
        # those in a node that holds a syntax error were found in repaired input and are dropped
        at = [(f.token.line, f.token.column) for f in failures]
        kept = [d for d in sink.items if d.span is None or not any(
            (d.span.line, d.span.column) <= p <= (d.span.end_line, d.span.end_column) for p in at)]
        sink.items = sorted(syntax + kept, key=lambda d: (d.span.line, d.span.column) if d.span else (0, 0))
    sink.raise_if_any()
    return tree


def parse_file(path: str | Path) -> ast.StoredDefinition:
    """Parse one .mdl file (UTF-8)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        data = exc.object
        line_start = data.rfind(b"\n", 0, exc.start) + 1
        line = data.count(b"\n", 0, exc.start) + 1
        column = len(data[line_start:exc.start].decode("utf-8", errors="replace")) + 1
        raise MdlError(Diagnostic(f"the file is not valid UTF-8 text ({exc.reason}); save it as UTF-8",
                                  Span(str(path), line, column, line, column))) from None
    except OSError as exc:
        raise MdlError(Diagnostic(f"cannot read the file: {exc.strerror}", file=str(path))) from None
    return parse(text, str(path))


def parse_expression(text: str, file: str = "<expression>") -> ast.Expr:
    """Parse a lone expression (used by tests and the command line's ``--set``)."""
    return parse(text, file, start="expression")
