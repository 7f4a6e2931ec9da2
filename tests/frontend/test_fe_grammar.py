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
    "x .* y ./ z .^ 2 .- w"])
def test_expressions(lark, text):
    same(parse_expression(text, "E"), lark_ast(lark, text, "E", start="expression"), text)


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
