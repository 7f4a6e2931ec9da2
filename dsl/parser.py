"""Parse .mdl text into the typed AST of ``mdlsim.dsl.ast``.

``parse(text, file)`` returns a ``StoredDefinition`` or raises ``MdlError`` with every syntax
error it could find, each phrased in a modeller's words with what was expected at that place.
The work is done by the modules beside this one: ``scanner`` (text to tokens), ``tables`` (the
LALR table of grammar.lark, from lark), ``lr`` (the driver), ``recovery`` (going on after an
error), ``builder`` (the AST nodes) and ``syntax_errors`` (the messages).
"""
from __future__ import annotations

import bisect
from dataclasses import replace
from pathlib import Path

from . import ast
from .ast import Span
from .builder import AstBuilder
from .diagnostics import SOURCES, Diagnostic, MdlError
from .lr import lr_parse
from .recovery import MAX_ERRORS, ParseFailure
from .scanner import scan, tokenize
from .syntax_errors import describe_failure, precheck

__all__ = ["parse", "parse_expression", "parse_file", "scan", "tokenize"]


def parse(text: str, file: str = "<input>", start: str = "start"):
    """Parse the text of one .mdl file; raise ``MdlError`` listing every syntax error found."""
    if text.startswith("\ufeff"):        # a byte order mark, as some editors write
        text = text[1:]
    if len(text) > MAX_FILE_BYTES:      # (its lines and columns then fit a packed span)
        raise MdlError(Diagnostic(f"the text has {len(text) / 2**20:.1f} million characters, more than the "
                                  f"{MAX_FILE_BYTES >> 20} MB a .mdl file may have", file=file))
    SOURCES.add(file, text)
    tokens = scan(text)
    # an unterminated comment leaves its '/*', an unterminated string or quoted name a lone quote,
    # which is a bad character: else there is nothing for ``precheck`` to find
    if "BADCHAR" in tokens.types or "/*" in text:
        unterminated = precheck(text, file)
        if unterminated:
            raise MdlError(unterminated)
    builder = AstBuilder(tokens, file)
    failures: list[ParseFailure] = []
    tree = lr_parse(tokens, start, builder, failures)
    diagnostics = _with_syntax_errors(builder.diagnostics, failures, file) if failures else builder.diagnostics
    if diagnostics:
        raise MdlError(diagnostics)
    if len(tokens) > MAX_DEPTH:          # (a tree is never deeper than its text has tokens)
        _check_depth(tree, tokens, file)
    return tree


#: the deepest nesting of a model's syntax tree the compiler takes (a sum of n terms is n levels
#: deep); its passes run with the stack this needs (mdlsim.compiler.deep)
MAX_DEPTH = 20_000


#: a subtree is at most this many levels deep per token of its text, plus DEPTH_SLACK (the
#: syntax trees of every shipped and test model, and of deep sums, negations, parentheses, calls,
#: modifiers, arrays and if-expressions, keep under 1 level per token)
LEVELS_PER_TOKEN = 2
DEPTH_SLACK = 8
_COLUMN_MASK = ast.POSITION_LIMIT - 1


def _check_depth(tree, tokens, file: str) -> None:
    """Refuse a tree nested deeper than MAX_DEPTH, at the place it gets too deep (an iterative
    walk). A subtree whose text has too few tokens to reach MAX_DEPTH is not walked, so that a
    long file of ordinary equations costs a walk of its classes, not of every node."""
    stack = [(tree, 1, None)]
    while stack:
        node, depth, place = stack.pop()
        own = getattr(node, "_span", None)             # (a packed span, or a Span)
        first, last = ast.span_keys(own) if own is not None else (0, 0)
        if first >> ast.POSITION_BITS:                 # a place in the file (line > 0)
            place = own                                # the innermost node with a place
            room = (MAX_DEPTH - depth - DEPTH_SLACK) // LEVELS_PER_TOKEN
            if bisect.bisect_right(tokens.lines, last >> ast.POSITION_BITS) - \
                    bisect.bisect_left(tokens.lines, first >> ast.POSITION_BITS) <= room:
                continue                               # (the tokens of its lines are few enough)
            if _tokens_within(tokens, first, last) <= room:
                continue
        if depth > MAX_DEPTH:
            span = ast.unpack_span(place) if type(place) is int else place
            raise MdlError(Diagnostic(f"the expression is nested more than {MAX_DEPTH} levels deep (a sum or "
                                      "product of that many terms, or as many parentheses), more than the "
                                      "compiler takes: split it into parts", span, file=file))
        stack.extend((child, depth + 1, place) for child in _children(node))


def _tokens_within(tokens, first: int, last: int) -> int:
    """How many tokens begin from the packed position ``first`` to ``last`` (inclusive): those on
    the lines between, and on the first and last line those from and up to the columns (the
    tokens are in order of their lines, and of their columns on a line)."""
    lines, columns = tokens.lines, tokens.columns
    first_line, first_column = first >> ast.POSITION_BITS, first & _COLUMN_MASK
    last_line, last_column = last >> ast.POSITION_BITS, last & _COLUMN_MASK
    begin = bisect.bisect_left(lines, first_line)
    begin = bisect.bisect_left(columns, first_column, begin, bisect.bisect_right(lines, first_line, begin))
    end = bisect.bisect_right(lines, last_line, begin)
    return bisect.bisect_right(columns, last_column, bisect.bisect_left(lines, last_line, begin, end), end) - begin


def _children(node):
    """The nodes, tuples and lists among the fields of a node (the items of a tuple or list); the
    span fields are read as stored, not made into ``Span`` objects."""
    if isinstance(node, (list, tuple)):
        values = node
    elif hasattr(type(node), "__dataclass_fields__"):
        values = [getattr(node, slot) for slot in type(node).__slots__]
    else:
        return
    for value in values:
        if isinstance(value, (list, tuple)) and not isinstance(value, Span) or hasattr(value, "__dataclass_fields__"):
            yield value


def _with_syntax_errors(found: list[Diagnostic], failures: list[ParseFailure], file: str) -> list[Diagnostic]:
    """The syntax errors of ``failures`` and the problems ``found`` while building the AST, in
    source order; those found in a node that holds a syntax error were found in repaired input
    and are dropped."""
    syntax = [describe_failure(f, file) for f in failures]
    if len(failures) >= MAX_ERRORS:
        last = syntax[-1]
        syntax[-1] = replace(last, notes=last.notes + (f"(stopped after {MAX_ERRORS} errors; the rest of "
                                                       "the file was not checked)",))
    at = [(f.token.line, f.token.column) for f in failures]
    kept = [d for d in found if d.span is None or not any(
        (d.span.line, d.span.column) <= p <= (d.span.end_line, d.span.end_column) for p in at)]
    return sorted(syntax + kept, key=lambda d: (d.span.line, d.span.column) if d.span else (0, 0))


#: the largest .mdl file read (the largest shipped one has a few kilobytes; a larger file is
#: refused before it is read, its tokens would take gigabytes)
MAX_FILE_BYTES = 8 << 20


def parse_file(path: str | Path) -> ast.StoredDefinition:
    """Parse one .mdl file (UTF-8, at most MAX_FILE_BYTES)."""
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise MdlError(Diagnostic(f"the file has {size / 2**20:.1f} MB, more than the {MAX_FILE_BYTES >> 20} MB "
                                      "a .mdl file may have", file=str(path)))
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
