"""The AST of a .mdl text as lark's own LALR parser and this Transformer make it from grammar.lark
alone, to hold ``mdlsim.dsl.parser.parse`` to the grammar file as its specification.

Written from the grammar, not from the parser's builder: each method takes the children lark
leaves in a rule's tree (named terminals as tokens, anonymous ones dropped, optional parts
absent) and its positions (``meta``), and makes the node the language reference describes.
"""
from __future__ import annotations

from dataclasses import replace

from lark import Lark, Token, Transformer, v_args

from mdlsim.dsl import ast
from mdlsim.dsl.inverse import read_inverse
from mdlsim.dsl.tables import GRAMMAR_FILE

ESCAPES = {"n": "\n", "t": "\t", "r": "\r", "\\": "\\", '"': '"', "'": "'", "a": "\a", "b": "\b", "f": "\f",
           "v": "\v", "?": "?"}


def lark_parser() -> Lark:
    return Lark(GRAMMAR_FILE.read_text(encoding="utf-8"), parser="lalr", lexer="contextual",
                start=["start", "expression"], propagate_positions=True, maybe_placeholders=False)


def string_value(literal: str) -> str:
    body, out, k = literal[1:-1], [], 0
    while k < len(body):
        if body[k] == "\\" and k + 1 < len(body):
            out.append(ESCAPES.get(body[k + 1], body[k + 1]))
            k += 2
        else:
            out.append(body[k])
            k += 1
    return "".join(out)


class Subscripts(list):
    pass


class Imports(list):
    """The imports of ``import A.{B, C};``."""


class Empty:
    """An empty position of an output list, ``(a, , b)``."""


class Section(list):
    """The items of a section: ``kind`` is 'elements', 'equations' or 'algorithms'."""

    def __init__(self, kind: str, items, initial: bool = False):
        super().__init__(items)
        self.kind, self.initial = kind, initial


STATEMENTS = (ast.Assignment, ast.IfStatement, ast.WhenStatement, ast.ForStatement, ast.WhileStatement,
              ast.CallStatement, ast.TupleAssignment, ast.Break, ast.Return)
EQUATIONS = (ast.Equation, ast.Connect, ast.IfEquation, ast.WhenEquation, ast.ForEquation, ast.CallEquation)


def tokens_of(children, *types):
    return [c for c in children if isinstance(c, Token) and c.type in types]


def others(children):
    return [c for c in children if not isinstance(c, Token)]


@v_args(meta=True)
class ToAst(Transformer):
    def __init__(self, file: str):
        super().__init__()
        self.file = file

    def span(self, meta) -> ast.Span:
        return ast.Span(self.file, meta.line, meta.column, meta.end_line, meta.end_column - 1)

    def tspan(self, tok: Token) -> ast.Span:
        return ast.Span(self.file, tok.line, tok.column, tok.end_line, tok.end_column - 1)

    # ------------------------------------------------------------------ classes
    def start(self, meta, children):
        within = next((c[1] for c in children if isinstance(c, tuple) and c[0] == "within"), None)
        classes = tuple(c for c in children if isinstance(c, ast.ClassDef))
        return ast.StoredDefinition(self.file, within, classes)

    def within_clause(self, meta, children):
        names = [c for c in children if isinstance(c, str) and not isinstance(c, Token)]
        return ("within", names[0] if names else "")

    def top_class(self, meta, children):
        return children[-1]

    def nested_class(self, meta, children):
        return self.prefixed(children[-1], children[0])

    def component_element(self, meta, children):
        return [self.prefixed(c, children[0]) for c in children[-1]]

    def replaceable_class(self, meta, children):
        constraint = next((c for c in children if isinstance(c, tuple) and c[0] == "constraint"), None)
        return self.prefixed(children[2], children[0], constraint, self.tspan(children[1]))

    def replaceable_component(self, meta, children):
        constraint = next((c for c in children if isinstance(c, tuple) and c[0] == "constraint"), None)
        return [self.prefixed(c, children[0], constraint, self.tspan(children[1])) for c in children[2]]

    def prefixed(self, element, prefixes, constraint=None, replaceable=None):
        """``element`` with the prefixes (a dict of words and their span) written before it."""
        words, span = prefixes
        if not words and replaceable is None:
            return element
        extra = None
        if words - {"FINAL"} or replaceable is not None:
            extra = ast.ElementPrefixes("REDECLARE" in words, replaceable is not None, "INNER" in words,
                                        "OUTER" in words, constraint[1] if constraint else None,
                                        constraint[2] if constraint else (), replaceable or span or ast.NOWHERE)
        return replace(element, final="FINAL" in words or element.final, prefixes=extra)

    def element_prefixes(self, meta, children):
        words = {c.type for c in children}
        return (words, self.span(meta) if children else None)

    def constraining_clause(self, meta, children):
        mods = next((c[1] for c in children if isinstance(c, tuple) and c[0] == "classmod"), ())
        return ("constraint", children[1][1], mods)

    def class_definition(self, meta, children):
        (partial, kind, expandable), spec = children[-2], children[-1]
        kind = "model" if kind == "class" else kind
        inverse = read_inverse(spec.get("annotation")) if kind != "function" else None
        return ast.ClassDef(kind=kind, partial=partial, expandable=expandable, inverse=inverse,
                            encapsulated=bool(tokens_of(children, "ENCAPSULATED")), span=self.span(meta), **spec)

    short_class_definition = class_definition

    def class_prefixes(self, meta, children):
        kind, expandable = children[-1]
        return (bool(tokens_of(children, "PARTIAL")), kind, expandable)

    def class_kind(self, meta, children):
        kind = "operator" if tokens_of(children, "OPERATOR") else str(children[-1]).lower()
        return (kind, bool(tokens_of(children, "EXPANDABLE")))

    def long_class_specifier(self, meta, children):
        name, description, body, _end, _end_name = children
        return dict(name=str(name), name_span=self.tspan(name), description=description, **body)

    def extends_class_specifier(self, meta, children):
        name, description, body = children[1], children[-4], children[-3]
        return dict(name=str(name), name_span=self.tspan(name), description=description, extends_class=True, **body)

    def short_class_specifier(self, meta, children):
        name = children[0]
        base = next(c for c in children if isinstance(c, tuple) and c[0] == "type")[1]
        mods = next((c[1] for c in children if isinstance(c, tuple) and c[0] == "classmod"), ())
        prefix = next(c for c in children if isinstance(c, dict))
        dims = next((tuple(c) for c in children if isinstance(c, Subscripts)), ())
        description = children[-1][0]
        short_prefix = None
        if prefix["words"] or dims:
            short_prefix = ast.ShortPrefix("FLOW" in prefix["words"], prefix.get("variability"),
                                           prefix.get("causality"), dims)
        return dict(name=str(name), name_span=self.tspan(name), description=description, short_base=base,
                    short_modifications=mods, short_prefix=short_prefix)

    def enumeration_specifier(self, meta, children):
        name = children[0]
        literals = next((tuple(c) for c in children if isinstance(c, list)), ())
        return dict(name=str(name), name_span=self.tspan(name), description=children[-1][0], enumeration=literals)

    def enum_list(self, meta, children):
        return list(children)

    def enumeration_literal(self, meta, children):
        return ast.EnumLiteral(str(children[0]), children[1][0], self.tspan(children[0]))

    def composition(self, meta, children):
        elements = list(children[0])
        equations, initial_equations, algorithms, annotations, sections = [], [], [], [], []
        external = next((c for c in children if isinstance(c, ast.External)), None)
        for section in children[1:]:
            if isinstance(section, ast.External):
                continue
            if section.kind == "elements":
                elements += section
                continue
            target = algorithms if section.kind == "algorithms" else \
                initial_equations if section.initial else equations
            if section.kind == "algorithms":
                sections.append(tuple(item for item in section if not isinstance(item, ast.Annotation)))
            for item in section:
                (annotations if isinstance(item, ast.Annotation) else target).append(item)
        annotations += [e for e in elements if isinstance(e, ast.Annotation)]
        annotation = None
        if annotations:
            annotation = ast.Annotation(tuple(m for a in annotations for m in a.modifications), annotations[0].span)
        return dict(
            extends=tuple(e for e in elements if isinstance(e, ast.Extends)),
            imports=tuple(i for e in elements if isinstance(e, (ast.Import, Imports))
                          for i in (e if isinstance(e, Imports) else [e])),
            components=tuple(c for e in elements if isinstance(e, list) and not isinstance(e, Imports) for c in e),
            classes=tuple(e for e in elements if isinstance(e, ast.ClassDef)),
            equations=tuple(equations), initial_equations=tuple(initial_equations), algorithms=tuple(algorithms),
            annotation=annotation, algorithm_sections=tuple(sections), external=external)

    def external_clause(self, meta, children):
        strings = tokens_of(children, "STRING")
        language = string_value(strings[0]) if strings else ""
        annotation = next((c for c in children if isinstance(c, ast.Annotation)), None)
        call = next((c for c in children if isinstance(c, dict)), None)
        if call is None:
            return ast.External(language, self.tspan(children[0]), annotation=annotation)
        return ast.External(language, self.tspan(children[0]), call["function"], call["result"], call["args"],
                            annotation)

    def external_call(self, meta, children):
        refs = [c for c in children if isinstance(c, ast.ComponentRef)]
        args = next((c for c in children if isinstance(c, tuple)), ((), (), None))
        return {"function": refs[-1].dotted, "result": refs[0] if len(refs) == 2 else None, "args": tuple(args[0])}

    def public_section(self, meta, children):
        return Section("elements", children[-1])

    def protected_section(self, meta, children):
        return Section("elements", [[replace(c, protected=True) for c in e]
                                    if isinstance(e, list) and not isinstance(e, Imports) else e
                                    for e in children[-1]])

    def equation_section(self, meta, children):
        return Section("equations", others(children), initial=bool(tokens_of(children, "INITIAL")))

    def algorithm_section(self, meta, children):
        return Section("algorithms", others(children))

    def element_list(self, meta, children):
        return children

    def element_item(self, meta, children):
        return children[0]

    equation_item = statement_item = class_annotation = element_item

    # ------------------------------------------------------------------ imports, extends
    def import_alias(self, meta, children):
        return ast.Import(path=children[2], alias=str(children[1]), span=self.span(meta))

    def import_all(self, meta, children):
        return ast.Import(path=children[1], wildcard=True, span=self.span(meta))

    def import_single(self, meta, children):
        return ast.Import(path=children[1], span=self.span(meta))

    def import_some(self, meta, children):
        return Imports(ast.Import(path=f"{children[1]}.{name}", span=self.span(meta)) for name in children[2])

    def import_path(self, meta, children):
        return ".".join(map(str, children))

    def import_names(self, meta, children):
        return [str(c) for c in children]

    def extends_clause(self, meta, children):
        mods = next((c[1] for c in children if isinstance(c, tuple) and c[0] == "classmod"), ())
        return ast.Extends(children[1][1], mods, self.span(meta))

    # ------------------------------------------------------------------ components
    def component_clause(self, meta, children):
        final = False
        prefix = next(c for c in children if isinstance(c, dict))
        _, type_name, type_span = next(c for c in children if isinstance(c, tuple) and c[0] == "type")
        dims = next((tuple(c) for c in children if isinstance(c, Subscripts)), ())
        return [ast.Component(name=d["name"], type_name=type_name, variability=prefix.get("variability"),
                              causality=prefix.get("causality"), flow="FLOW" in prefix["words"],
                              stream="STREAM" in prefix["words"], dims=dims + d["dims"], modifications=d["mods"],
                              binding=d["binding"], description=d["description"], annotation=d["annotation"],
                              final=final, span=d["span"], type_span=type_span, name_span=d["name_span"],
                              condition=d["condition"])
                for d in children[-1]]

    def component_clause1(self, meta, children):
        return self.component_clause(meta, children[:2] + [[children[2]]])[0]

    def type_prefix(self, meta, children):
        out = {"words": {c.type for c in children}}
        for c in children:
            if c.type in ("DISCRETE", "PARAMETER", "CONSTANT"):
                out["variability"] = str(c)
            elif c.type in ("INPUT", "OUTPUT"):
                out["causality"] = str(c)
        return out

    def type_specifier(self, meta, children):
        return ("type", children[0], self.span(meta))

    def component_list(self, meta, children):
        return children

    def component_declaration(self, meta, children):
        name = children[0]
        dims = next((tuple(c) for c in children if isinstance(c, Subscripts)), ())
        mods, binding = next((c[1:] for c in children if isinstance(c, tuple) and c[0] == "mod"), ((), None))
        description, annotation = children[-1]
        condition = next((c[1] for c in children if isinstance(c, tuple) and c[0] == "if"), None)
        return dict(name=str(name), name_span=self.tspan(name), span=self.span(meta), dims=dims, mods=mods,
                    binding=binding, description=description, annotation=annotation, condition=condition)

    component_declaration1 = component_declaration

    def condition_attribute(self, meta, children):
        return ("if", children[1])

    # ------------------------------------------------------------------ modifications
    def mod_class(self, meta, children):
        return ("mod", children[0][1], children[1] if len(children) > 1 else None)

    def mod_value(self, meta, children):
        return ("mod", (), children[-1])

    def class_modification(self, meta, children):
        return ("classmod", tuple(children[0]) if children else ())

    def argument_list(self, meta, children):
        return children

    def element_modification(self, meta, children):
        name = next(c for c in children if isinstance(c, str) and not isinstance(c, Token))
        nested, value = next((c[1:] for c in children if isinstance(c, tuple) and c[0] == "mod"), ((), None))
        return ast.Modification(name, nested, value, each=bool(tokens_of(children, "EACH")),
                                final=bool(tokens_of(children, "FINAL")), span=self.span(meta))

    def redeclare_class(self, meta, children):
        return ast.Redeclaration(children[-1], each=bool(tokens_of(children, "EACH")),
                                 final=bool(tokens_of(children, "FINAL")), span=self.span(meta))

    redeclare_component = redeclare_replaceable = replaceable_modification = redeclare_class

    def element_replaceable(self, meta, children):
        constraint = next((c for c in children if isinstance(c, tuple) and c[0] == "constraint"), None)
        return self.prefixed(children[1], (set(), None), constraint, self.tspan(children[0]))

    # ------------------------------------------------------------------ equations and statements
    def equation(self, meta, children):
        lhs, rhs, (description, _) = children
        return ast.Equation(lhs, rhs, description, self.span(meta))

    def connect_clause(self, meta, children):
        return ast.Connect(children[1], children[2], self.span(meta))

    def for_equation(self, meta, children):
        body = tuple(c for c in children[3:] if isinstance(c, EQUATIONS))
        return ast.ForEquation(tuple(children[1]), body, self.span(meta))

    def assignment(self, meta, children):
        return ast.Assignment(children[0], children[2], self.span(meta))

    def tuple_assignment(self, meta, children):
        targets, ref, (args, named, end) = children[0], children[2], children[3]
        span = ast.Span(self.file, ref.span.line, ref.span.column, *end)
        return ast.TupleAssignment(tuple(t if isinstance(t, ast.ComponentRef) else None for t in targets),
                                   ast.Call(ref, args, named, span), self.span(meta))

    def break_statement(self, meta, children):
        return ast.Break(self.span(meta))

    def return_statement(self, meta, children):
        return ast.Return(self.span(meta))

    def for_statement(self, meta, children):
        return ast.ForStatement(tuple(children[1]), tuple(c for c in children[3:] if isinstance(c, STATEMENTS)),
                                self.span(meta))

    def while_statement(self, meta, children):
        return ast.WhileStatement(children[1], tuple(c for c in children[3:] if isinstance(c, STATEMENTS)),
                                  self.span(meta))

    def if_statement(self, meta, children):
        body = tuple(c for c in children[3:] if isinstance(c, STATEMENTS))
        branches = [(children[1], body)] + [c[1:] for c in children if isinstance(c, tuple) and c[0] == "elseif"]
        else_ = next((c[1] for c in children if isinstance(c, tuple) and c[0] == "else"), ())
        return ast.IfStatement(tuple(branches), else_, self.span(meta))

    def elseif_statement(self, meta, children):
        return ("elseif", children[1], tuple(others(children[3:])))

    def else_statement(self, meta, children):
        return ("else", tuple(others(children[1:])))

    def _branches(self, children):
        """(condition, body) of an if or when, then of its elseif/elsewhen parts; the else body."""
        body = tuple(c for c in children[3:] if isinstance(c, (*STATEMENTS, *EQUATIONS)))
        branches = [(children[1], body)] + [c[1:] for c in children
                                            if isinstance(c, tuple) and c[0] in ("elseif", "elsewhen")]
        else_ = next((c[1] for c in children if isinstance(c, tuple) and c[0] == "else"), ())
        return tuple(branches), else_

    def when_statement(self, meta, children):
        return ast.WhenStatement(self._branches(children)[0], self.span(meta))

    def elsewhen_statement(self, meta, children):
        return ("elsewhen", children[1], tuple(others(children[3:])))

    def call_statement(self, meta, children):
        ref, (args, named, _end), _ = children
        return ast.CallStatement(ast.Call(ref, args, named, self.span(meta)), self.span(meta))

    def if_equation(self, meta, children):
        branches, else_ = self._branches(children)
        return ast.IfEquation(branches, else_, self.span(meta))

    elseif_equation = elseif_statement
    else_equation = else_statement

    def when_equation(self, meta, children):
        return ast.WhenEquation(self._branches(children)[0], self.span(meta))

    elsewhen_equation = elsewhen_statement

    def call_equation(self, meta, children):
        ref, (args, named, _end), _ = children
        return ast.CallEquation(ast.Call(ref, args, named, self.span(meta)), self.span(meta))

    # ------------------------------------------------------------------ expressions
    def binary(self, meta, children):
        left, op, right = children
        return ast.BinaryOp(str(op), left, right, self.span(meta))

    def unary(self, meta, children):
        op, operand = children
        return ast.UnaryOp(str(op).lstrip("."), operand, self.span(meta))

    def if_expression(self, meta, children):
        exprs = others(children)
        return ast.IfExpr(((exprs[0], exprs[1]),) + tuple(exprs[2:-1]), exprs[-1], self.span(meta))

    def elseif_expression(self, meta, children):
        return (children[1], children[3])

    def number(self, meta, children):
        text = str(children[0])
        return ast.Number(float(text), text, self.tspan(children[0]), is_integer=text.isdigit())

    def string(self, meta, children):
        return ast.String(string_value(children[0]), self.tspan(children[0]))

    def true(self, meta, children):
        return ast.Bool(True, self.tspan(children[0]))

    def false(self, meta, children):
        return ast.Bool(False, self.tspan(children[0]))

    def call(self, meta, children):
        ref, (args, named, _end) = children
        return ast.Call(ref, args, named, self.span(meta))

    def builtin(self, tok: Token, name: str) -> ast.ComponentRef:
        return ast.ComponentRef((ast.RefPart(name, (), self.tspan(tok)),), self.tspan(tok))

    def der_call(self, meta, children):
        tok, (args, named, _end) = children
        return ast.Call(self.builtin(tok, "der"), args, named, self.span(meta))

    def initial_call(self, meta, children):
        return ast.Call(self.builtin(children[0], "initial"), (), (), self.span(meta))

    def array(self, meta, children):
        return ast.ArrayLit(tuple(children[0]), self.span(meta))

    def comprehension(self, meta, children):
        return ast.Comprehension(children[0], tuple(children[2]), self.span(meta))

    def matrix(self, meta, children):
        return ast.MatrixLit(tuple(tuple(row) for row in children), self.span(meta))

    def end_index(self, meta, children):
        return ast.End(self.tspan(children[0]))

    def range(self, meta, children):
        start, *middle, stop = children
        return ast.Range(start, stop, middle[0] if middle else None, self.span(meta))

    def parenthesized(self, meta, children):
        items = children[0]
        if len(items) == 1 and items[0] is not None:
            return items[0]
        return ast.Tuple(tuple(items), self.span(meta))

    def output_expression_list(self, meta, children):
        return [None if isinstance(c, Empty) else c for c in children]

    def empty_output(self, meta, children):
        return Empty()

    def for_indices(self, meta, children):
        return list(children)

    def for_index(self, meta, children):
        expr = others(children[1:])
        return ast.ForIndex(str(children[0]), expr[0] if expr else None, self.span(meta))

    def reduction_arguments(self, meta, children):
        return ((ast.Comprehension(children[0], tuple(children[2]), self.span(meta)),), ())

    def expression_list(self, meta, children):
        return children

    def function_call_args(self, meta, children):
        args, named = children[0] if children else ((), ())
        return args, named, (meta.end_line, meta.end_column - 1)

    def function_arguments(self, meta, children):
        return (tuple(c for c in children if not isinstance(c, ast.NamedArg)),
                tuple(c for c in children if isinstance(c, ast.NamedArg)))

    def named_argument(self, meta, children):
        return ast.NamedArg(str(children[0]), children[1], self.span(meta))

    def component_reference(self, meta, children):
        parts = []
        for c in children:
            if isinstance(c, Subscripts):
                parts[-1] = replace(parts[-1], subscripts=tuple(c))
            else:
                parts.append(ast.RefPart(str(c), (), self.tspan(c)))
        return ast.ComponentRef(tuple(parts), self.span(meta))

    def array_subscripts(self, meta, children):
        return Subscripts(children)

    def colon(self, meta, children):
        return ast.ComponentRef((ast.RefPart(":"),), self.span(meta))

    def name(self, meta, children):
        return ".".join(map(str, children))

    # ------------------------------------------------------------------ comments and annotations
    def comment(self, meta, children):
        return (children[0], children[1] if len(children) > 1 else None)

    def description(self, meta, children):
        return "".join(string_value(c) for c in children if c.type == "STRING")

    def annotation(self, meta, children):
        return ast.Annotation(children[1][1], self.span(meta))


def lark_ast(parser: Lark, text: str, file: str, start: str = "start"):
    """The AST of ``text`` as lark's parser and ``ToAst`` make it."""
    return ToAst(file).transform(parser.parse(text, start=start))
