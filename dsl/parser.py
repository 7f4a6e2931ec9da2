"""Parse .mdl text into the typed AST of ``dsl.ast`` (lark, LALR(1), contextual lexer).

``parse(text, file)`` returns a ``StoredDefinition`` or raises ``MdlError`` with every syntax
error it could find, each phrased in a modeller's words with what was expected at that place.
"""
from __future__ import annotations

import gc
import threading
from functools import lru_cache
from pathlib import Path


from . import ast
from .ast import Span
from .diagnostics import SOURCES, Diagnostic, DiagnosticSink, MdlError

GRAMMAR_FILE = Path(__file__).with_name("grammar.lark")

_STRING_ESCAPES = {"n": "\n", "t": "\t", "r": "\r", "\\": "\\", '"': '"', "'": "'",
                   "a": "\a", "b": "\b", "f": "\f", "v": "\v", "?": "?"}


def _unescape(body: str) -> str:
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


class _Syntax(Exception):
    """A syntax problem found while building the AST (e.g. an ``end`` name mismatch)."""

    def __init__(self, diagnostic: Diagnostic):
        super().__init__(diagnostic.message)
        self.diagnostic = diagnostic


class _ToAst:
    """Builds ``dsl.ast`` nodes while the LALR parser reduces (inline transformer)."""

    def __init__(self) -> None:
        self.file = "<input>"
        self.sink: DiagnosticSink | None = None

    # ---------------------------------------------------------------- helpers
    def _span(self, meta) -> Span:
        if getattr(meta, "empty", True):
            return Span(self.file, 0, 0, 0, 0)
        return Span(self.file, meta.line, meta.column, meta.end_line, max(meta.column, meta.end_column - 1)
                    if meta.end_line == meta.line else meta.end_column - 1)

    def _tspan(self, tok: "Tok") -> Span:
        return Span(self.file, tok.line, tok.column, tok.end_line, tok.end_column - 1)

    def _report(self, message: str, span: Span, notes=()) -> None:
        if self.sink is not None:
            self.sink.add(message, span, notes=tuple(notes))

    @staticmethod
    def _toks(children, *types):
        return [c for c in children if isinstance(c, Tok) and c.type in types]

    # ---------------------------------------------------------------- files and classes
    def start(self, meta, children):
        within = None
        classes = []
        for c in children:
            if isinstance(c, tuple) and c and c[0] == "within":
                within = c[1]
            elif isinstance(c, ast.ClassDef):
                classes.append(c)
        return ast.StoredDefinition(self.file, within, tuple(classes))

    def within_clause(self, meta, children):
        names = [c for c in children if isinstance(c, str) and not isinstance(c, Tok)]
        return ("within", names[0] if names else "")

    def top_class(self, meta, children):
        return children[-1]

    def class_definition(self, meta, children):
        prefixes = children[-2]
        spec = children[-1]
        partial, kind, expandable = prefixes
        if kind == "class":
            kind = "model"
        fields = dict(spec)
        if kind == "type" and fields.get("short_base") is None:
            kind = "type"
        return ast.ClassDef(kind=kind, partial=partial, expandable=expandable, span=self._span(meta), **fields)

    def class_prefixes(self, meta, children):
        partial = bool(self._toks(children, "PARTIAL"))
        return (partial, children[-1][0], children[-1][1])

    def class_kind(self, meta, children):
        expandable = bool(self._toks(children, "EXPANDABLE"))
        kind = children[-1].lower()
        return (str(kind), expandable)

    def long_class_specifier(self, meta, children):
        name_tok, description, comp, _end, end_tok = children
        if str(end_tok) != str(name_tok):
            self._report(f"'end {end_tok}' does not match the class name '{name_tok}' "
                         f"(expected 'end {name_tok};')", self._tspan(end_tok))
        fields = dict(comp)
        fields.update(name=str(name_tok), description=description, name_span=self._tspan(name_tok))
        return tuple(fields.items())

    def short_class_specifier(self, meta, children):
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
        return (("name", str(name_tok)), ("name_span", self._tspan(name_tok)), ("short_base", base),
                ("short_modifications", mods), ("description", description))

    def base_prefix(self, meta, children):
        return ("base_prefix", [str(c) for c in children])

    def composition(self, meta, children):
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
                if section[1]:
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

    def public_section(self, meta, children):
        return ("elements", children[-1])

    def protected_section(self, meta, children):
        out = []
        for el in children[-1]:
            if isinstance(el, list):
                out.append([_replace(c, protected=True) for c in el])
            else:
                out.append(el)
        return ("elements", out)

    def equation_section(self, meta, children):
        initial = bool(self._toks(children, "INITIAL"))
        items = [c for c in children if not isinstance(c, Tok)]
        return ("equations", initial, items)

    def algorithm_section(self, meta, children):
        initial = bool(self._toks(children, "INITIAL"))
        items = [c for c in children if not isinstance(c, Tok)]
        return ("algorithm", initial, items, self._span(meta))

    def element_list(self, meta, children):
        return list(children)

    def element_item(self, meta, children):
        return children[0]

    def class_annotation(self, meta, children):
        return children[0]

    def nested_class(self, meta, children):
        return children[-1]

    # ---------------------------------------------------------------- imports, extends
    def import_alias(self, meta, children):
        return ast.Import(path=children[2], alias=str(children[1]), span=self._span(meta))

    def import_all(self, meta, children):
        if str(children[2]) != ".*":
            self._report("expected '.*' or ';' after the imported name", self._tspan(children[2]))
        return ast.Import(path=children[1], wildcard=True, span=self._span(meta))

    def import_single(self, meta, children):
        return ast.Import(path=children[1], span=self._span(meta))

    def extends_clause(self, meta, children):
        base = children[1][1]
        mods: tuple = ()
        for c in children[2:]:
            if isinstance(c, tuple) and c and c[0] == "classmod":
                mods = c[1]
        return ast.Extends(base, mods, self._span(meta))

    # ---------------------------------------------------------------- components
    def component_clause(self, meta, children):
        final = bool(self._toks(children, "FINAL"))
        prefix = next(c for c in children if isinstance(c, dict))
        type_name, type_span = next(c[1:] for c in children if isinstance(c, tuple) and c[0] == "type")
        dims: tuple = ()
        for c in children:
            if isinstance(c, tuple) and c and c[0] == "subs":
                dims = c[1]
        decls = children[-1]
        comps = []
        for d in decls:
            comps.append(ast.Component(
                name=d["name"], type_name=type_name, variability=prefix.get("variability"),
                causality=prefix.get("causality"), flow=prefix.get("flow", False),
                stream=prefix.get("stream", False), dims=dims + d["dims"], modifications=d["mods"],
                binding=d["binding"], description=d["description"], annotation=d["annotation"],
                final=final, span=d["span"], type_span=type_span, name_span=d["name_span"]))
        return comps

    def type_prefix(self, meta, children):
        out: dict = {}
        for tok in children:
            t = tok.type
            if t in ("FLOW", "STREAM"):
                out[t.lower()] = True
            elif t in ("DISCRETE", "PARAMETER", "CONSTANT"):
                out["variability"] = t.lower()
            elif t in ("INPUT", "OUTPUT"):
                out["causality"] = t.lower()
        return out

    def type_specifier(self, meta, children):
        return ("type", children[0], self._span(meta))

    def component_list(self, meta, children):
        return list(children)

    def component_declaration(self, meta, children):
        name_tok = children[0]
        dims: tuple = ()
        mods: tuple = ()
        binding = None
        description, annotation = "", None
        for c in children[1:]:
            if isinstance(c, tuple) and c and c[0] == "subs":
                dims = c[1]
            elif isinstance(c, tuple) and c and c[0] == "mod":
                mods, binding = c[1], c[2]
            elif isinstance(c, tuple) and c and c[0] == "comment":
                description, annotation = c[1], c[2]
        return dict(name=str(name_tok), dims=dims, mods=mods, binding=binding, description=description,
                    annotation=annotation, span=self._span(meta), name_span=self._tspan(name_tok))

    # ---------------------------------------------------------------- modifications
    def mod_class(self, meta, children):
        mods = children[0][1]
        value = children[1] if len(children) > 1 else None
        return ("mod", mods, value)

    def mod_value(self, meta, children):
        return ("mod", (), children[-1])

    def class_modification(self, meta, children):
        return ("classmod", tuple(children[0]) if children else ())

    def argument_list(self, meta, children):
        return list(children)

    def element_modification(self, meta, children):
        each = bool(self._toks(children, "EACH"))
        final = bool(self._toks(children, "FINAL"))
        rest = [c for c in children if not (isinstance(c, Tok) and c.type in ("EACH", "FINAL"))]
        name = rest[0]
        nested: tuple = ()
        value = None
        for c in rest[1:]:
            if isinstance(c, tuple) and c and c[0] == "mod":
                nested, value = c[1], c[2]
        return ast.Modification(name=name, nested=nested, value=value, each=each, final=final,
                                span=self._span(meta))

    # ---------------------------------------------------------------- equations and statements
    def equation_item(self, meta, children):
        return children[0]

    def statement_item(self, meta, children):
        return children[0]

    def equation(self, meta, children):
        lhs, rhs, comment = children
        return ast.Equation(lhs, rhs, comment[1], self._span(meta))

    def connect_clause(self, meta, children):
        return ast.Connect(children[1], children[2], self._span(meta))

    def assignment(self, meta, children):
        return ast.Assignment(children[0], children[2], self._span(meta))

    def if_statement(self, meta, children):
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
        return ast.IfStatement(((cond, tuple(body)),) + tuple(branches), tuple(else_), self._span(meta))

    def elseif_statement(self, meta, children):
        stmts = tuple(c for c in children[3:] if isinstance(c, (ast.Assignment, ast.IfStatement)))
        return ("elseif", children[1], stmts)

    def else_statement(self, meta, children):
        return ("else", tuple(c for c in children[1:] if isinstance(c, (ast.Assignment, ast.IfStatement))))

    # ---------------------------------------------------------------- expressions
    def binary(self, meta, children):
        left, op, right = children
        op = str(op)
        return ast.BinaryOp(op, left, right, self._span(meta))

    def unary(self, meta, children):
        op, operand = children
        op = str(op)
        if op in (".-", ".+"):
            op = op[1:]
        return ast.UnaryOp(op, operand, self._span(meta))

    def if_expression(self, meta, children):
        exprs = [c for c in children if not isinstance(c, Tok)]
        cond, then = exprs[0], exprs[1]
        branches = [(cond, then)]
        for c in exprs[2:-1]:
            branches.append(c)
        return ast.IfExpr(tuple(branches), exprs[-1], self._span(meta))

    def elseif_expression(self, meta, children):
        return (children[1], children[3])

    def number(self, meta, children):
        tok = children[0]
        text = str(tok)
        is_int = not ("." in text or "e" in text or "E" in text)
        return ast.Number(float(text), text, self._tspan(tok), is_int)

    def string(self, meta, children):
        tok = children[0]
        return ast.String(_unescape(str(tok)[1:-1]), self._tspan(tok))

    def true(self, meta, children):
        return ast.Bool(True, self._tspan(children[0]))

    def false(self, meta, children):
        return ast.Bool(False, self._tspan(children[0]))

    def call(self, meta, children):
        ref, (args, named) = children
        return ast.Call(ref, tuple(args), tuple(named), self._span(meta))

    def der_call(self, meta, children):
        tok, (args, named) = children
        ref = ast.ComponentRef((ast.RefPart("der", (), self._tspan(tok)),), self._tspan(tok))
        return ast.Call(ref, tuple(args), tuple(named), self._span(meta))

    def initial_call(self, meta, children):
        tok = children[0]
        ref = ast.ComponentRef((ast.RefPart("initial", (), self._tspan(tok)),), self._tspan(tok))
        return ast.Call(ref, (), (), self._span(meta))

    def array(self, meta, children):
        return ast.ArrayLit(tuple(children[0]), self._span(meta))

    def expression_list(self, meta, children):
        return list(children)

    def function_call_args(self, meta, children):
        return children[0] if children else ([], [])

    def function_arguments(self, meta, children):
        args = [c for c in children if not isinstance(c, ast.NamedArg)]
        named = [c for c in children if isinstance(c, ast.NamedArg)]
        return (args, named)

    def named_argument(self, meta, children):
        return ast.NamedArg(str(children[0]), children[1], self._span(meta))

    def component_reference(self, meta, children):
        return ast.ComponentRef(tuple(children), self._span(meta))

    def ref_part(self, meta, children):
        tok = children[0]
        subs = children[1][1] if len(children) > 1 else ()
        return ast.RefPart(str(tok), subs, self._tspan(tok))

    def array_subscripts(self, meta, children):
        return ("subs", tuple(children))

    def colon(self, meta, children):
        return ast.ComponentRef((ast.RefPart(":"),), self._span(meta))

    def name(self, meta, children):
        return ".".join(str(c) for c in children)

    def comment(self, meta, children):
        description = children[0] if children else ""
        annotation = children[1] if len(children) > 1 else None
        return ("comment", description, annotation)

    def description(self, meta, children):
        parts = []
        for tok in children:
            if tok.type == "STRING":
                parts.append(_unescape(str(tok)[1:-1]))
            elif str(tok) != "+":
                self._report("descriptions are joined with '+'", self._tspan(tok))
        return "".join(parts)

    def annotation(self, meta, children):
        return ast.Annotation(children[1][1], self._span(meta))


def _replace(obj, **changes):
    from dataclasses import replace
    return replace(obj, **changes)


# ------------------------------------------------------------------------- the parser object
#
# grammar.lark is compiled by lark into its LALR(1) table; the table is then driven by the small
# loop below instead of lark's own parser front end: a single-regex lexer (keywords are reserved
# words, so no lexer context is needed to tell them from names) and reductions that build the AST
# directly, with source spans kept on a stack beside the values. This is several times faster
# than lark's tree building on large files and lets the parser recover after an error.

import re

from lark.parsers.lalr_analysis import Shift

_KEYWORDS = {kw: kw.upper() for kw in (
    "within final encapsulated partial class model record block expandable connector type package "
    "function operator end public protected initial equation algorithm import extends flow stream "
    "discrete parameter constant input output each connect if then elseif else or and not true false "
    "der annotation").split()}

_PUNCT = {"(": "LPAR", ")": "RPAR", "[": "LSQB", "]": "RSQB", "{": "LBRACE", "}": "RBRACE", ";": "SEMICOLON",
          ",": "COMMA", ".": "DOT", "=": "EQUAL", ":": "COLON", ":=": "ASSIGN",
          "<=": "REL_OP", ">=": "REL_OP", "==": "REL_OP", "<>": "REL_OP", "<": "REL_OP", ">": "REL_OP",
          "+": "ADD_OP", "-": "ADD_OP", ".+": "ADD_OP", ".-": "ADD_OP",
          "*": "MUL_OP", "/": "MUL_OP", ".*": "MUL_OP", "./": "MUL_OP", "^": "POW_OP", ".^": "POW_OP"}

_TOKEN_RE = re.compile(r"""
    (?P<ws>[ \t\f\r\n]+|//[^\n]*|/\*.*?\*/)
  | (?P<num>(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?)
  | (?P<name>[A-Za-z_][A-Za-z0-9_]*|'(?:[^'\\\r\n]|\\.)+')
  | (?P<str>"(?:[^"\\]|\\.)*")
  | (?P<op>:=|<=|>=|==|<>|\.[-+*/^]|[-+*/^()\[\]{};,.=:<>])
""", re.S | re.X)


class Tok(str):
    """A token: its text, terminal ``type`` and position (lines and columns from 1)."""

    __slots__ = ("type", "line", "column", "end_line", "end_column", "start_pos")


class _Meta:
    __slots__ = ("line", "column", "end_line", "end_column", "empty")

    def __init__(self, pos):
        if pos is None:
            self.empty = True
            self.line = self.column = self.end_line = self.end_column = 0
        else:
            self.empty = False
            self.line, self.column, self.end_line, self.end_column = pos


class _LexError(Exception):
    def __init__(self, pos: int, line: int, column: int):
        super().__init__(f"unexpected character at {line}:{column}")
        self.pos, self.line, self.column = pos, line, column


def tokenize(text: str) -> list[Tok]:
    """The token list of ``text``, ending with a ``$END`` token."""
    out: list[Tok] = []
    append = out.append
    pos, n, line, line_start = 0, len(text), 1, 0
    match = _TOKEN_RE.match
    keywords, punct = _KEYWORDS, _PUNCT
    new = str.__new__
    while pos < n:
        m = match(text, pos)
        if m is None:
            raise _LexError(pos, line, pos - line_start + 1)
        kind = m.lastgroup
        value = m.group()
        end = m.end()
        if kind == "ws":
            nl = value.count("\n")
            if nl:
                line += nl
                line_start = pos + value.rindex("\n") + 1
            pos = end
            continue
        tok = new(Tok, value)
        if kind == "name":
            tok.type = keywords.get(value, "IDENT")
        elif kind == "num":
            tok.type = "UNSIGNED_NUMBER"
        elif kind == "str":
            tok.type = "STRING"
        else:
            tok.type = punct[value]
        tok.line = line
        tok.column = pos - line_start + 1
        tok.start_pos = pos
        if kind == "str" and "\n" in value:
            line += value.count("\n")
            line_start = pos + value.rindex("\n") + 1
        tok.end_line = line
        tok.end_column = end - line_start + 1          # exclusive, as lark's
        append(tok)
        pos = end
    eof = new(Tok, "")
    eof.type, eof.line, eof.column, eof.end_line, eof.end_column, eof.start_pos = \
        "$END", line, pos - line_start + 1, line, pos - line_start + 1, pos
    append(eof)
    return out


class _ParseFailure(Exception):
    def __init__(self, token: Tok, expected: set[str]):
        super().__init__(f"unexpected {token.type}")
        self.token, self.expected = token, expected


class _Splice(list):
    """The value of a helper rule (``_x``, ``__x_star_N``) whose children are spliced into the parent."""


class _Tables:
    """Lark's LALR table for grammar.lark, recoded with plain strings and per-rule reduction plans.

    ``table[state][terminal or rule name]`` is ``(True, next_state)`` for a shift or goto and
    ``(False, plan)`` for a reduction, where ``plan = (size, rule name, callback name, kept indices,
    mode)``; mode 0 is a unit rule that passes its only child through (the expression precedence
    chain), 1 a helper rule whose children are spliced into its parent, 2 a rule with a callback.
    """

    def __init__(self) -> None:
        from lark import Lark
        lark = Lark(GRAMMAR_FILE.read_text(), parser="lalr", lexer="contextual",
                    maybe_placeholders=False, start=["start", "expression"])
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
            plans[rule] = (len(rule.expansion), origin, str(rule.alias or origin), keep, mode, inline1)
        self.table = {
            state: {str(sym): ((True, arg) if kind is Shift else (False, plans[arg]))
                    for sym, (kind, arg) in actions.items()}
            for state, actions in table.states.items()}
        self.start_states = {str(k): v for k, v in table.start_states.items()}
        self.end_states = {str(k): v for k, v in table.end_states.items()}


@lru_cache(maxsize=1)
def _tables() -> _Tables:
    return _Tables()


def _lr_parse(tokens: list[Tok], start: str, transformer: "_ToAst", errors: list) -> object:
    """Drive the LALR table over ``tokens``; syntax errors go to ``errors`` and parsing resumes at
    the next ';' where it can (so several errors in one file are all reported)."""
    tables = _tables()
    table = tables.table
    end_state = tables.end_states[start]
    state_stack = [tables.start_states[start]]
    value_stack: list = []
    pos_stack: list = []
    callbacks = {}
    i = 0
    n = len(tokens)
    suppress_until = -1
    tok = tokens[0]
    ttype = tok.type
    while True:
        action = table[state_stack[-1]].get(ttype)
        if action is None:
            actions = table[state_stack[-1]]
            expected = {k for k in actions if k.isupper() or k == "$END"}
            if i > suppress_until:
                errors.append(_ParseFailure(tok, expected))
            if len(errors) >= 20 or ttype == "$END":
                return None
            # panic mode: skip to the next ';' and pop states until one can take it
            j = i
            while j < n - 1 and tokens[j].type != "SEMICOLON":
                j += 1
            if tokens[j].type != "SEMICOLON":
                return None
            while len(state_stack) > 1 and "SEMICOLON" not in table[state_stack[-1]]:
                state_stack.pop()
                value_stack.pop()
                pos_stack.pop()
            if "SEMICOLON" not in table[state_stack[-1]]:
                return None
            i = j
            suppress_until = j
            tok = tokens[i]
            ttype = tok.type
            continue
        if action[0]:
            state_stack.append(action[1])
            value_stack.append(tok)
            pos_stack.append((tok.line, tok.column, tok.end_line, tok.end_column))
            i += 1
            tok = tokens[i]
            ttype = tok.type
            continue
        size, origin, name, keep, mode, inline1 = action[1]
        if mode == 0:
            # unit rule: the value and its position stay on the stack, only the state changes
            state_stack[-1] = table[state_stack[-2]][origin][1]
            continue
        if size:
            values = value_stack[-size:]
            positions = pos_stack[-size:]
            del value_stack[-size:], pos_stack[-size:], state_stack[-size:]
            children = []
            for k in keep:
                v = values[k]
                if type(v) is _Splice:
                    if children:
                        children.extend(v)
                    else:
                        children = v
                else:
                    children.append(v)
            first = last = None
            for p in positions:
                if p is not None:
                    first = p
                    break
            if first is not None:
                for p in reversed(positions):
                    if p is not None:
                        last = p
                        break
                pos = (first[0], first[1], last[2], last[3])
            else:
                pos = None
        else:
            children, pos = [], None
        if mode == 1:
            value = children if type(children) is _Splice else _Splice(children)
        elif inline1 and len(children) == 1:
            value = children[0]
        else:
            fn = callbacks.get(name)
            if fn is None:
                fn = callbacks[name] = getattr(transformer, name)
            value = fn(_Meta(pos), children)
        goto = table[state_stack[-1]][origin][1]
        state_stack.append(goto)
        value_stack.append(value)
        pos_stack.append(pos)
        if goto == end_state and ttype == "$END":
            return value


_LOCK = threading.Lock()
_TRANSFORMER = _ToAst()


def parse(text: str, file: str = "<input>", start: str = "start"):
    """Parse the text of one .mdl file; raise ``MdlError`` listing every syntax error found."""
    from .syntax_errors import describe_failure, describe_lex_error, precheck

    SOURCES.add(file, text)
    sink = DiagnosticSink()
    sink.items.extend(precheck(text, file))
    if sink.items:
        raise MdlError(sink.items)
    try:
        tokens = tokenize(text)
    except _LexError as exc:
        raise MdlError(describe_lex_error(exc, text, file)) from None
    failures: list[_ParseFailure] = []
    gc_was_enabled = gc.isenabled()
    gc.disable()          # the parse allocates many small objects and no cycles: skip GC passes
    with _LOCK:
        _TRANSFORMER.file = file
        _TRANSFORMER.sink = sink
        try:
            tree = _lr_parse(tokens, start, _TRANSFORMER, failures)
        finally:
            _TRANSFORMER.sink = None
            if gc_was_enabled:
                gc.enable()
    syntax = [describe_failure(f.token, f.expected, text, file) for f in failures]
    if syntax:
        # problems found while building the AST (e.g. an 'end' name mismatch) come in source order
        sink.items = sorted(syntax + sink.items, key=lambda d: (d.span.line, d.span.column) if d.span else (0, 0))
    sink.raise_if_any()
    return tree


def parse_file(path: str | Path) -> ast.StoredDefinition:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise MdlError(Diagnostic(f"the file is not valid UTF-8 text ({exc.reason} at byte {exc.start})",
                                  file=str(path))) from None
    except OSError as exc:
        raise MdlError(Diagnostic(f"cannot read the file: {exc.strerror}", file=str(path))) from None
    return parse(text, str(path))


def parse_expression(text: str, file: str = "<expression>") -> ast.Expr:
    """Parse a lone expression (used by tests and the command line's ``--set``)."""
    return parse(text, file, start="expression")
