"""The layout of generated code: statements wrapped at a readable width, constants written one
entry per line when they do not fit on one, and the names a piece of code uses.

A statement is broken only between tokens inside brackets, where Python joins the lines again,
so wrapping never changes what the code computes; a right-hand side with no bracket where it
needs a break is put in parentheses first.
"""
from __future__ import annotations

import io
import pprint
import re
import tokenize
from dataclasses import dataclass
from typing import NamedTuple

WIDTH = 100                               # columns of generated code
INDENT = "    "
#: the best break is at the shallowest bracket level, then (lower first): after a comma, before a
#: sum's, a comparison's or a condition's operator, before a product's, anywhere else in brackets
_PRIORITY = {",": 0, "+": 1, "-": 1, "and": 1, "or": 1, "if": 1, "else": 1, "<": 1, ">": 1, "<=": 1, ">=": 1,
             "==": 1, "!=": 1, "*": 2, "/": 2}
_OTHER = 3
_OPENERS, _CLOSERS = "([{", ")]}"
_NO_BREAK_BEFORE = (",", ".", "(", "[", ":", "**")
_NO_BREAK_AFTER = (".", "**", "=")
_LOOK_BACK = 0.5                          # a break is looked for in the last half of a full line
_SKIPPED = (tokenize.NEWLINE, tokenize.NL, tokenize.ENDMARKER, tokenize.INDENT, tokenize.DEDENT)


@dataclass(frozen=True)
class _Piece:
    text: str                   # the token and the space before it
    depth: int                  # bracket depth before the token
    priority: int | None        # how good a break before this piece is (lower: better; None: never)


def _tokens(code: str) -> list[tokenize.TokenInfo]:
    return [t for t in tokenize.generate_tokens(io.StringIO(code).readline) if t.type not in _SKIPPED]


class _Text(NamedTuple):
    """A piece of one row of code: its text, the row's tokens of it and ``base``, the column of the
    row where the text begins (a row is tokenized once, its pieces share its tokens)."""

    text: str
    tokens: list[tokenize.TokenInfo]
    base: int

    @staticmethod
    def of(text: str) -> "_Text":
        return _Text(text, _tokens(text), 0)

    def parenthesised(self) -> "_Text":
        """``(text)``: a bracket before its first column and after its last."""
        start, end = self.base - 1, self.base + len(self.text)
        opener = tokenize.TokenInfo(tokenize.OP, "(", (0, start), (0, start + 1), "")
        closer = tokenize.TokenInfo(tokenize.OP, ")", (0, end), (0, end + 1), "")
        return _Text(f"({self.text})", [opener, *self.tokens, closer], start)


def _priority(tok: tokenize.TokenInfo, previous: tokenize.TokenInfo | None) -> int | None:
    if previous is None:
        return None
    if previous.string == ",":
        return _PRIORITY[","]
    if previous.string in _OPENERS:
        return _OTHER
    if tok.string in _CLOSERS or tok.string in _NO_BREAK_BEFORE or previous.string in _NO_BREAK_AFTER:
        return None
    binary = previous.type in (tokenize.NAME, tokenize.NUMBER, tokenize.STRING) or previous.string in _CLOSERS
    return _PRIORITY[tok.string] if binary and tok.string in _PRIORITY else _OTHER


def _pieces(code: _Text) -> list[_Piece]:
    """``code`` (one line) as its tokens with the space before each, their depth and break priority."""
    pieces: list[_Piece] = []
    depth, end, previous = 0, code.base, None
    for tok in code.tokens:
        priority = _priority(tok, previous) if depth > 0 else None
        pieces.append(_Piece(code.text[end - code.base:tok.start[1] - code.base] + tok.string, depth, priority))
        depth += (tok.string in _OPENERS) - (tok.string in _CLOSERS)
        end, previous = tok.end[1], tok
    return pieces


def _next_break(pieces: list[_Piece], first: int, start: int, width: int) -> int | None:
    """The index of the first piece of the line after the one that begins with ``pieces[first]``
    at column ``start``, or None when the rest fits."""
    column, candidates, over = start + len(pieces[first].text.lstrip()), [], False
    for k in range(first + 1, len(pieces)):
        if pieces[k].priority is not None:
            if over:
                return k
            candidates.append((k, column))
        column += len(pieces[k].text)
        if column > width:
            if not candidates:
                over = True
                continue
            least = start + _LOOK_BACK * (width - start)
            window = [kc for kc in candidates if kc[1] >= least] or candidates
            return min(window, key=lambda kc: (pieces[kc[0]].depth, pieces[kc[0]].priority, -kc[0]))[0]
    return None


def _split(indent: str, head: str, code: _Text, width: int) -> list[str]:
    """``indent + head + code`` broken inside ``code``'s brackets."""
    pieces = _pieces(code)
    lines, first, start, prefix = [], 0, len(indent) + len(head), indent + head
    while first is not None:
        k = _next_break(pieces, first, start, width)
        lines.append(prefix + "".join(p.text for p in pieces[first:k]).lstrip())
        first, prefix = k, indent + INDENT
        start = len(prefix)
    return lines


def _head(code: _Text) -> tuple[str, _Text]:
    """``target = `` or ``return `` and the rest of a statement (``""`` and the statement otherwise)."""
    depth = 0
    for k, tok in enumerate(code.tokens):
        depth += (tok.string in _OPENERS) - (tok.string in _CLOSERS)
        if tok.string == "=" and depth == 0:
            end = tok.end[1] - code.base
            cut = end + (code.text[end:end + 1] == " ")
            return code.text[:cut], _Text(code.text[cut:], code.tokens[k + 1:], code.base + cut)
    if code.text.startswith("return "):
        return "return ", _Text(code.text[len("return "):], code.tokens[1:], code.base + len("return "))
    return "", code


def _code_and_comment(stripped: _Text) -> tuple[_Text, str]:
    for k, tok in enumerate(stripped.tokens):
        if tok.type == tokenize.COMMENT:
            code = stripped.text[:tok.start[1] - stripped.base].rstrip()
            return _Text(code, stripped.tokens[:k], stripped.base), tok.string
    return stripped, ""


def wrap(line: str, width: int = WIDTH, tokens: list[tokenize.TokenInfo] | None = None) -> list[str]:
    """One statement of generated code (on one line) as lines of at most ``width`` columns, where
    its tokens allow; a comment at its end goes on a line of its own before it. ``tokens``: the
    line's, when they are known (``wrap_module``)."""
    stripped = line.lstrip(" ")
    if len(line) <= width or stripped.startswith(("#", "import ", "from ")):
        return [line]
    indent = line[:len(line) - len(stripped)]
    tokens = _tokens(line) if tokens is None else tokens
    code, comment = _code_and_comment(_Text(stripped, tokens, len(indent)))
    comment_line = [indent + comment] if comment else []
    if len(indent) + len(code.text) <= width:
        return comment_line + [indent + code.text]
    head, value = _head(code)
    if head and _operator_at_top(value.tokens):
        value = value.parenthesised()      # a sum or product: break it at its own operators
    if "," in head and len(indent) + len(head) > _LOOK_BACK * width:
        head, value = "", _Text.of(f"({head[:-3]}) = {value.text}")    # many targets: a parenthesised list of them
    return comment_line + _split(indent, head, value, width)


def _operator_at_top(tokens: list[tokenize.TokenInfo]) -> bool:
    """Whether the code of ``tokens`` has an operator or a comma outside every bracket."""
    depth, previous = 0, None
    for tok in tokens:
        if depth == 0 and previous is not None and tok.string in _PRIORITY:
            return True
        depth += (tok.string in _OPENERS) - (tok.string in _CLOSERS)
        previous = tok
    return False


def _one_line_statements(text: str) -> dict[int, list[tokenize.TokenInfo]]:
    """The rows (from 1) of ``text`` that hold one whole statement each, with its tokens (a
    comment at its end too)."""
    rows: dict[int, list[tokenize.TokenInfo]] = {}
    start, row = None, []
    for tok in tokenize.generate_tokens(io.StringIO(text).readline):
        if tok.type in _SKIPPED and tok.type != tokenize.NEWLINE:
            row = row if start is not None else []        # (a row holding only a comment)
        elif tok.type == tokenize.NEWLINE:
            if start == tok.start[0]:
                rows[start] = row
            start, row = None, []
        else:
            row.append(tok)
            start = tok.start[0] if start is None and tok.type != tokenize.COMMENT else start
    return rows


def wrap_module(text: str, width: int = WIDTH) -> str:
    """Every statement of a module's ``text`` that is on one line wrapped (statements on several
    lines, such as docstrings, stay as they are); the module is tokenized once."""
    single = _one_line_statements(text)
    out = []
    for row, line in enumerate(text.split("\n"), start=1):
        out += wrap(line, width, single[row]) if row in single and len(line) > width else [line]
    return "\n".join(out)


def _entry_lines(prefix: str, value, suffix: str, width: int) -> list[str]:
    text = f"{INDENT}{prefix}{value!r}{suffix}"
    if len(text) <= width or not isinstance(value, str):
        return [text]
    chunks = pprint.pformat(value, width=width - len(INDENT) - len(prefix) - 1).splitlines()
    pad = " " * (len(INDENT) + len(prefix))
    return [f"{INDENT}{prefix}{chunks[0]}"] + [pad + c for c in chunks[1:-1]] + [pad + chunks[-1] + suffix]


def constant(name: str, value, width: int = WIDTH) -> list[str]:
    """``NAME = value`` (a literal of model data), one entry per line when it does not fit on one."""
    text = f"{name} = {value!r}"
    if len(text) <= width:
        return [text]
    if isinstance(value, dict):
        entries = [f"{k!r}: {v!r}" for k, v in value.items()]
        if all(len(INDENT) + len(e) < width for e in entries):
            return _split("", f"{name} = ", _Text.of("{" + ", ".join(entries) + "}"), width)
        body = [line for k, v in value.items() for line in _entry_lines(f"{k!r}: ", v, ",", width)]
        return [f"{name} = {{"] + body + ["}"]
    if isinstance(value, (tuple, list)):
        opener, closer = ("(", ")") if isinstance(value, tuple) else ("[", "]")
        if all(len(INDENT) + len(repr(v)) < width for v in value):
            items = ", ".join(map(repr, value)) + ("," if len(value) == 1 else "")
            return _split("", f"{name} = ", _Text.of(opener + items + closer), width)
        return [f"{name} = {opener}"] + [ln for v in value for ln in _entry_lines("", v, ",", width)] + [closer]
    text = pprint.pformat(value, width=width - len(name) - 3)
    return f"{name} = {text}".replace("\n", "\n" + " " * (len(name) + 3)).splitlines()


#: a string literal (single or double quotes, triple ones too) or a comment of generated code
_STRING_OR_COMMENT = re.compile(r"'(?:[^'\\]|\\.)*'|\"(?:[^\"\\]|\\.)*\"|#[^\n]*")
#: a Python name (a number's exponent is no name: it follows a digit)
_NAME = re.compile(r"(?<!\w)[A-Za-z_]\w*")


def identifiers(lines) -> set[str]:
    """The names that ``lines`` of code (a function body) use, strings and comments left out
    (keywords count as names, as the tokenizer has them)."""
    return set(_NAME.findall(_STRING_OR_COMMENT.sub(" ", "\n".join(lines))))
