"""The LR driver: runs the LALR table of grammar.lark over the tokens and builds the AST.

A token's value on the stack is its index in the ``Tokens``; a reduction calls the
``AstBuilder``'s function of its rule with the children, the index of its first token and of its
last. The table is recoded for the driver (``DriverTable``) so that the reductions that take
only the entry just pushed (the unit chains of the expression precedence levels, a number or a
plain name after its token, ...) are done with the push, in one step. On a syntax error the
driver hands its stack to the error recovery and goes on where that says.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Callable, NamedTuple

from .builder import EMPTY_VALUES, FIRST_CHILD, AstBuilder
from .recovery import ParseFailure, Stack, recover
from .scanner import Tokens
from .tables import BUILD, BUILD_OR_PASS, PASS, SPLICE, LalrTable, Rule, lalr_table

#: stack entries made at the start (the stack grows when it needs more)
STACK_SIZE = 256

#: a size-1 step of a chain: ``(builder, [value], first token, last token) -> value``
StepFunction = Callable[[AstBuilder, list, int, int], object]


class Splice(list):
    """The value of a helper rule (``_x``, ``__x_star_N``): children spliced into the parent's."""


#: the kind of a reduction of no token whose value is known beforehand (``Reduce.value``), beside
#: the kinds of ``tables``
CONSTANT = 4


class Reduce(NamedTuple):
    """A reduction as the driver runs it: the ``Rule`` with its builder function (or, of kind
    CONSTANT, its value)."""

    size: int
    rule: str
    build: Callable | None
    keep: tuple[int, ...] | None
    kind: int
    value: object = None


class Chain(NamedTuple):
    """The size-1 reductions that follow a push on a given look-ahead: the state they end in and
    the functions that turn the pushed value into the value of the last of them."""

    state: int
    steps: tuple[StepFunction, ...]


class Push(NamedTuple):
    """A shift, or the goto after a reduction: the state pushed and, by look-ahead, the ``Chain``
    that follows (None: none on any look-ahead)."""

    state: int
    follow: dict[str, Chain] | None


@dataclass(eq=False)
class DriverTable:
    """The LALR table recoded for the driver, as lists indexed by the state: ``actions[state]
    [terminal]`` is a ``Push`` (a shift) or a ``Reduce``; ``gotos[state][rule]`` a ``Push``."""

    table: LalrTable
    actions: list[dict[str, Push | Reduce]]
    gotos: list[dict[str, Push]]


def _reduce(rule: Rule) -> Reduce:
    if rule.size == 0 and rule.kind == BUILD and rule.callback in EMPTY_VALUES:
        return Reduce(0, rule.name, None, None, CONSTANT, EMPTY_VALUES[rule.callback])
    if rule.callback in FIRST_CHILD and rule.kind == BUILD and rule.keep and rule.keep[0] == 0:
        return Reduce(rule.size, rule.name, None, None, PASS)        # (its value is its first child)
    build = getattr(AstBuilder, rule.callback, None) if rule.kind in (BUILD, BUILD_OR_PASS) else None
    return Reduce(rule.size, rule.name, build, rule.keep, rule.kind)


def _passes_through(step: Reduce) -> bool:
    """Whether a size-1 reduction leaves the value as it is."""
    return step.kind == PASS or (step.kind == BUILD_OR_PASS and step.keep is None)


class _Recoder:
    """Makes the ``DriverTable`` of a ``LalrTable``."""

    def __init__(self, table: LalrTable) -> None:
        self.table = table
        self.steps = {rule: _reduce(rule) for acts in table.reductions.values() for rule in acts.values()}
        #: the distinct chains' step functions, and the distinct chains, follows and pushes: made
        #: once each and shared (the table is a few hundred objects, not tens of thousands)
        self.functions: dict[tuple, tuple[StepFunction, ...]] = {}
        self.shared: dict[tuple, object] = {}

    def driver_table(self) -> DriverTable:
        table = self.table
        n_states = max(table.shifts) + 1
        actions: list[dict] = [{} for _ in range(n_states)]
        gotos: list[dict] = [{} for _ in range(n_states)]
        for state in table.shifts:
            actions[state] = {t: self.push(state, to) for t, to in table.shifts[state].items()}
            actions[state].update((t, self.steps[rule]) for t, rule in table.reductions[state].items())
            gotos[state] = {rule: self.push(state, to) for rule, to in table.gotos[state].items()}
        return DriverTable(table, actions, gotos)

    def push(self, below: int, top: int) -> Push:
        """The push of an entry in state ``top`` on one in state ``below``, with its chains: the
        size-1 reductions of the entry on each look-ahead (their gotos are from ``below``)."""
        follow = {}
        reductions = self.table.reductions
        for t, rule in reductions[top].items():
            if rule.size != 1:
                continue
            state, chain = top, []
            while rule is not None and rule.size == 1:
                step = self.steps[rule]
                if not _passes_through(step):
                    chain.append(step)
                state = self.table.gotos[below][rule.name]
                rule = reductions[state].get(t)
            key = tuple(chain)
            if key not in self.functions:
                self.functions[key] = _step_functions(key)
            follow[t] = self._share(Chain(state, self.functions[key]))
        follow = self._share(follow, tuple(sorted(follow.items()))) if follow else None
        return self._share(Push(top, follow), (top, id(follow)))

    def _share(self, value, key=None):
        """The value made first that is equal to ``value`` (by ``key``, else by itself)."""
        return self.shared.setdefault(("key", key) if key is not None else value, value)


def _step_functions(chain: tuple[Reduce, ...]) -> tuple[StepFunction, ...]:
    """The steps of ``chain`` as functions, most of them the builder's own; a name's part and
    its reference go in one (``plain_reference``)."""
    out: list[StepFunction] = []
    for k, step in enumerate(chain):
        if step.rule == "component_reference" and k and chain[k - 1].rule == "_ref_part":
            out[-1] = AstBuilder.plain_reference
        elif step.kind == SPLICE and step.keep is None:
            out.append(_splice_step)
        elif step.keep is None:
            out.append(step.build)
        else:
            out.append(functools.partial(_kept_step, step))
    return tuple(out)


def _splice_step(builder: AstBuilder, children: list, first: int, last: int) -> Splice:
    """The value of a helper rule of one child that keeps it."""
    return Splice(children)


def _kept_step(step: Reduce, builder: AstBuilder, children: list, first: int, last: int):
    """``children``, one value, reduced by a size-1 ``step`` that keeps ``step.keep`` of it."""
    if not step.keep:
        children = []
    elif type(children[0]) is Splice:
        children = children[0]
    if step.kind == SPLICE:
        return children if type(children) is Splice else Splice(children)
    if step.kind == BUILD_OR_PASS and len(children) == 1:
        return children[0]
    return step.build(builder, children, first, last)


@functools.lru_cache(maxsize=1)
def driver_table() -> DriverTable:
    """The ``DriverTable`` of grammar.lark (made once per process)."""
    return _Recoder(lalr_table()).driver_table()


def _kept(values: list, bottom: int, keep: tuple[int, ...]) -> list:
    """The children of a reduction whose entries begin at ``bottom``: those ``keep`` names, the
    values of helper rules spliced in."""
    children: list = []
    for k in keep:
        v = values[bottom + k]
        if type(v) is Splice:
            if children:
                children.extend(v)
            else:
                children = v
        else:
            children.append(v)
    return children


def _grow(states: list, values: list, firsts: list, size: int) -> None:
    """Make the stack lists at least ``size`` long (twice as long as they were, at least)."""
    more = max(size - len(states), len(states))
    states.extend([0] * more)
    values.extend([None] * more)
    firsts.extend([0] * more)


def lr_parse(tokens: Tokens, start: str, builder: AstBuilder, failures: list[ParseFailure]) -> object:
    """The value of the start rule ``start`` for ``tokens``, built by ``builder``; syntax errors
    go to ``failures`` and parsing goes on after each (None when it gives up).

    The stack is three lists, entry ``k`` (0 the start state) at index ``k`` of each, ``top`` the
    index of the top entry, so that a reduction only moves ``top``; they grow when a push finds
    no room. ``firsts[k]`` is the index of the first token of entry ``k``; an entry ends where the
    next one begins (the top one just before the look-ahead), so an empty entry begins at the
    token after it.
    """
    driver = driver_table()
    actions, gotos = driver.actions, driver.gotos
    end_state = driver.table.end_states[start]
    types = tokens.types                # (the error recovery changes the lists in place)
    states: list[int] = [0] * STACK_SIZE
    values: list = [None] * STACK_SIZE
    firsts: list[int] = [0] * STACK_SIZE
    state = states[0] = driver.table.start_states[start]
    top = i = 0
    ttype = types[0]
    push, splice, kept = Push, Splice, _kept        # (locals: the loop runs per token and reduction)
    while True:
        try:
            action = actions[state][ttype]
        except KeyError:                # a syntax error
            top, i = _recover(driver.table, tokens, i, (states, values, firsts, top), failures, end_state)
            if top < 0:
                return None
            ttype, state = types[i], states[top]
            continue
        if type(action) is push:        # a shift
            state, follow = action
            value = first = i
            i += 1
            ttype = types[i]
        else:                           # a reduction
            size, rule, build, keep, kind, value = action
            if size:
                bottom = top - size + 1
                children = values[bottom:top + 1] if keep is None else kept(values, bottom, keep)
                first = firsts[bottom]
                top = bottom - 1
            else:
                children = []
                first = i
            if kind == BUILD or (kind == BUILD_OR_PASS and len(children) != 1):
                value = build(builder, children, first, i - 1)
            elif kind == SPLICE:
                value = children if type(children) is splice else splice(children)
            elif kind != CONSTANT:
                value = children[0]
            state, follow = gotos[states[top]][rule]
        if follow is not None:
            chain = follow.get(ttype)
            if chain is not None:
                state, steps = chain
                for step in steps:
                    value = step(builder, [value], first, i - 1)
        top += 1
        try:
            states[top] = state
        except IndexError:              # no room: the three lists grow alike
            _grow(states, values, firsts, top + 1)
            states[top] = state
        values[top] = value
        firsts[top] = first
        if state == end_state and ttype == "$END":
            return value


def _recover(table: LalrTable, tokens: Tokens, i: int, stack: tuple, failures: list[ParseFailure],
             end_state: int) -> tuple[int, int]:
    """Recover from the syntax error at ``tokens[i]`` (``recover``) on the driver's stack
    ``(states, values, firsts, top)``: the new top and the index of the token to go on with
    (a top of -1 when the recovery gives up)."""
    states, values, firsts, top = stack
    at_error = Stack(states[:top + 1], values[1:top + 1], firsts[1:top + 1])
    if not recover(table, tokens, i, at_error, failures, end_state):
        return -1, i
    top = len(at_error.states) - 1         # (never above the old top: the recovery only drops entries)
    states[:top + 1], values[1:top + 1], firsts[1:top + 1] = at_error.states, at_error.values, at_error.firsts
    return top, failures[-1].resume
