"""The scanner: .mdl text to tokens, the terminals of grammar.lark.

``scan`` splits a text into ``Tokens``: parallel lists with one entry per token (terminal, text,
position), the last one ``$END``. Keywords are reserved words, so a name and a keyword are told
apart by their text alone; Modelica's keywords outside the .mdl language are reserved too and
scanned as ``UNSUPPORTED``. Characters that start no token become ``BADCHAR`` tokens, one for each
run of them on a line, for the parser to report.
"""
from __future__ import annotations

import re
import sys
import numpy as np

#: keyword text -> terminal of grammar.lark (``model`` -> ``MODEL``)
KEYWORDS = {kw: kw.upper() for kw in (
    "within final encapsulated partial class model record block expandable connector type package "
    "function operator end public protected initial equation algorithm import extends flow stream "
    "discrete parameter constant input output each connect if then elseif else or and not true false "
    "der annotation for in loop while break return enumeration replaceable redeclare constrainedby inner "
    "outer external pure impure when elsewhen").split()}
#: the terminals of the keywords ('end' and 'initial' have a second one, by context)
KEYWORD_TYPES = frozenset(KEYWORDS.values()) | {"END_INDEX", "INITIAL_CALL"}
_BRACKET_OR_END = frozenset(("LSQB", "RSQB", "END"))
#: Modelica keywords outside the .mdl language: reserved all the same (the files stay Modelica),
#: and reported in words when used
UNSUPPORTED_KEYWORDS: frozenset[str] = frozenset()
KEYWORDS.update((kw, "UNSUPPORTED") for kw in UNSUPPORTED_KEYWORDS)

#: operator and punctuation text -> terminal
PUNCTUATION = {
    "(": "LPAR", ")": "RPAR", "[": "LSQB", "]": "RSQB", "{": "LBRACE", "}": "RBRACE", ";": "SEMICOLON",
    ",": "COMMA", ".": "DOT", "=": "EQUAL", ":": "COLON", ":=": "ASSIGN",
    "<=": "REL_OP", ">=": "REL_OP", "==": "REL_OP", "<>": "REL_OP", "<": "REL_OP", ">": "REL_OP",
    "+": "ADD_OP", "-": "ADD_OP", ".+": "ADD_OP", ".-": "ADD_OP",
    "*": "MUL_OP", "/": "MUL_OP", ".*": "MUL_OP", "./": "MUL_OP", "^": "POW_OP", ".^": "POW_OP"}

# One match per token: the blanks, line breaks and comments before it (group 1) and the token
# (group 2: a name or quoted name, a number, an operator or punctuation, a string, a run of
# characters no token starts with (nor a digit, as ``\d`` starts a number) and blanks between
# them (a megabyte of them is one token), a lone quote, or the end of the text). As in
# grammar.lark, a quoted name stays on its line and a string need not. ``P`` marks where a
# quantifier may be possessive (no piece can match a shorter way that lets the rest match,
# so the possessive form matches the same), ``Q`` the run of a string's plain characters, taken at
# once where possessive quantifiers exist (one character at a time otherwise, which cannot
# backtrack exponentially on a string without its closing quote).
TOKEN_TEMPLATE = r"""
    ((?:[ \t\f\r\n]+P|//[^\n]*P|/\*.*?\*/)*P)
    ( [A-Za-z_][A-Za-z0-9_]*P|'(?:[^'\\\r\n]|\\[^\n])+P'
    | (?:\d+P(?:\.\d*P)?|\.\d+P)(?:[eE][+-]?\d+P)?
    | :=|<=|>=|==|<>|\.[-+*/^]|[-+*/^()\[\]{};,.=:<>]
    | "(?:[^"\\]Q|\\.)*P"
    | (?:(?!\d)[^ \t\f\r\nA-Za-z_'".:;,()\[\]{}=<>+\-*/^])+P
      (?:[ \t\f\r]+P(?:(?!\d)[^ \t\f\r\nA-Za-z_'".:;,()\[\]{}=<>+\-*/^])+P)*P
    | [^ \t\f\r\n]
    | \Z )"""
_POSSESSIVE = sys.version_info >= (3, 11)
TOKEN_RE = re.compile(TOKEN_TEMPLATE.replace("P", "+" if _POSSESSIVE else "")
                      .replace("Q", "++" if _POSSESSIVE else ""), re.S | re.X)
_BLANKS = re.compile(r"[ \t\f\r]*")
_LINE_BREAK = re.compile("\n")
#: the terminal of a token text: keywords and punctuation by their text, the end by '', a lone
#: quote is a bad character (``_FIRST_CHAR`` would make it a string or a name)
_TOKEN_TYPES = {**KEYWORDS, **PUNCTUATION, "": "$END", '"': "BADCHAR", "'": "BADCHAR"}
#: the terminal of any other token, by its first character (else BADCHAR)
_FIRST_CHAR = {**dict.fromkeys("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz_'", "IDENT"),
               **dict.fromkeys("0123456789.", "UNSIGNED_NUMBER"), '"': "STRING"}


class _TokenTypes(dict):
    """Token text -> terminal (``_TOKEN_TYPES``), the others found by ``_FIRST_CHAR`` once per
    text. A number may begin with any decimal digit, as ``\\d`` in the pattern (and in
    grammar.lark) matches them all."""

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


class VirtualTok(Tok):
    """A token the error recovery inserted; it produces no diagnostics of its own."""

    __slots__ = ()


def make_token(cls: type, text: str, type_: str, line: int, column: int, end_line: int, end_column: int,
               start_pos: int) -> Tok:
    """A ``Tok`` (or ``VirtualTok``) of the given text, terminal and position."""
    tok = str.__new__(cls, text)
    tok.type, tok.line, tok.column, tok.end_line, tok.end_column, tok.start_pos = \
        type_, line, column, end_line, end_column, start_pos
    return tok


class Tokens:
    """The tokens of a text as parallel lists, one entry per token, the last one ``$END``: each
    token's ``types`` (terminal), ``texts`` (a ``VirtualTok`` for one the error recovery
    inserted), ``lines`` and ``columns`` (of its first character, from 1), ``end_lines`` and
    ``last_columns`` (of its last character) and ``starts`` (offset in the text).

    The parser refers to a token by its index. ``tokens[i]`` is the token as a ``Tok``, made once;
    ``insert`` and item assignment (error recovery's repairs) change every list alike.
    """

    __slots__ = ("types", "texts", "lines", "columns", "end_lines", "last_columns", "starts", "_toks")
    _COLUMNS = __slots__[:-1]

    def __init__(self, types, texts, lines, columns, end_lines, last_columns, starts) -> None:
        self.types, self.texts, self.lines, self.columns = types, texts, lines, columns
        self.end_lines, self.last_columns, self.starts = end_lines, last_columns, starts
        self._toks: dict[int, Tok] = {}

    def __len__(self) -> int:
        return len(self.types)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self.types)))]
        tok = self._toks.get(i)
        if tok is None:
            tok = self._toks[i] = make_token(Tok, self.texts[i], self.types[i], self.lines[i], self.columns[i],
                                             self.end_lines[i], self.last_columns[i] + 1, self.starts[i])
        return tok

    def _set(self, i: int, tok: Tok, insert: bool) -> None:
        values = (tok.type, tok, tok.line, tok.column, tok.end_line, tok.end_column - 1, tok.start_pos)
        for name, value in zip(self._COLUMNS, values):
            column = getattr(self, name)
            if insert:
                column.insert(i, value)
            else:
                column[i] = value
        if insert:
            self._toks = {k + (k >= i): t for k, t in self._toks.items()}
        self._toks[i] = tok

    def __setitem__(self, i: int, tok: Tok) -> None:
        self._set(i, tok, insert=False)

    def insert(self, i: int, tok: Tok) -> None:
        self._set(i, tok, insert=True)

    def drop(self, keep: list[int]) -> None:
        """Keep only the tokens of the indices ``keep`` (in that order)."""
        for name in self._COLUMNS:
            column = getattr(self, name)
            column[:] = [column[k] for k in keep]
        self._toks = {}


def scan(text: str) -> Tokens:
    """The tokens of ``text`` (``Tokens``), ending with a ``$END`` token.

    One regex ``split`` cuts the text into what goes before each token and the token (a flat
    list of strings: nothing between two matches, then the two groups of a match, no tuple per
    token); the types come from the token texts, the offsets from their lengths and the lines and
    columns from the line breaks' offsets.
    """
    pieces = TOKEN_RE.split(text)
    before, texts = pieces[1::3], pieces[2::3]
    del pieces
    if len(texts) > 1 and not texts[-2]:          # the end, matched after the last blanks and again
        del before[-1], texts[-1]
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
    _contextual_keywords(types)
    tokens = Tokens(types, texts, lines, columns, end_lines, last_columns, starts.tolist())
    if "BADCHAR" in types:
        _join_bad_characters(tokens, before)
    return tokens


def _contextual_keywords(types: list[str]) -> None:
    """Retype the keywords whose terminal depends on what is around them, as grammar.lark says:
    'end' inside '[ ]' is ``END_INDEX`` (the last index of a dimension), 'initial' before '(' is
    ``INITIAL_CALL`` (the operator initial(), not the keyword of an initial section)."""
    if "INITIAL" in types:
        for k in [k for k, type_ in enumerate(types) if type_ == "INITIAL"]:
            if types[k + 1] == "LPAR":
                types[k] = "INITIAL_CALL"
    if "END" not in types or "LSQB" not in types:
        return
    brackets = 0                                  # how many '[' are open
    for k in [k for k, type_ in enumerate(types) if type_ in _BRACKET_OR_END]:
        type_ = types[k]
        if type_ == "LSQB":
            brackets += 1
        elif type_ == "RSQB":
            brackets = max(brackets - 1, 0)
        elif brackets:
            types[k] = "END_INDEX"


def _join_bad_characters(tokens: Tokens, before: list[str]) -> None:
    """Make each run of BADCHAR tokens with only blanks between them one token (the parts of a
    run are joined once at its end: linear in the length of the run)."""
    keep = []
    previous = -1                                 # the BADCHAR token a run begins with, if any
    parts: list[str] = []
    for k, type_ in enumerate(tokens.types):
        if type_ == "BADCHAR" and previous >= 0 and _BLANKS.fullmatch(before[k]):
            parts += (before[k], tokens.texts[k])
            tokens.end_lines[previous] = tokens.end_lines[k]
            continue
        if len(parts) > 1:
            tokens.texts[previous] = "".join(parts)
        previous, parts = (k, [tokens.texts[k]]) if type_ == "BADCHAR" else (-1, [])
        if type_ == "BADCHAR":            # a run is placed at its first character
            tokens.last_columns[k] = tokens.columns[k]
        keep.append(k)
    if len(parts) > 1:
        tokens.texts[previous] = "".join(parts)
    if len(keep) < len(tokens.types):
        tokens.drop(keep)


def tokenize(text: str) -> list[Tok]:
    """The tokens of ``text`` as ``Tok`` objects, ending with a ``$END`` token."""
    tokens = scan(text)
    return [tokens[k] for k in range(len(tokens))]
