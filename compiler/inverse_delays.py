"""``delay()`` in an inverse compile: the delay of a known signal (Modelica 3.7.4.1).

An inverse run knows, before it runs, the time and the prescribed outputs with their derivatives
(Y) all along its grid. A delay whose argument depends on those alone (and on parameters), with a
constant delay time, is a known signal too: its values along the prescribed trajectory are
computed before the run (``mdlsim.stdlib.runtime.inverse_delays``), and it becomes a known input
of the inverse problem, named as the call (``delay(y, 0.5)``). Any other delay is refused naming
it: an argument that depends on a state or an input the inverse solves for, a delay time that
varies. In the rewritten arguments the prescribed output ``y_i`` is the symbol ``_y<i>_0`` and its
derivative ``_y<i>_1`` (as in :mod:`.hybrid_inverse`).
"""
from __future__ import annotations

import dataclasses

import sympy as sp

from mdlsim.dsl.diagnostics import Diagnostic, MdlError

from .delays import Delay, DelayOf, describe, state_space_delays
from .hybrid_inverse import output_symbols
from .ir import Assignment, StateSpace, map_expressions
from .symbolic import TIME, var_symbol

#: how many rounds of substituting the algebraic variables' solutions an argument may take
MAX_ROUNDS = 1000


@dataclasses.dataclass(frozen=True)
class KnownDelay:
    """A delay of a known signal: its known input's name, its argument in time, parameters and
    the ``_y<i>_<k>`` symbols, its delay time (parameters), where it is written."""

    name: str
    argument: sp.Expr
    delay_time: sp.Expr
    place: str


def _refuse(delay: Delay, why: str) -> MdlError:
    return MdlError(Diagnostic(f"{_name(delay)} at {delay.node.place} cannot be part of an inverse run: {why}"))


def _name(delay: Delay) -> str:
    return describe(delay.node)


def _known_argument(ss: StateSpace, delay: Delay, known: set) -> sp.Expr:
    """The argument in terms of the known signals (refused where it depends on anything else)."""
    outputs = output_symbols(ss)
    solved = {b.var: b.expr for b in ss.blocks if isinstance(b, Assignment)}
    arg = delay.node.argument
    if arg.has(DelayOf):
        raise _refuse(delay, "a delay of a delay is not supported in an inverse run")
    for _ in range(MAX_ROUNDS):
        arg = arg.xreplace(outputs)
        inner = [s for s in arg.free_symbols if s in solved and s not in known]
        if not inner:
            break
        arg = arg.xreplace({s: solved[s] for s in inner})
    unknown = sorted(s.name for s in arg.free_symbols if s not in known and not s.name.startswith("_y"))
    if unknown:
        raise _refuse(delay, f"its argument depends on '{unknown[0]}', which the inverse run does not know before "
                             "it runs (only the delay of a known signal is: time, the prescribed outputs and their "
                             "derivatives, parameters)")
    return arg


def known_delays(ss: StateSpace) -> tuple[StateSpace, tuple[KnownDelay, ...]]:
    """``ss`` with each delay of a known signal a known input (see the module docstring)."""
    delays = state_space_delays(ss)
    if not delays:
        return ss, ()
    parameters = {var_symbol(n) for n in ss.parameters} | {var_symbol(n) for n, _ in ss.dependent}
    out, replacement = [], {}
    for delay in delays:
        if not delay.constant:
            raise _refuse(delay, "a delay time that varies is not supported in an inverse run (a parameter "
                                 "expression is)")
        arg = _known_argument(ss, delay, parameters | {TIME})
        name = _name(delay)
        if name not in {d.name for d in out}:
            out.append(KnownDelay(name=name, argument=arg, delay_time=delay.node.delay_time, place=delay.node.place))
        replacement[delay.node] = var_symbol(name)
    return _replaced(ss, replacement, tuple(d.name for d in out)), tuple(out)


def _replaced(ss: StateSpace, replacement: dict, names: tuple[str, ...]) -> StateSpace:
    def rep(e):
        return e.xreplace(replacement) if isinstance(e, sp.Basic) else e

    blocks = [map_expressions(b, rep) for b in ss.blocks]
    events = tuple(dataclasses.replace(e, condition=rep(e.condition), crossing=rep(e.crossing)) for e in ss.events)
    solution = dataclasses.replace(
        ss.solution, blocks=tuple(blocks), events=events, output_exprs=tuple(rep(e) for e in ss.output_exprs),
        f=None if ss.f is None else tuple(rep(e) for e in ss.f),
        h=None if ss.h is None else tuple(rep(e) for e in ss.h))
    interface = dataclasses.replace(ss.interface, known=ss.known + names)
    starts = dataclasses.replace(ss.starts, known=ss.w0 + tuple(sp.Integer(0) for _ in names))
    attributes = dataclasses.replace(ss.attributes, limits={**ss.input_limits, **{n: (None, None) for n in names}})
    return dataclasses.replace(ss, solution=solution, interface=interface, starts=starts, attributes=attributes)
