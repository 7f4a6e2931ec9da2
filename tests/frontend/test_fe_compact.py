"""The parser's compact AST: spans packed into ints and plain names kept as names read as the
same ``Span`` and ``RefPart`` values as the full forms, compare and hash alike, and survive
``replace``, copies and pickles; a parse makes no ``Span``, and a plain name no ``RefPart``; the
``__init__`` of every node takes its fields; the driver's table shares its pieces."""
from __future__ import annotations

import copy
import dataclasses
import gc
import inspect
import pickle

import pytest

from mdlsim.dsl import ast
from mdlsim.dsl.diagnostics import MdlError
from mdlsim.dsl.lr import Push, driver_table
from mdlsim.dsl.parser import MAX_FILE_BYTES, parse, parse_expression

from .helpers import dedent

MODEL = dedent("""
    model M "desc"
      parameter Real k(unit="1/s") = 2;
      Real x(start=1), y;
    equation
      der(x) = -k*x;
      y = x.a[2] + x;
    end M;
    """)


def _count(cls: type) -> int:
    return sum(1 for o in gc.get_objects() if type(o) is cls)


def test_a_packed_span_reads_as_its_span():
    span = ast.Span("dir/F.mdl", 12, 3, 14, 27)
    packed = ast.pack_span(span)
    assert type(packed) is int and not gc.is_tracked(packed)
    assert ast.unpack_span(packed) == span and ast.span_keys(packed) == ast.span_keys(span) == \
        (12 << ast.POSITION_BITS | 3, 14 << ast.POSITION_BITS | 27)
    node = ast.Number(1.5, "1.5", packed)
    assert ast.packed_span(node) == packed
    assert node.span == span and type(node.span) is ast.Span
    assert ast.packed_span(node) is node.span          # made at the first reading, then kept
    assert node == ast.Number(1.5, "1.5") and hash(node) == hash(ast.Number(1.5, "1.5"))


@pytest.mark.parametrize("duplicate", [copy.copy, copy.deepcopy, lambda n: pickle.loads(pickle.dumps(n))])
def test_copies_and_pickles_keep_the_spans(duplicate):
    span = ast.Span("G.mdl", 4, 5, 4, 9)
    comp = ast.Component("x", "Real", span=ast.pack_span(span), type_span=ast.pack_span(span._replace(column=1)))
    twin = duplicate(comp)
    assert twin == comp and twin.span == span and twin.type_span == span._replace(column=1)
    assert twin.name_span == ast.NOWHERE


def test_replace_keeps_a_packed_span():
    span = ast.Span("H.mdl", 7, 1, 7, 20)
    eq = ast.Equation(ast.Number(1.0, "1"), ast.Number(2.0, "2"), "", ast.pack_span(span))
    assert dataclasses.replace(eq, description="d").span == span


def test_a_plain_name_is_the_reference_of_one_part():
    span = ast.Span("R.mdl", 2, 3, 2, 5)
    full = ast.ComponentRef((ast.RefPart("abc", (), span),), span)

    def plain() -> ast.ComponentRef:                   # (its parts not read yet)
        return ast.ComponentRef("abc", ast.pack_span(span))
    assert plain() == full and full == plain() and hash(plain()) == hash(full) and {full: 1}[plain()] == 1
    assert plain() == plain() and hash(plain()) == hash(plain())
    assert plain() != ast.ComponentRef("abd") and plain() != ast.ComponentRef((ast.RefPart("abc", (ast.End(),)),))
    assert (plain().dotted, plain().has_subscripts) == ("abc", False)
    ref = plain()
    assert ref.parts == full.parts and ref.parts[0].span == span
    assert ref.parts is ref.parts                      # made at the first reading, then kept
    assert ref == full and hash(ref) == hash(full) and ref == plain() and hash(ref) == hash(plain())
    assert repr(plain()) == repr(full)
    assert dataclasses.replace(plain(), span=ast.NOWHERE).parts == (ast.RefPart("abc"),)


def test_parse_makes_no_span_and_no_part_for_a_plain_name():
    gc.collect()
    spans, parts = _count(ast.Span), _count(ast.RefPart)
    tree = parse(MODEL, "M.mdl")
    assert (_count(ast.Span), _count(ast.RefPart)) == (spans, parts + 2)    # the two parts of x.a[2]
    eq = tree.classes[0].equations[1]
    assert eq.rhs.left.parts == (ast.RefPart("x"), ast.RefPart("a", (ast.Number(2.0, "2", is_integer=True),)))
    assert (eq.rhs.right.span.line, eq.rhs.right.span.column, eq.rhs.right.span.end_column) == (6, 16, 16)
    assert eq.rhs.right.parts[0].span == eq.rhs.right.span
    assert tree.classes[0].equations[0].lhs.func == ast.ComponentRef((ast.RefPart("der"),))


def test_spans_of_an_expression_and_of_an_error():
    expr = parse_expression("a + 2*b", "E")
    assert [(n.span.column, n.span.end_column) for n in (expr, expr.left, expr.right, expr.right.right)] == \
        [(1, 7), (1, 1), (5, 7), (7, 7)]
    with pytest.raises(MdlError) as err:
        parse("model M\nequation\n  x = .5;\nend M;\n", "D.mdl")
    assert "D.mdl:3:7" in str(err.value)


def test_a_text_longer_than_a_file_may_be_is_refused_before_it_is_read():
    with pytest.raises(MdlError) as err:
        parse("x" * (MAX_FILE_BYTES + 1), "Big.mdl")
    assert "the text has 8.0 million characters, more than the 8 MB a .mdl file may have" in str(err.value)


def _node_classes() -> list[type]:
    return [c for c in vars(ast).values() if isinstance(c, type) and dataclasses.is_dataclass(c)]


@pytest.mark.parametrize("cls", _node_classes(), ids=lambda c: c.__name__)
def test_every_node_takes_and_keeps_its_fields(cls):
    """A node's ``__init__`` (the dataclass's, or one written out to put a span straight into its
    slot) takes the fields in their order with their defaults, and keeps each value given."""
    fields = [f for f in dataclasses.fields(cls) if f.init]
    params = list(inspect.signature(cls).parameters.values())
    assert [(p.name, p.default) for p in params] == \
        [(f.name, inspect.Parameter.empty if f.default is dataclasses.MISSING else f.default) for f in fields]
    values = {f.name: ast.Span(f.name, 1, 2, 3, 4) if f.name.endswith("span") else object() for f in fields}
    node = cls(**values)
    assert all(getattr(node, name) is value for name, value in values.items())


def test_the_driver_table_shares_its_equal_chains_follows_and_pushes():
    table = driver_table()
    pushes = [a for acts in table.actions for a in acts.values() if type(a) is Push]
    pushes += [p for gotos in table.gotos for p in gotos.values()]
    follows = [p.follow for p in pushes if p.follow is not None]
    chains = [c for follow in follows for c in follow.values()]
    assert len({id(c) for c in chains}) == len(set(chains)) < len(chains) / 10
    assert len({id(f) for f in follows}) == len({tuple(sorted(f.items())) for f in follows})
    assert len({id(p) for p in pushes}) == len({(p.state, id(p.follow)) for p in pushes})
