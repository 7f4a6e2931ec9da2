"""Turn lark's parse exceptions into messages a modeller can act on.

Raw token names (``SEMICOLON``, ``UNSIGNED_NUMBER``) never reach the user: they are described in
words ("';'", "a number"), and families of tokens are summarised ("an expression").
"""
from __future__ import annotations

import re

from .ast import Span
from .diagnostics import Diagnostic

_WORDS = {
    "IDENT": "a name", "UNSIGNED_NUMBER": "a number", "STRING": "a string", "SEMICOLON": "';'",
    "EQUAL": "'='", "LPAR": "'('", "RPAR": "')'", "COMMA": "','", "DOT": "'.'", "LSQB": "'['",
    "RSQB": "']'", "LBRACE": "'{'", "RBRACE": "'}'", "COLON": "':'", "ASSIGN": "':='",
    "REL_OP": "a comparison", "ADD_OP": "'+' or '-'", "MUL_OP": "'*' or '/'", "POW_OP": "'^'",
    "$END": "the end of the file",
}
_EXPRESSION_START = {"IDENT", "UNSIGNED_NUMBER", "LPAR", "LBRACE", "STRING", "TRUE", "FALSE", "DER",
                     "ADD_OP", "NOT", "IF", "INITIAL"}
_DECLARATION_START = {"PARAMETER", "CONSTANT", "INPUT", "OUTPUT", "FLOW", "DISCRETE", "STREAM", "EXTENDS",
                      "IMPORT"}
_CLASS_KINDS = {"MODEL", "BLOCK", "CONNECTOR", "FUNCTION", "RECORD", "PACKAGE", "TYPE", "CLASS",
                "OPERATOR", "EXPANDABLE", "PARTIAL", "ENCAPSULATED"}
_OPERATORS = {"ADD_OP", "MUL_OP", "POW_OP", "REL_OP", "AND", "OR"}


def _word(name: str) -> str:
    if name in _WORDS:
        return _WORDS[name]
    if name.isupper() and name.isalpha():
        return f"'{name.lower()}'"
    return f"'{name}'"


def expected_in_words(expected: set[str]) -> str:
    """'an expression', "';' or ','", ... for a set of terminal names."""
    expected = set(expected)
    phrases: list[str] = []
    if len(expected & _EXPRESSION_START) >= 4:
        expected -= _EXPRESSION_START
        phrases.append("an expression")
    if len(expected & _CLASS_KINDS) >= 4:
        expected -= _CLASS_KINDS
        phrases.append("a class definition")
    if len(expected & _DECLARATION_START) >= 4:
        expected -= _DECLARATION_START
        expected.discard("IDENT")
        phrases.append("a declaration")
    if len(expected & _OPERATORS) >= 3:
        expected -= _OPERATORS
        phrases.append("an operator")
    order = ["SEMICOLON", "EQUAL", "RPAR", "COMMA", "END", "THEN", "ELSE", "ELSEIF", "EQUATION", "IDENT"]
    rest = sorted(expected, key=lambda n: (order.index(n) if n in order else len(order), n))
    phrases.extend(_word(n) for n in rest)
    if len(phrases) > 7:
        phrases = phrases[:6] + ["..."]
    if not phrases:
        return "something else"
    if len(phrases) == 1:
        return phrases[0]
    return ", ".join(phrases[:-1]) + " or " + phrases[-1]


def _describe_token(tok) -> str:
    if tok.type == "$END":
        return "end of file"
    text = str(tok)
    if tok.type == "IDENT":
        return f"name '{text}'"
    if tok.type == "UNSIGNED_NUMBER":
        return f"number {text}"
    if tok.type == "STRING":
        return "string " + (text if len(text) < 30 else text[:27] + '..."')
    return f"'{text}'"


def _line_col(text: str, pos: int) -> tuple[int, int]:
    line = text.count("\n", 0, pos) + 1
    col = pos - (text.rfind("\n", 0, pos) + 1) + 1
    return line, col


def _end_of_previous_token(text: str, pos: int) -> int | None:
    """Position just after the last code character before ``pos`` (skipping blanks and // comments)."""
    i = pos
    while i > 0:
        j = i - 1
        ch = text[j]
        if ch in " \t\r\n\f":
            i = j
            continue
        line_start = text.rfind("\n", 0, j) + 1
        line = text[line_start:j + 1]
        k = _comment_start(line)
        if k is not None:
            i = line_start + k
            continue
        return j + 1
    return None


def _comment_start(line: str) -> int | None:
    in_str = False
    for k, ch in enumerate(line):
        if ch == '"' and (k == 0 or line[k - 1] != "\\"):
            in_str = not in_str
        elif not in_str and line.startswith("//", k):
            return k
    return None


def describe_failure(tok, expected: set[str], text: str, file: str) -> Diagnostic:
    """A ``Diagnostic`` for an unexpected token ``tok`` where the parser expected ``expected``."""
    expected = set(expected)
    if tok.type != "$END" and len(expected) > 1:
        expected.discard("$END")

    if tok.type == "$END":
        end = _end_of_previous_token(text, len(text)) or len(text)
        line, col = _line_col(text, max(end - 1, 0))
        span = Span(file, line, col, line, col)
        if "END" in expected:
            hint = "; the class is not closed (missing 'end <Name>;'?)"
        elif "SEMICOLON" in expected:
            hint = "; expected ';'"
        else:
            hint = f"; expected {expected_in_words(expected)}"
        return Diagnostic("unexpected end of file" + hint, span)

    line, col = tok.line, tok.column
    span = Span(file, line, col, tok.end_line, max(col, tok.end_column - 1))

    prev_end = _end_of_previous_token(text, tok.start_pos)
    prev_char = text[prev_end - 1] if prev_end else ""
    if tok.type == "POW_OP" and "POW_OP" not in expected:
        return Diagnostic("'^' cannot be chained: in Modelica a^b^c is an error; "
                          "write (a^b)^c or a^(b^c)", span)
    if tok.type == "REL_OP" and "REL_OP" not in expected:
        return Diagnostic("comparisons cannot be chained (a < b < c); combine them with 'and'", span)
    if tok.type == "ADD_OP" and prev_char in "*/^" and "ADD_OP" not in expected:
        return Diagnostic(f"a sign after '{prev_char}' must be in parentheses: write "
                          f"a {prev_char} ({tok}b), not a {prev_char} {tok}b", span)
    if tok.type == "EQUAL" and "ASSIGN" in expected:
        return Diagnostic("use ':=' for assignments in an algorithm section", span)
    if tok.type == "ASSIGN" and "EQUAL" in expected:
        return Diagnostic("use '=' in equations (':=' is for algorithm sections)", span)
    if tok.type == "IDENT" and str(tok) in ("elsif", "elif", "endif", "else_if"):
        return Diagnostic(f"unknown keyword '{tok}' (did you mean 'elseif'?)", span)
    if "SEMICOLON" in expected and prev_end is not None:
        pline, pcol = _line_col(text, prev_end - 1)
        if pline < line or tok.type in ("IDENT", "END", "EQUATION", "PARAMETER", "INPUT", "OUTPUT",
                                         "CONSTANT", "ALGORITHM", "PROTECTED", "PUBLIC"):
            at = Span(file, pline, pcol + 1, pline, pcol + 1)
            return Diagnostic(f"missing ';' after this (before {_describe_token(tok)})", at)
    return Diagnostic(f"unexpected {_describe_token(tok)}; expected {expected_in_words(expected)}", span)


_SCAN = re.compile(r'//[^\n]*|/\*|"(?:[^"\\]|\\.)*"|"|\'(?:[^\'\\\n]|\\.)*\'|\'|[^/"\']+|/', re.S)


def precheck(text: str, file: str) -> list[Diagnostic]:
    """Errors the lexer would report badly: unterminated comments, strings and quoted names."""
    out: list[Diagnostic] = []
    pos = 0
    n = len(text)
    while pos < n:
        m = _SCAN.match(text, pos)
        piece = m.group(0)
        if piece == "/*":
            close = text.find("*/", pos + 2)
            if close < 0:
                line, col = _line_col(text, pos)
                out.append(Diagnostic("unterminated comment: '/*' has no matching '*/'",
                                      Span(file, line, col, line, col + 1)))
                return out
            pos = close + 2
            continue
        if piece == '"':
            line, col = _line_col(text, pos)
            out.append(Diagnostic("unterminated string: '\"' has no matching closing quote",
                                  Span(file, line, col, line, col)))
            return out
        if piece == "'":
            line, col = _line_col(text, pos)
            out.append(Diagnostic("unterminated quoted name: \"'\" has no matching closing quote on this line",
                                  Span(file, line, col, line, col)))
            return out
        pos = m.end()
    return out


def describe_lex_error(exc, text: str, file: str) -> Diagnostic:
    ch = text[exc.pos] if exc.pos < len(text) else ""
    span = Span(file, exc.line, exc.column, exc.line, exc.column)
    if ch and ch.isprintable():
        return Diagnostic(f"unexpected character '{ch}'", span)
    return Diagnostic(f"unexpected character U+{ord(ch):04X}" if ch else "unexpected end of file", span)
