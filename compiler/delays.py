"""``delay(expr, delayTime)`` and ``delay(expr, delayTime, delayMax)`` (Modelica 3.7.4.1) in the
sympy system: the node :class:`DelayOf` and what code generation needs of the delays of a state space.

``DelayOf(k, time, T, T_max, expr, place)`` is the value expr(time - T) (expr(time.start) before
time.start + T). It does not depend on the current values of the variables of ``expr``: its free
symbols are those of ``time``, ``T`` and ``T_max`` only, so that structural analysis, BLT sorting,
the Jacobian and the blocks a function needs see ``expr`` as a known signal. Its derivative in
time (index reduction, the Lie derivatives of the inverse) is not known: it is the marker
``MissingDerivative('delay()')``, which those passes refuse by name (the forward Jacobian, where
a variable delay time depends on the states, takes differences instead). ``expr`` stays an
argument, so that alias elimination and substitutions rewrite it with the rest of the model; the
printers write the history's look-up and never ``expr`` itself (a generated module computes it in
``_delay_args_s``). Where the compiler evaluates the model at a point itself (its checks, the
operating point of the inverse: a steady state), a delay is its argument, as at time.start.
"""
from __future__ import annotations

from dataclasses import dataclass

import sympy as sp
from sympy.core.symbol import Str

from .ir import Assignment, map_expressions
from .numeric_calls import MissingDerivative

#: the name under which index reduction and inversion report a delay's missing derivative
DELAY_FUNCTION = "delay()"
#: the positions of DelayOf's arguments
_INDEX, _TIME, _DELAY, _DELAY_MAX, _EXPR, _PLACE = range(6)


class DelayOf(sp.Function):
    """``DelayOf(k, time, T, T_max, expr, place)``: the k-th ``delay()`` of a model (see the module)."""

    nargs = 6

    @classmethod
    def eval(cls, *args):
        # at numbers (the compiler's own checks at a point, the operating point: a steady state),
        # the value at time.start: the argument
        if args[_TIME].is_number and args[_EXPR].is_number:
            return args[_EXPR]
        return None

    @property
    def free_symbols(self):
        args = self.args
        return args[_TIME].free_symbols | args[_DELAY].free_symbols | args[_DELAY_MAX].free_symbols

    def _eval_derivative(self, s):
        # through time and the delay time only: the marker of a derivative that is not known
        out = sp.Integer(0)
        for k in (_TIME, _DELAY):
            change = self.args[k].diff(s)
            if change != 0:
                out += MissingDerivative(Str(DELAY_FUNCTION), sp.Integer(k + 1)) * change
        return out

    def _eval_is_real(self):
        return True

    def _sympystr(self, printer):
        return f"delay({printer._print(self.argument)}, {printer._print(self.delay_time)})"

    def _numpycode(self, printer):
        # generated code looks the history up; sympy's lambdify (the compiler's own numeric checks
        # at the operating point, a steady state) takes the argument's value
        if hasattr(printer, "delay_call"):
            return printer.delay_call(self)
        return printer.doprint(self.argument)

    @property
    def index(self) -> int:
        return int(self.args[_INDEX])

    @property
    def delay_time(self) -> sp.Expr:
        return self.args[_DELAY]

    @property
    def delay_max(self) -> sp.Expr:
        return self.args[_DELAY_MAX]

    @property
    def argument(self) -> sp.Expr:
        return self.args[_EXPR]

    @property
    def place(self) -> str:
        return str(self.args[_PLACE])


def delay_of(k: int, time: sp.Symbol, args: tuple, place: str) -> DelayOf:
    """The node of the k-th delay call with the converted ``args`` (expr, T[, T_max])."""
    expr, delay_time = args[0], args[1]
    delay_max = args[2] if len(args) == 3 else delay_time
    return DelayOf(sp.Integer(k), time, delay_time, delay_max, expr, Str(place))


def symbols_in(expr: sp.Basic) -> set:
    """The free symbols of ``expr`` with those of its delays' arguments (which a substitution of
    the model's variables must reach as well)."""
    out = set(expr.free_symbols)
    if expr.has(DelayOf):
        for node in expr.atoms(DelayOf):
            out |= node.argument.free_symbols
    return out


def describe(node: DelayOf) -> str:
    """``delay(expr, T)`` as a name (numbers as short as they read)."""
    return f"delay({sp.sstr(node.argument, full_prec=False)}, {sp.sstr(node.delay_time, full_prec=False)})"


@dataclass(frozen=True)
class Delay:
    """One delay of a state space as a generated module carries it: ``constant`` when T is a
    parameter expression (its breaking points t0 + k T are time events)."""

    node: DelayOf
    constant: bool


def delays_in(exprs, parameters: set[str]) -> tuple[Delay, ...]:
    """The delays the expressions ``exprs`` hold (nested ones in their arguments too), by index."""
    found: dict[int, DelayOf] = {}
    stack = [e for e in exprs if isinstance(e, sp.Basic)]
    while stack:
        e = stack.pop()
        for node in e.atoms(DelayOf):
            if node.index not in found:
                found[node.index] = node
                stack.append(node.argument)
    return tuple(Delay(node=found[k], constant=all(s.name in parameters for s in found[k].delay_time.free_symbols))
                 for k in sorted(found))


def state_space_delays(ss) -> tuple[Delay, ...]:
    """The delay() calls of a state space's blocks, outputs and event conditions (nested ones too)."""
    exprs = [e.condition for e in ss.events] + list(ss.output_exprs)
    for b in ss.blocks:
        exprs += _expressions(b)
    return delays_in(exprs, set(ss.parameters) | {n for n, _ in ss.dependent})


def undelayed(expr):
    """``expr`` at time.start, where every delay is its argument (Modelica 3.7.4.1)."""
    if not isinstance(expr, sp.Basic) or not expr.has(DelayOf):
        return expr
    return expr.replace(lambda e: isinstance(e, DelayOf), lambda e: e.argument)


def undelayed_blocks(blocks: tuple) -> tuple:
    """The blocks as they hold at time.start (for the initial system): each delay its argument."""
    if not any(e.has(DelayOf) for b in blocks for e in _expressions(b)):
        return blocks
    return tuple(map_expressions(b, undelayed) for b in blocks)


def _expressions(block) -> list:
    if isinstance(block, Assignment):
        return [block.expr]
    return list(block.residuals) + [a.expr for a in block.inner]
