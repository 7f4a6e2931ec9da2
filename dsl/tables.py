"""The LALR(1) table of grammar.lark, as lark computes it, kept in ``dsl/__pycache__``.

``LalrTable`` holds, for each parser state, the terminals it shifts and the state each leads to,
the terminals on which it reduces and by which rule, and the state after each reduced rule
(the goto). ``consumed`` runs the table on a list of terminals without building anything: the
error recovery asks it which repairs let the input parse.
"""
from __future__ import annotations

import hashlib
import marshal
import os
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import NamedTuple

GRAMMAR_FILE = Path(__file__).with_name("grammar.lark")
START_RULES = ("start", "expression")

#: what a reduction does with its children: passes its only child through (a ``?rule`` of one
#: symbol, such as a precedence level), splices them into its parent (a helper rule ``_x`` or
#: lark's ``__x_star_N``), builds a node, or builds one unless it has one child (a ``?rule``)
PASS, SPLICE, BUILD, BUILD_OR_PASS = range(4)
#: the version of the cached table's layout (a new one is built when it changes)
_TABLE_FORMAT = 2


class Rule(NamedTuple):
    """One expansion of a grammar rule, as the parser reduces it."""

    size: int                      # symbols on its right-hand side
    name: str                      # the rule (nonterminal) it reduces to
    callback: str                  # the builder's function for it: the alias, else the rule's name
    keep: tuple[int, ...] | None   # indices of the children kept (None: all, none of them spliced)
    kind: int                      # PASS, SPLICE, BUILD or BUILD_OR_PASS


@dataclass(eq=True)
class LalrTable:
    """The LALR(1) table: ``shifts[state][terminal]`` is the next state, ``reductions[state]
    [terminal]`` the rule reduced, ``gotos[state][rule]`` the state after a reduction to that
    rule; ``start_states`` and ``end_states`` by start rule."""

    shifts: dict[int, dict[str, int]]
    reductions: dict[int, dict[str, Rule]]
    gotos: dict[int, dict[str, int]]
    start_states: dict[str, int]
    end_states: dict[str, int]

    def consumed(self, states: list[int], types, end_state: int) -> int:
        """How many of the terminals ``types`` the parser in ``states`` can take (simulated);
        ``len(types)`` also when the input is accepted on the way."""
        stack = list(states)
        shifts, reductions, gotos = self.shifts, self.reductions, self.gotos
        for n, t in enumerate(types):
            rule = reductions[stack[-1]].get(t)
            while rule is not None:
                if rule.size:
                    del stack[-rule.size:]
                goto = gotos[stack[-1]][rule.name]
                stack.append(goto)
                if goto == end_state and t == "$END":
                    return len(types)
                rule = reductions[goto].get(t)
            shift = shifts[stack[-1]].get(t)
            if shift is None:
                return n
            stack.append(shift)
        return len(types)

    def accepts(self, states: list[int], types, end_state: int) -> bool:
        """Whether the parser in ``states`` can take all the terminals ``types`` (simulated)."""
        return self.consumed(states, types, end_state) == len(types)

    def expected(self, state: int) -> set[str]:
        """The terminals the parser in ``state`` shifts or reduces on."""
        return set(self.shifts[state]) | set(self.reductions[state])


def _rule(rule) -> Rule:
    """The ``Rule`` of one of lark's rules."""
    keep = tuple(k for k, sym in enumerate(rule.expansion) if not getattr(sym, "filter_out", False))
    name = str(rule.origin.name)
    expand1 = bool(rule.options.expand1) and not rule.alias
    spliced = any(str(sym.name).startswith("_") and not sym.is_term for sym in rule.expansion)
    if name.startswith("_"):
        kind = SPLICE
    elif expand1 and len(rule.expansion) == 1 and keep == (0,):
        kind = PASS
    else:
        kind = BUILD_OR_PASS if expand1 else BUILD
    plain = keep == tuple(range(len(rule.expansion))) and not spliced
    return Rule(len(rule.expansion), name, str(rule.alias or name), None if plain else keep, kind)


def build_table(grammar: str) -> dict:
    """lark's LALR(1) analysis of ``grammar``, as plain data: the rules as tuples, the
    reductions as indices of them."""
    from lark import Lark
    from lark.parsers.lalr_analysis import Shift

    lark = Lark(grammar, parser="lalr", lexer="contextual", maybe_placeholders=False, start=list(START_RULES))
    table = lark.parser.parser.parser.parse_table
    index = {rule: k for k, rule in enumerate(lark.rules)}
    shifts: dict[int, dict] = {}
    reductions: dict[int, dict] = {}
    gotos: dict[int, dict] = {}
    for state, actions in table.states.items():
        shifts[state], reductions[state], gotos[state] = {}, {}, {}
        for symbol, (action, arg) in actions.items():
            symbol = str(symbol)
            if action is not Shift:
                reductions[state][symbol] = index[arg]
            elif symbol.isupper() or symbol == "$END":          # a terminal: shift
                shifts[state][symbol] = arg
            else:                                               # a rule: goto
                gotos[state][symbol] = arg
    return {"rules": [tuple(_rule(rule)) for rule in lark.rules], "shifts": shifts, "reductions": reductions,
            "gotos": gotos, "start_states": {str(k): v for k, v in table.start_states.items()},
            "end_states": {str(k): v for k, v in table.end_states.items()}}


def _table(data: dict) -> LalrTable:
    rules = [Rule(*rule) for rule in data["rules"]]
    reductions = {state: {t: rules[k] for t, k in acts.items()} for state, acts in data["reductions"].items()}
    return LalrTable(data["shifts"], reductions, data["gotos"], data["start_states"], data["end_states"])


def cached_table(grammar_file: Path = GRAMMAR_FILE) -> LalrTable:
    """The table of ``grammar_file``, kept in the ``__pycache__`` folder beside it (marshal, keyed
    by the grammar text and the table format) so that a new process does not redo the LALR
    analysis; without a writable cache the table is simply built."""
    grammar = grammar_file.read_bytes()
    key = hashlib.sha256(grammar + bytes([_TABLE_FORMAT])).hexdigest()[:16]
    cache = grammar_file.parent / "__pycache__" / f"grammar.{key}.lalr"
    try:
        data = marshal.loads(cache.read_bytes())
        return _table(data)
    except (OSError, ValueError, EOFError, TypeError, KeyError, IndexError):
        pass
    data = build_table(grammar.decode("utf-8"))
    try:
        cache.parent.mkdir(exist_ok=True)
        tmp = cache.with_name(f"{cache.name}.{os.getpid()}.tmp")
        tmp.write_bytes(marshal.dumps(data))
        os.replace(tmp, cache)
        for stale in cache.parent.glob("grammar.*.lalr"):   # tables of earlier grammars
            if stale != cache:
                stale.unlink()
    except OSError:
        pass
    return _table(data)


@lru_cache(maxsize=1)
def lalr_table() -> LalrTable:
    """The table of the shipped grammar.lark (made once per process)."""
    return cached_table(GRAMMAR_FILE)
