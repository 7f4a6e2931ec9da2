"""Error recovery: record a syntax error and repair the input so that parsing goes on.

At a token the table has no action for, ``recover`` tries, in order, each accepted only if the
tokens after it then parse: to put the unfinished item in the section it belongs to (a missing
``equation``); to insert one token (a missing ';' or ')'), delete the offending one (a stray
')') or replace it (':=' for '='); else to skip to the next ';', section keyword or 'end Name;'
and drop the unfinished item. So several errors in one file are all reported, without cascades.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from .builder import ClassPrefix
from .scanner import KEYWORD_TYPES, PUNCTUATION, Tok, Tokens, VirtualTok, make_token
from .tables import LalrTable

#: rules that begin a new item (declaration, equation, statement, class): recovery resumes in a
#: state that expects one of them
ITEM_RULES = ("element_item", "equation_item", "statement_item", "top_class")
#: terminals the recovery tries to insert, most plausible first
_INSERT_ORDER = ("SEMICOLON", "RPAR", "RSQB", "RBRACE", "COMMA", "IDENT", "UNSIGNED_NUMBER", "MUL_OP",
                 "ADD_OP", "EQUAL", "THEN", "IF", "END", "ELSE")
_OPERATORS = ("REL_OP", "ADD_OP", "MUL_OP", "POW_OP")
#: terminals a repair never inserts: words that begin a construct of their own, rarely left out
#: (an 'external' clause or a 'break' would make a stray ';' parse)
_NEVER_INSERTED = frozenset(("$END", "BADCHAR", "EXTERNAL", "PURE", "IMPURE", "INNER", "OUTER", "REDECLARE",
                             "REPLACEABLE", "CONSTRAINEDBY", "BREAK", "RETURN", "END_INDEX"))
#: the text of a token the recovery inserts
_VIRTUAL_TEXT = {"IDENT": "_", "UNSIGNED_NUMBER": "0", "STRING": '""', "REL_OP": "<", "ADD_OP": "+",
                 "MUL_OP": "*", "POW_OP": "^", **{v: k for k, v in PUNCTUATION.items() if v not in _OPERATORS}}
_CLOSERS = ("SEMICOLON", "RPAR", "RSQB", "RBRACE")
_OPENERS = {"LPAR": "RPAR", "LSQB": "RSQB", "LBRACE": "RBRACE"}
_CLOSING = {v: k for k, v in _OPENERS.items()}
_SECTION_TYPES = frozenset(("EQUATION", "ALGORITHM", "PUBLIC", "PROTECTED", "INITIAL", "END"))
#: how many tokens after a repair must parse for the repair to be taken (fewer up to a ';')
_CHECK_TOKENS = 12
#: how many tokens after an error the recovery looks through for a place to resume
_RESUME_LIMIT = 400
#: a closer inserted is taken, when no repair lets all the tokens checked parse, if this many do
_ENOUGH_AFTER_CLOSER = 3
MAX_ERRORS = 20


@dataclass
class ParseFailure:
    """A syntax error: ``token`` came where the parser expected one of ``expected``."""

    token: Tok
    expected: set[str]
    before: list[Tok]                  # the tokens just before it, nearest last
    after: list[Tok]                   # the token after it (none at the end)
    item: list[Tok]                    # the unfinished item (declaration, equation, ...) it ends
    open_class: str | None             # the innermost class the parser was in
    repair: str = ""                   # how the parser went on: 'insert SEMICOLON', 'skip', ...
    resume: int = 0                    # index of the token it went on with
    item_token: Tok | None = None      # the first token of the item put in another section
    unclosed: Tok | None = field(init=False)      # the innermost '(', '[' or '{' left open in the item

    def __post_init__(self) -> None:
        self.unclosed = _unclosed(self.item)

    @property
    def previous(self) -> Tok | None:
        """The token before the one in error."""
        return self.before[-1] if self.before else None


@dataclass
class Stack:
    """The parser's stack at an error: ``states[k]`` is the state of entry ``k`` (0 the start),
    ``values[k - 1]`` its value and ``firsts[k - 1]`` the index of its first token."""

    states: list[int]
    values: list
    firsts: list[int]

    def cut(self, depth: int) -> None:
        """Drop the entries above ``depth``."""
        del self.states[depth + 1:], self.values[depth:], self.firsts[depth:]


@dataclass
class _Context:
    """What the repairs of one error look at."""

    table: LalrTable
    tokens: Tokens
    i: int                  # the index of the token in error
    stack: Stack
    end_state: int
    failure: ParseFailure
    repeated: bool          # an earlier repair did not get past this token
    depths: list[int]       # the stack depths where an item may begin, innermost first
    open_class: tuple[str, str] | None      # (name, kind) of the innermost class the parser is in


def recover(table: LalrTable, tokens: Tokens, i: int, stack: Stack, failures: list[ParseFailure],
            end_state: int) -> bool:
    """Record the syntax error at ``tokens[i]`` in ``failures`` and repair the input (``tokens``
    and ``stack``) so that parsing can go on; the last failure's ``resume`` is then the index of
    the token to go on with. False means give up."""
    states = stack.states
    tok = tokens[i]
    # the state's terminals, less those only LALR's merged look-aheads admit here
    expected = {t for t in table.expected(states[-1]) if table.accepts(states, [t], end_state)}
    item_states = _item_states(table)
    depths = [d for d in range(len(states) - 1, -1, -1) if states[d] in item_states]
    item_depth = depths[0] if depths else 0
    item_start = stack.firsts[item_depth] if item_depth < len(stack.firsts) else i
    open_class = _open_class(stack.values, tokens)
    repeated = bool(failures) and failures[-1].token is tok
    if not repeated:
        failures.append(ParseFailure(tok, expected, tokens[max(0, i - 4):i], tokens[i + 1:i + 2],
                                     tokens[item_start:i], open_class[0] if open_class else None))
    if len(failures) >= MAX_ERRORS:
        return False
    context = _Context(table, tokens, i, stack, end_state, failures[-1], repeated, depths, open_class)
    return (_other_section(context, item_start) or _local_repair(context, expected)
            or _skip(context))


def _item_states(table: LalrTable) -> set[int]:
    """The states where a new item may begin."""
    return {s for s, gotos in table.gotos.items() if any(r in gotos for r in ITEM_RULES)}


def _other_section(c: _Context, item_start: int) -> bool:
    """An item of another section: an equation among the declarations ('equation' missing), an
    assignment among them ('algorithm' missing), a declaration among the equations."""
    tokens, i = c.tokens, c.i
    if not c.depths or item_start >= i or tokens.types[i] == "UNSUPPORTED" or c.repeated:
        return False
    item = tokens.types[item_start:i] + _window(tokens, i)     # through the token in error
    depth = c.depths[0]
    in_function = c.open_class is not None and c.open_class[1] == "function"
    for keyword in ("ALGORITHM" if in_function else "EQUATION", "PUBLIC"):
        if c.table.accepts(c.stack.states[:depth + 1], [keyword] + item, c.end_state):
            c.stack.cut(depth)
            tokens.insert(item_start, _virtual(keyword, tokens[item_start]))
            c.failure.repair, c.failure.resume = "section " + keyword, item_start
            c.failure.item_token = tokens[item_start + 1]
            return True
    return False


def _local_repair(c: _Context, expected: set[str]) -> bool:
    """One token inserted, deleted or replaced, each scored by how many of the following tokens
    then parse: the first that lets all of them parse (a missing closer, a stray token, another
    missing token, a wrong one), else the best insertion of a closer that lets a few parse."""
    tokens, i, states = c.tokens, c.i, c.stack.states
    tok = tokens[i]
    if tok.type == "UNSUPPORTED" or c.repeated:              # skip the whole construct
        return False
    after, rest = _window(tokens, i), _window(tokens, i + 1)
    candidates = [t for t in _INSERT_ORDER if t in expected] + sorted(expected.difference(_INSERT_ORDER))
    candidates = [t for t in candidates if t not in _NEVER_INSERTED]
    consumed = c.table.consumed
    inserts = [(consumed(states, [t] + after, c.end_state) - 1, len(after), "insert", t) for t in candidates]
    closers = [r for r in inserts if r[3] in _CLOSERS]
    repairs = closers[:]
    keyword = tok.type in KEYWORD_TYPES
    if tok.type not in ("$END", "SEMICOLON") and candidates and rest and not (keyword and len(rest) < 2):
        repairs.append((consumed(states, rest, c.end_state), len(rest), "delete", None))
    repairs += [r for r in inserts if r[3] not in _CLOSERS]
    if tok.type not in ("$END", "SEMICOLON") and candidates and rest:
        repairs += [(consumed(states, [t] + rest, c.end_state) - 1, len(rest), "replace", t) for t in candidates]
    full = [r for r in repairs if r[0] >= r[1]]
    partial = [r for r in closers if r[0] >= _ENOUGH_AFTER_CLOSER]
    best = full[0] if full else max(partial, key=lambda r: r[0], default=None)
    if best is None:
        return False
    _, _, how, t = best
    c.failure.resume = i + 1 if how == "delete" else i
    if how == "insert":
        tokens.insert(i, _virtual(t, tok))
    elif how == "replace":
        tokens[i] = _virtual(t, tok)
    c.failure.repair = f"{how} {t}" if t else how
    return True


def _skip(c: _Context) -> bool:
    """Resume after the next ';' or at the next section keyword, in a state where an item may
    begin, dropping the unfinished item."""
    for p in _resume_points(c.tokens, c.i):
        types = _window(c.tokens, p)
        for d in c.depths:
            if c.table.accepts(c.stack.states[:d + 1], types, c.end_state):
                c.stack.cut(d)
                c.failure.resume = p
                if not c.repeated:
                    c.failure.repair = "skip"
                return True
    return False


def _window(tokens: Tokens, i: int) -> list[str]:
    """The types of the tokens a repair at ``tokens[i]`` must let parse: a few, up to the next ';'."""
    out = []
    for t in tokens.types[i:i + _CHECK_TOKENS]:
        out.append(t)
        if t == "SEMICOLON":
            break
    return out


def _resume_points(tokens: Tokens, i: int):
    """Token indices where parsing may resume after an error at ``tokens[i]``."""
    n = len(tokens)
    types = tokens.types
    for p in range(i + 1, min(n, i + _RESUME_LIMIT)):
        t = types[p]
        if types[p - 1] == "SEMICOLON" or t in _SECTION_TYPES or t == "$END":
            yield p
    if i + _RESUME_LIMIT < n:
        yield n - 1


def _unclosed(tokens: list[Tok]) -> Tok | None:
    """The innermost opening bracket among ``tokens`` that is not closed in them."""
    depth = 0
    for tok in reversed(tokens):
        if tok.type in _CLOSING:
            depth += 1
        elif tok.type in _OPENERS:
            if depth == 0:
                return tok
            depth -= 1
    return None


def _virtual(ttype: str, at: Tok) -> Tok:
    """A token of terminal ``ttype`` inserted at the place of ``at``."""
    text = _VIRTUAL_TEXT.get(ttype, ttype.lower())
    return make_token(VirtualTok, text, ttype, at.line, at.column, at.line, at.column + 1, at.start_pos)


def _open_class(values: list, tokens: Tokens) -> tuple[str, str] | None:
    """(name, kind) of the innermost class whose body the parser is in (for 'missing end A;')."""
    for k in range(len(values) - 2, -1, -1):
        name = values[k + 1]
        if type(values[k]) is ClassPrefix and type(name) is int and tokens.types[name] == "IDENT":
            return str(tokens.texts[name]), values[k].kind
    return None
