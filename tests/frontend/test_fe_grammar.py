"""grammar.lark is the specification of the language: lark's own LALR parser on it, with the
Transformer of ``lark_reference``, gives the same AST as ``parse()`` (spans included) on every
shipped and test model and on the model texts written in the test files."""
from __future__ import annotations

import ast as pyast
import dataclasses
import re
import textwrap
from pathlib import Path

import pytest
from lark import Lark

from mdlsim.dsl import ast
from mdlsim.dsl.diagnostics import MdlError
from mdlsim.dsl.parser import parse, parse_expression
from mdlsim.dsl.scanner import KEYWORDS, UNSUPPORTED_KEYWORDS
from mdlsim.dsl.tables import GRAMMAR_FILE

from .helpers import REPO, shipped
from .lark_reference import lark_ast, lark_parser

CLASS_WORDS = re.compile(r"\b(model|package|function|record|connector|block|type)\s+\w+")


@pytest.fixture(scope="module")
def lark() -> Lark:
    return lark_parser()


def same(a, b, where: str = "tree") -> None:
    """``a`` and ``b`` are the same AST: same node types and fields, spans too."""
    assert type(a) is type(b), f"{where}: {type(a).__name__} != {type(b).__name__}"
    if isinstance(a, ast.Span) or not (dataclasses.is_dataclass(a) or isinstance(a, (tuple, list))):
        assert a == b, f"{where}: {a!r} != {b!r}"
    elif dataclasses.is_dataclass(a):
        for f in dataclasses.fields(a):
            same(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    else:
        assert len(a) == len(b), f"{where}: {len(a)} != {len(b)} items"
        for k, (x, y) in enumerate(zip(a, b)):
            same(x, y, f"{where}[{k}]")


def embedded_models() -> list[str]:
    """The model texts written in the test files (string constants with a class in them) that
    parse."""
    out = []
    for py in sorted((REPO / "tests").rglob("*.py")):
        for node in pyast.walk(pyast.parse(py.read_text(encoding="utf-8"))):
            if isinstance(node, pyast.Constant) and isinstance(node.value, str) and CLASS_WORDS.search(node.value):
                text = textwrap.dedent(node.value).lstrip("\n").removeprefix("\ufeff")
                try:
                    parse(text, "T.mdl")
                except MdlError:
                    continue
                out.append(text)
    return out


def model_files() -> list[Path]:
    return shipped() + sorted((REPO / "tests").rglob("*.mdl"))


def test_there_are_models_to_compare():
    assert len(model_files()) >= 40 and len(embedded_models()) >= 60


def test_shipped_and_test_model_files(lark):
    for path in model_files():
        text = path.read_text(encoding="utf-8")
        same(parse(text, str(path)), lark_ast(lark, text, str(path)), str(path))


def test_models_written_in_the_tests(lark):
    for k, text in enumerate(embedded_models()):
        same(parse(text, "T.mdl"), lark_ast(lark, text, "T.mdl"), f"embedded model {k}:\n{text}")


@pytest.mark.parametrize("text", [
    "1 + x*2", "-x^2 + 0.5e3*y", "if a > b then 1 elseif c then 2 else 3", "f(x, 2, y=2, z={1, 2})",
    "der(x) - initial()", "a.b[1, :].c", "not a and b or c <> d", "'quoted name' + \"s\\\"tring\"", "(((a)))",
    "x .* y ./ z .^ 2 .- w", "x[end - 1, 2:end] + y[end]", "{i^2 for i in 1:n}", "[1, 2; 3, 4] * [a; b]",
    "sum(a[i]*b[j] for i in 1:3, j in 1:2)", "(a, , b)", "1:2:10", "initial() and x", "{{1, 2}, {3, 4}}"])
def test_expressions(lark, text):
    same(parse_expression(text, "E"), lark_ast(lark, text, "E", start="expression"), text)


EVERY_CONSTRUCT = """
within;
package P "every construct of the language reference"
  import Modelica.Units.SI.{Voltage, Current};
  import SI = Modelica.Units.SI;
  import Modelica.Constants.*;
  type E = enumeration(a "first", b, c) "an enumeration";
  connector RealInput = input Real "in" annotation(x = 1);
  type Vec3 = Real[3](each unit = "m");
  replaceable model M = N constrainedby Q "r";
  encapsulated partial model N
    parameter E e = E.a;
    final parameter Real k = 2;
    replaceable Real x[3] constrainedby Real "desc";
    redeclare final Real y;
    inner Real z if false;
    outer Real w;
    Real a, b;
  equation
    for i in 1:3, j in 1:2 loop
      x[i] = x[end] + y*i;
      connect(p[i].n, q[j]);
    end for;
    assert(x[1] > 0, "x positive");
    (a, , b) = f(x);
  initial equation
    x[1] = 0;
  equation
    y = if initial() then 1 else 2;
  algorithm
    for i in 1:3 loop
      (a, b) := f(x[i]);
      while a < 1 loop
        a := a + 1;
        if a > 2 then
          break;
        end if;
      end while;
    end for;
    assert(a > 0, "a");
    return;
  end N;
  pure function f "f"
    input Real u[:];
    output Real y;
  external "C" y = g(u) annotation(Library = "m");
  end f;
  impure function h
    input Real u;
    output Real y;
  algorithm
    y := u;
    annotation(inverse(u = h(y)), derivative = dh, smoothOrder = 1, Inline = true);
  end h;
  model Q
    extends N(redeclare model M = N, redeclare Real x[3], each k = 1, redeclare replaceable Real y);
    Real m[2, 2] = [1, 2; 3, 4];
  end Q;
  model R
    extends Q;
    class extends M "improved"
    end M;
  end R;
  operator record C
  end C;
  expandable connector Bus
  end Bus;
end P;
"""


def test_every_construct(lark):
    """The example of every construct of the language reference parses the same both ways."""
    same(parse(EVERY_CONSTRUCT, "P.mdl"), lark_ast(lark, EVERY_CONSTRUCT, "P.mdl"))


def test_the_grammar_has_no_conflicts():
    """grammar.lark is LALR(1) as written: lark resolves no shift/reduce conflict by shifting."""
    import logging

    from lark import logger

    records: list[str] = []
    handler = logging.Handler()
    handler.emit = lambda record: records.append(record.getMessage())
    logger.addHandler(handler)
    level = logger.level
    logger.setLevel(logging.DEBUG)
    try:
        Lark(GRAMMAR_FILE.read_text(encoding="utf-8"), parser="lalr", lexer="contextual",
             start=["start", "expression"], debug=True)
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)
    assert not [r for r in records if "conflict" in r.lower()]


def test_keywords_are_whole_words(lark):
    """A name that begins with a keyword is a name ('inputs', 'endx', 'der_x', 'iff', 'format')."""
    text = textwrap.dedent("""
        model A
          Real inputs, endx, der_x, iff, format, modelica;
        equation
          endx = if iff > inputs then der_x else format + modelica;
        end A;
        """).lstrip()
    tree = parse(text, "A.mdl")
    assert [c.name for c in tree.classes[0].components] == ["inputs", "endx", "der_x", "iff", "format", "modelica"]
    same(tree, lark_ast(lark, text, "A.mdl"))


def test_the_scanner_reserves_the_words_the_grammar_reserves(lark):
    grammar = GRAMMAR_FILE.read_text(encoding="utf-8")
    keywords = {str(t.pattern.value) for t in lark.terminals if t.pattern.type == "str" and t.pattern.value.isalpha()}
    assert keywords == {k for k, t in KEYWORDS.items() if t != "UNSUPPORTED"}
    (excluded,) = re.findall(r"IDENT: /\(\?!\(([a-z|]+)\)", grammar)
    assert set(excluded.split("|")) == set(KEYWORDS) and UNSUPPORTED_KEYWORDS < set(KEYWORDS)
