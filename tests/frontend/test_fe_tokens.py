"""The scanner (``mdlsim.dsl.scanner.scan``): every token's text, terminal and position against references
computed from the text directly (``str.count``, ``rfind``, and the terminals' regexes as lark
compiles them from grammar.lark), on random and mutated text."""
from __future__ import annotations

import re
import sys

from hypothesis import given, settings
from hypothesis import strategies as st
from lark import Lark

from mdlsim.dsl.scanner import KEYWORDS, PUNCTUATION, TOKEN_RE, TOKEN_TEMPLATE, scan, tokenize
from mdlsim.dsl.tables import GRAMMAR_FILE

from .test_fe_fuzz import JUNK, SEEDS, VOCABULARY

SKIPPED = re.compile(r"(?:[ \t\f\r\n]|//[^\n]*|/\*.*?\*/)*", re.S)       # blanks and comments
BLANKS = re.compile(r"[ \t\f\r]*")
TERMINALS = {t.name: re.compile(t.pattern.to_regexp())
             for t in Lark(GRAMMAR_FILE.read_text(encoding="utf-8"), parser="lalr").terminals}
CLASSES = [(name, TERMINALS[name]) for name in ("IDENT", "UNSIGNED_NUMBER", "STRING")]


def line_column(text: str, offset: int) -> tuple[int, int]:
    return text.count("\n", 0, offset) + 1, offset - text.rfind("\n", 0, offset)


#: the terminals a keyword gets by its context ('end' inside [ ], 'initial' before '('), and the keyword's own
_CONTEXTUAL = {"END_INDEX": "END", "INITIAL_CALL": "INITIAL"}


def expected_type(token: str) -> str:
    if token in PUNCTUATION:
        return PUNCTUATION[token]
    if token in KEYWORDS:               # the language's keywords and Modelica's others
        return KEYWORDS[token]
    for name, pattern in CLASSES:
        if pattern.fullmatch(token):
            return name
    return "BADCHAR"


def check_tokens(text: str) -> None:
    tokens = tokenize(text)
    assert tokens[-1].type == "$END" and str(tokens[-1]) == ""
    end = 0
    for tok in tokens:
        start = tok.start_pos
        gap = text[end:start]
        assert SKIPPED.fullmatch(gap), (gap, tok)
        assert text[start:start + len(tok)] == tok
        assert (tok.line, tok.column) == line_column(text, start)
        if tok.type == "$END":
            assert start == len(text) and (tok.end_line, tok.end_column) == (tok.line, tok.column)
            break
        last = start + len(tok) - 1
        if tok.type == "BADCHAR":
            # one token for a run of them on a line, placed at its first character
            assert all(expected_type(c) == "BADCHAR" or c in " \t\f\r" for c in str(tok))
            assert tok.end_line == tok.line and tok.end_column == tok.column + 1
        else:
            assert _CONTEXTUAL.get(tok.type, tok.type) == expected_type(str(tok)), tok
            assert (tok.end_line, tok.end_column - 1) == line_column(text, last)
        end = start + len(tok)
    for a, b in zip(tokens, tokens[1:]):     # runs are joined: no two BADCHARs with only blanks between
        if a.type == b.type == "BADCHAR":
            assert not BLANKS.fullmatch(text[a.start_pos + len(a):b.start_pos])


def mutate(text: str, edits: list[tuple[float, str]]) -> str:
    for where, junk in edits:
        k = int(where * len(text))
        text = text[:k] + junk + text[k:]
    return text


@settings(max_examples=300, deadline=None)
@given(st.one_of(st.lists(st.sampled_from(VOCABULARY + JUNK), max_size=80).map("".join),
                 st.text(max_size=200),
                 st.builds(mutate, st.sampled_from(SEEDS),
                           st.lists(st.tuples(st.floats(0, 1), st.sampled_from(JUNK + VOCABULARY)), max_size=6))))
def test_tokens_against_the_text(text):
    check_tokens(text)


def test_the_shipped_models_tokenize_against_the_text():
    for text in SEEDS:
        check_tokens(text)


def test_examples():
    text = 'model A "d"\n  Real x(start=.5e-3) /* a\nb */ "multi\nline";\n  x @ #  $ y;\r\n end A;'
    tokens = tokenize(text)
    got = [(str(t), t.type, t.line, t.column, t.end_line, t.end_column) for t in tokens]
    assert len(got) == 20
    assert got[6:9] == [("start", "IDENT", 2, 10, 2, 15), ("=", "EQUAL", 2, 15, 2, 16),
                        (".5e-3", "UNSIGNED_NUMBER", 2, 16, 2, 21)]
    assert got[10] == ('"multi\nline"', "STRING", 3, 6, 4, 6)
    assert got[12:15] == [("x", "IDENT", 5, 3, 5, 4), ("@ #  $", "BADCHAR", 5, 5, 5, 6), ("y", "IDENT", 5, 12, 5, 13)]
    assert got[16] == ("end", "END", 6, 2, 6, 5)
    assert got[-1] == ("", "$END", 6, 8, 6, 8)
    assert len(scan(text)) == len(tokens)


def test_numbers_and_quoted_names_as_grammar_lark_has_them():
    """``\\d`` matches every decimal digit, so a number may be written in other scripts' digits (as
    lark's UNSIGNED_NUMBER would take it); a quoted name may not run over a line break."""
    types = [[t.type for t in tokenize(text)][:-1] for text in ("\U0001d7ce", "1\u0663.5", "\u00b2",
                                                                   "'a\\\nb'", "'a\\'b'")]
    assert types == [["UNSIGNED_NUMBER"], ["UNSIGNED_NUMBER"], ["BADCHAR"],
                     ["BADCHAR", "IDENT", "BADCHAR", "IDENT", "BADCHAR"], ["IDENT"]]


PLAIN = re.compile(TOKEN_TEMPLATE.replace("P", "").replace("Q", ""), re.S | re.X)


def test_the_pattern_is_possessive_where_python_can():
    assert ("*+" in TOKEN_RE.pattern) == (sys.version_info >= (3, 11))


@settings(max_examples=300, deadline=None)
@given(st.one_of(st.text(max_size=200), st.lists(st.sampled_from(VOCABULARY + JUNK), max_size=80).map("".join)))
def test_the_pattern_matches_like_the_plain_one(text):
    assert TOKEN_RE.findall(text) == PLAIN.findall(text)


def test_parsing_leaves_the_collector_as_it_was():
    """parse() leaves the collector as it found it: enabled (or disabled), nothing frozen, cycles
    made before the parse still found by a collection, a program's own frozen objects frozen."""
    import gc
    import weakref

    from mdlsim.dsl.parser import parse

    class Node:
        pass

    def cycle():
        a, b = Node(), Node()
        a.other, b.other = b, a
        return weakref.ref(a)

    text = "model A\n  Real x;\nequation\n  der(x) = -x;\nend A;\n"
    assert gc.isenabled()
    dead = cycle()
    parse(text, "A.mdl")
    assert gc.isenabled() and gc.get_freeze_count() == 0
    gc.collect()
    assert dead() is None
    kept = [Node() for _ in range(10)]
    gc.freeze()
    try:
        frozen = gc.get_freeze_count()
        parse(text, "A.mdl")
        assert gc.get_freeze_count() == frozen
    finally:
        gc.unfreeze()
    gc.disable()
    try:
        parse(text, "A.mdl")
        assert not gc.isenabled()
    finally:
        gc.enable()
    assert kept


def test_the_parser_stack_grows_where_empty_entries_need_room(monkeypatch):
    """The LR stack is made with room for a few entries and grows when a push finds none: made
    with room for the start state alone, every shipped model parses to the same AST."""
    import mdlsim.dsl.lr as lr
    from mdlsim.dsl.parser import parse

    for text in SEEDS:
        expected = parse(text, "M.mdl")
        monkeypatch.setattr(lr, "STACK_SIZE", 1)
        assert parse(text, "M.mdl") == expected
        monkeypatch.setattr(lr, "STACK_SIZE", 256)
