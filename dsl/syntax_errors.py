"""Turn syntax errors into messages a modeller can act on.

Raw token names (``SEMICOLON``, ``UNSIGNED_NUMBER``) never reach the user: they are described in
words ("';'", "a number"), and families of tokens are summarised ("an expression").
"""
from __future__ import annotations

import re
import sys

from .ast import Span
from .diagnostics import Diagnostic

_WORDS = {
    "IDENT": "a name", "UNSIGNED_NUMBER": "a number", "STRING": "a string", "SEMICOLON": "';'",
    "EQUAL": "'='", "LPAR": "'('", "RPAR": "')'", "COMMA": "','", "DOT": "'.'", "LSQB": "'['",
    "RSQB": "']'", "LBRACE": "'{'", "RBRACE": "'}'", "COLON": "':'", "ASSIGN": "':='",
    "REL_OP": "a comparison", "ADD_OP": "'+'", "MUL_OP": "'*' or '/'", "POW_OP": "'^'",
    "$END": "the end of the file", "END_INDEX": "'end'", "INITIAL_CALL": "'initial'",
}
_EXPRESSION_START = {"IDENT", "UNSIGNED_NUMBER", "LPAR", "LBRACE", "STRING", "TRUE", "FALSE", "DER",
                     "ADD_OP", "NOT", "IF", "INITIAL_CALL", "END_INDEX"}
_STATEMENT_START = {"IDENT", "IF", "FOR", "WHILE", "BREAK", "RETURN", "LPAR"}
_DECLARATION_START = {"PARAMETER", "CONSTANT", "INPUT", "OUTPUT", "FLOW", "DISCRETE", "STREAM", "EXTENDS",
                      "IMPORT", "REPLACEABLE", "REDECLARE", "INNER", "OUTER"}
_CLASS_KINDS = {"MODEL", "BLOCK", "CONNECTOR", "FUNCTION", "RECORD", "PACKAGE", "TYPE", "CLASS",
                "OPERATOR", "EXPANDABLE", "PARTIAL", "ENCAPSULATED"}
_CLASS_WORDS = ("model", "block", "connector", "function", "record", "package", "type", "class")
_SECTIONS = {"EQUATION", "ALGORITHM", "INITIAL", "PUBLIC", "PROTECTED"}
_OPERATORS = {"ADD_OP", "MUL_OP", "POW_OP", "REL_OP", "AND", "OR"}
#: keywords a misspelt name may have been meant as ('paramter Real x;', 'equations')
KEYWORDS_OF_ITEMS = ("parameter", "constant", "input", "output", "flow", "discrete", "equation",
                     "algorithm", "protected", "public", "initial", "extends", "import", "annotation")


def _word(name: str) -> str:
    if name in _WORDS:
        return _WORDS[name]
    if name.isupper() and name.isalpha():
        return f"'{name.lower()}'"
    return f"'{name}'"


def expected_in_words(expected: set[str]) -> str:
    """'an expression', "';' or ','", 'an equation, a section keyword or 'end'' ... for a set of
    terminal names."""
    expected = set(expected)
    expected.discard("BADCHAR")
    phrases: list[str] = []
    item = False
    if len(expected & _EXPRESSION_START) >= 4:
        expected -= _EXPRESSION_START | {"LSQB"}     # (a matrix [a, b; c, d] is an expression too)
        if "CONNECT" in expected:                   # at the start of an equation
            expected -= {"CONNECT", "FOR"}
            phrases.append("an equation")
            item = True
        else:
            phrases.append("an expression")
    elif {"IDENT", "IF"} <= expected and "ASSIGN" not in expected:   # at the start of a statement
        expected -= _STATEMENT_START
        phrases.append("a statement")
        item = True
    if len(expected & _CLASS_KINDS) >= 4:
        expected -= _CLASS_KINDS
        expected.discard("FINAL")
        phrases.insert(0, "a class definition")
    if len(expected & _DECLARATION_START) >= 4:
        expected -= _DECLARATION_START
        expected.discard("IDENT")
        expected.discard("FINAL")
        phrases.insert(0, "a declaration")
        item = True
    if item:
        expected.discard("ANNOTATION")
    if len(expected & _SECTIONS) >= 3:
        expected -= _SECTIONS
        phrases.append("a section keyword ('equation', 'algorithm', ...)")
    if len(expected & _OPERATORS) >= 3:
        expected -= _OPERATORS | {"COLON"}           # (the ':' of a range is an operator too)
        phrases.append("an operator")
    if expected & {"SEMICOLON", "COMMA", "RPAR"} and (phrases or len(expected) > 1):
        expected -= {"STRING", "ANNOTATION"}         # a description or annotation: rarely meant
    order = ["SEMICOLON", "EQUAL", "RPAR", "COMMA", "THEN", "ELSE", "ELSEIF", "EQUATION", "IDENT", "END"]
    rest = sorted(expected, key=lambda n: (order.index(n) if n in order else len(order), n))
    phrases.extend(_word(n) for n in rest)
    if len(phrases) > 7:
        phrases = phrases[:6] + ["..."]
    if not phrases:
        return "something else"
    if len(phrases) == 1:
        return phrases[0]
    return ", ".join(phrases[:-1]) + " or " + phrases[-1]


_CLOSER_OF = {"LPAR": "RPAR", "LSQB": "RSQB", "LBRACE": "RBRACE"}
_OTHER_SECTION = {
    "EQUATION": "this is an equation, among the declarations: is the keyword 'equation' missing before it?",
    "ALGORITHM": "this is an assignment, among the declarations: is the keyword 'algorithm' missing before it?",
    "PUBLIC": "this is a declaration, among the equations: declarations go before the keyword 'equation'",
}
_UNSUPPORTED: dict[str, str] = {
}


def _unsupported(word: str) -> str:
    if word in _UNSUPPORTED:
        return _UNSUPPORTED[word]
    return f"'{word}' is a Modelica keyword that the .mdl language does not support (docs/language.md)"


def _misspelt_keyword(before) -> tuple | None:
    """(token, keyword) when the item in error begins with a name that is a misspelt keyword,
    as in 'paramter Real x;' or 'inital equation'."""
    names = [t for t in before[-2:] if t.type == "IDENT"]
    if not names:
        return None
    word = names[0]
    if word is not before[-1] and before[-1].type != "IDENT":
        return None
    k = before.index(word)
    ahead = before[k - 1] if k else None                 # what comes before the misspelt word
    if ahead is not None and ahead.type not in ("SEMICOLON", "STRING", "EQUATION", "ALGORITHM", "PUBLIC",
                                                "PROTECTED") and not (
            ahead.type == "IDENT" and k >= 2 and before[k - 2].type in _CLASS_KINDS):
        return None                                      # not at the start of an item
    return _close_keyword(word, KEYWORDS_OF_ITEMS)


def _close_keyword(word, keywords) -> tuple | None:
    import difflib

    text = str(word).lower()
    if text in keywords:
        return word, text
    match = difflib.get_close_matches(text, keywords, n=1, cutoff=0.8)
    return (word, match[0]) if match else None


def _describe_token(tok) -> str:
    if tok.type == "$END":
        return "end of file"
    text = str(tok)
    if tok.type == "IDENT":
        return f"name '{text}'"
    if tok.type == "UNSUPPORTED":
        return f"'{text}'"
    if tok.type == "UNSIGNED_NUMBER":
        return f"number {text}"
    if tok.type == "STRING":
        return "string " + (text if len(text) < 30 else text[:27] + '..."')
    return f"'{text}'"


def _line_col(text: str, pos: int) -> tuple[int, int]:
    line = text.count("\n", 0, pos) + 1
    col = pos - (text.rfind("\n", 0, pos) + 1) + 1
    return line, col


def _token_span(tok, file: str) -> Span:
    return Span(file, tok.line, tok.column, tok.end_line, tok.end_column - 1)


def describe_failure(failure, file: str) -> Diagnostic:
    """A ``Diagnostic`` for a syntax error: the unexpected token ``failure.token`` where the
    parser expected ``failure.expected`` (``failure.repair`` says how the parser went on)."""
    tok = failure.token
    expected = set(failure.expected)
    expected.discard("BADCHAR")
    if tok.type != "$END" and len(expected) > 1:
        expected.discard("$END")
    if tok.type == "$END":
        return _at_end_of_file(failure, expected, file)
    if (failure.repair or "").startswith("section "):
        # the item belongs to another section; point at its first token
        return Diagnostic(_OTHER_SECTION[failure.repair[8:]], _token_span(failure.item_token, file))
    if tok.type == "BADCHAR":
        return _bad_character(tok, file)
    span = Span(file, tok.line, tok.column, tok.end_line, max(tok.column, tok.end_column - 1))
    if tok.type == "UNSUPPORTED":
        return Diagnostic(_unsupported(str(tok)), span)
    for recognise in _RECOGNISERS:
        diagnostic = recognise(failure, expected, span)
        if diagnostic is not None:
            return diagnostic
    return _unexpected(failure, expected, span)


def _at_end_of_file(failure, expected: set[str], file: str) -> Diagnostic:
    tok, previous = failure.token, failure.previous
    if previous is not None:          # point at the last character of the file's last token
        line, col = previous.end_line, previous.end_column - 1
    else:
        line, col = tok.line, tok.column
    if "END" in expected:
        name = failure.open_class or "<Name>"
        hint = f"; the class is not closed (missing 'end {name};'?)"
    elif "SEMICOLON" in expected:
        return Diagnostic("missing ';' after this (at the end of the file)", Span(file, line, col + 1, line, col + 1))
    else:
        hint = f"; expected {expected_in_words(expected)}"
    return Diagnostic("unexpected end of file" + hint, Span(file, line, col, line, col))


def _bad_character(tok, file: str) -> Diagnostic:
    ch = str(tok)[0]
    if ch.isprintable():
        message = f"unexpected character '{ch}'"
        if ch.isalpha():
            message += "; names may use only the letters a-z and A-Z, digits and '_' (or be quoted: 'name')"
    else:
        message = f"unexpected character U+{ord(ch):04X}"
    return Diagnostic(message, Span(file, tok.line, tok.column, tok.line, tok.column))


def _misspelling(failure, expected: set[str], span: Span) -> Diagnostic | None:
    """A misspelt keyword: 'paramter Real x;', 'modle A'."""
    tok = failure.token
    keyword = _misspelt_keyword(failure.before)
    if keyword is None and tok.type == "IDENT" and len(expected & _CLASS_KINDS) >= 4 and \
            failure.after and failure.after[0].type == "IDENT":          # 'modle A'
        keyword = _close_keyword(tok, _CLASS_WORDS)
    if keyword is None:
        return None
    wrong, meant = keyword
    return Diagnostic(f"unknown keyword '{wrong}' (did you mean '{meant}'?)", _token_span(wrong, span.file))


def _operator_misuse(failure, expected: set[str], span: Span) -> Diagnostic | None:
    """A chained power or comparison, a sign after an operator."""
    tok, previous = failure.token, failure.previous
    if tok.type == "POW_OP" and "POW_OP" not in expected:
        return Diagnostic("'^' cannot be chained: in Modelica a^b^c is an error; "
                          "write (a^b)^c or a^(b^c)", span)
    if tok.type == "REL_OP" and "REL_OP" not in expected and "AND" in expected:
        return Diagnostic("comparisons cannot be chained (a < b < c); combine them with 'and'", span)
    prev_char = str(previous)[-1:] if previous is not None else ""
    if tok.type == "ADD_OP" and prev_char in "*/^+-" and "ADD_OP" not in expected:
        simple = ("IDENT", "UNSIGNED_NUMBER")
        a = str(failure.before[-2]) if len(failure.before) > 1 and failure.before[-2].type in simple else "a"
        b = str(failure.after[0]) if failure.after and failure.after[0].type in simple else "b"
        op = str(previous)
        return Diagnostic(f"a sign after '{op}' must be in parentheses: write "
                          f"{a} {op} ({tok}{b}), not {a} {op} {tok}{b}", span)
    return None


def _wrong_equals(failure, expected: set[str], span: Span) -> Diagnostic | None:
    """'=' for ':=' and the other way round, 'elsif', '==' in an equation."""
    tok = failure.token
    if tok.type == "EQUAL" and "ASSIGN" in expected:
        return Diagnostic("use ':=' for assignments in an algorithm section", span)
    if tok.type == "ASSIGN" and "EQUAL" in expected:
        return Diagnostic("use '=' in equations (':=' is for algorithm sections)", span)
    if tok.type == "IDENT" and str(tok) in ("elsif", "elif", "endif", "else_if"):
        return Diagnostic(f"unknown keyword '{tok}' (did you mean 'elseif'?)", span)
    if expected == {"EQUAL"} and any(t.type == "REL_OP" and str(t) == "==" for t in failure.item):
        eq = next(t for t in failure.item if str(t) == "==")
        return Diagnostic("an equation is written with '=' ('==' is a comparison)", _token_span(eq, span.file))
    return None


def _misplaced_words(failure, expected: set[str], span: Span) -> Diagnostic | None:
    """A ';' after the class name, two description strings, 'end' without its name or 'if'."""
    tok, previous = failure.token, failure.previous
    if tok.type == "SEMICOLON" and len(failure.before) >= 2 and previous.type == "IDENT" and \
            failure.before[-2].type in _CLASS_KINDS:
        kind, name = str(failure.before[-2]), str(previous)
        return Diagnostic(f"no ';' after the class name: write '{kind} {name}' alone on its line "
                          f"(the class ends with 'end {name};')", span)
    if tok.type == "STRING" and previous is not None and previous.type == "STRING":
        return Diagnostic('two strings in a row: a description is one string, or several joined with '
                          "'+' (\"a\" + \"b\")", span)
    if previous is not None and previous.type == "END":
        if expected == {"IF"}:
            return Diagnostic("write 'end if;' to close the if statement", span)
        if "IDENT" in expected and failure.open_class:
            return Diagnostic(f"expected the class name after 'end': write 'end {failure.open_class};'", span)
    return None


_BEFORE_A_NEW_ITEM = ("END", "EQUATION", "PARAMETER", "INPUT", "OUTPUT", "CONSTANT", "ALGORITHM", "PROTECTED",
                      "PUBLIC")


def _missing_semicolon(failure, expected: set[str], span: Span) -> Diagnostic | None:
    """A ';' missing after the previous token (on an earlier line, or before a new item)."""
    tok, previous, repair = failure.token, failure.previous, failure.repair or ""
    if "SEMICOLON" not in expected or previous is None:
        return None
    pline, pcol = previous.end_line, previous.end_column - 1
    if repair == "insert SEMICOLON" and (pline < tok.line or tok.type != "IDENT") or \
            pline < tok.line and not repair.startswith("insert") or tok.type in _BEFORE_A_NEW_ITEM:
        at = Span(span.file, pline, pcol + 1, pline, pcol + 1)
        return Diagnostic(f"missing ';' after this (before {_describe_token(tok)})", at)
    return None


#: the recognisers of particular mistakes, tried in order
_RECOGNISERS = (_misspelling, _operator_misuse, _wrong_equals, _misplaced_words, _missing_semicolon)


def _unexpected(failure, expected: set[str], span: Span) -> Diagnostic:
    """'unexpected X; expected Y', with the bracket left open if that is what is wrong."""
    tok = failure.token
    notes = ()
    opener = failure.unclosed
    if opener is not None and opener.type == "LPAR" and expected != {"COMMA"} and not _opens_call(failure, opener):
        expected = expected - {"COMMA"}        # (a, b) is a list of a call's outputs, not meant here
    if opener is not None and _CLOSER_OF[opener.type] in expected and \
            tok.type not in ("IDENT", "UNSIGNED_NUMBER", "STRING"):     # (not: a ',' or operator missing)
        notes = (f"(the '{opener}' at line {opener.line}, column {opener.column} is not closed)",)
    return Diagnostic(f"unexpected {_describe_token(tok)}; expected {expected_in_words(expected)}", span,
                      notes=notes)


def _opens_call(failure, opener) -> bool:
    """Whether the '(' ``opener`` of the item in error begins the arguments of a call."""
    item = failure.item
    k = next((n for n, t in enumerate(item) if t is opener), 0)
    return k > 0 and item[k - 1].type in ("IDENT", "DER", "INITIAL_CALL", "CONNECT", "ANNOTATION")


#: a string's run of plain characters: taken at once where possessive quantifiers exist (a
#: megabyte-long string without its closing quote is then gone through in one step, not one
#: character at a time), else one character at a time (no exponential backtracking)
_PLAIN = r'[^"\\]++' if sys.version_info >= (3, 11) else r'[^"\\]'
_SCAN = re.compile(r'//[^\n]*|/\*|"(?:' + _PLAIN + r'|\\.)*"|"|\'(?:[^\'\\\n]|\\.)*\'|\'|[^/"\']+|/', re.S)
#: a text the scan of ``precheck`` goes through without finding anything unterminated (atomic
#: groups: each piece is the one the scan takes there, so that '/*' cannot pass as '/' and '*');
#: Python 3.10 has no atomic groups and goes through the scan alone
_CLEAN = re.compile(r'(?>//[^\n]*|/\*.*?\*/|"(?:[^"\\]++|\\.)*+"|\'(?:[^\'\\\n]|\\.)*\'|[^/"\']+|/(?!\*))*+',
                    re.S) if sys.version_info >= (3, 11) else None


def precheck(text: str, file: str) -> list[Diagnostic]:
    """Errors the lexer would report badly: unterminated comments, strings and quoted names."""
    if _CLEAN is not None and _CLEAN.fullmatch(text):          # the common case, in one regex match
        return []
    out: list[Diagnostic] = []
    pos = 0
    n = len(text)
    multiline = None                     # the first string that runs over a line break
    while pos < n:
        m = _SCAN.match(text, pos)
        piece = m.group(0)
        if multiline is None and piece.startswith('"') and len(piece) > 1 and "\n" in piece:
            multiline = pos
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
            if multiline is not None:
                # strings may span lines, so a missing '"' pairs the quotes after it wrongly; the
                # first string that runs over a line break is the likely culprit
                line, col = _line_col(text, multiline)
                end_line, _ = _line_col(text, text.index('"', multiline + 1))
                out.append(Diagnostic(f"unterminated string: this string runs on to line {end_line}; "
                                      "is its closing '\"' missing?", Span(file, line, col, line, col)))
                return out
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
