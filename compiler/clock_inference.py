"""Clock inference of synchronous models (Modelica chapter 16), for ``flatten``.

An equation is *clocked* where it holds a clocked operator (``sample(u, clock)``,
``previous``, ``subSample``, ``superSample``, ``shiftSample``, ``interval``, ``firstTick``) or a
variable another clocked equation defines; every variable of a clocked equation (outside
``sample``'s first argument) is clocked. Equations linked through their clocked variables form a
sub-partition with one clock; ``subSample``, ``superSample`` and ``shiftSample`` link
sub-partitions into a base partition (16.7) whose clocks are exact rational multiples of one
periodic clock ``Clock(interval)`` or
``Clock(intervalCounter, resolution)``. Each base partition becomes a ``FlatPartition``: its base
clock ticks at the greatest common divisor of its sub-clocks' intervals and shifts, and each
equation and variable keeps its sub-clock as (factor, shift) in base ticks. In continuous
equations ``hold(x)`` is x (a clocked variable keeps its value between its ticks).

The conversion operators read the last value of their argument (Modelica 16.5.2), so a clocked
variable read through them is its held value, and ``previous(x)`` is ``pre(x)`` (x changes at its
own ticks only). A solver clock ``Clock(c, solverMethod="ExplicitEuler")`` (or "ImplicitEuler")
is the periodic clock c that also names how ``clock_solvers`` discretizes the ``der()`` of its
partition. Refused by name, at their place: event clocks ``Clock(condition)``, other solver
methods, ``Clock()`` without an interval, conversion factors left to inference, ``der()`` in a
clocked partition without a solver method, a partition without a clock or with two clocks (and,
in ``flatten``, ``backSample`` and ``noClock``).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from fractions import Fraction
from math import gcd, lcm

from mdlsim.dsl import ast

from .ir import FlatEquation

#: the clocked operators and their numbers of arguments (least, most)
CLOCKED_OPERATORS = {"Clock": (0, 2), "previous": (1, 1), "hold": (1, 1), "subSample": (1, 2),
                     "superSample": (1, 2), "shiftSample": (2, 3), "interval": (0, 1),
                     "firstTick": (0, 1)}
#: the operators that change the clock of their argument (its last value on another clock)
CONVERSIONS = ("subSample", "superSample", "shiftSample")
#: what makes an equation clocked
_MARKERS = frozenset(("previous", "interval", "firstTick") + CONVERSIONS)
#: the solver methods of solver clocks Clock(c, solverMethod=...) (Modelica 16.8.2) that are supported
SOLVER_METHODS = ("ExplicitEuler", "ImplicitEuler")
#: the reason every refused clock constructor gives
_SUBSET = "only periodic clocks Clock(interval) and Clock(intervalCounter, resolution) are supported"


class ClockError(Exception):
    """A refused clocked construct: the message and its place."""

    def __init__(self, message: str, span: ast.Span):
        super().__init__(message)
        self.message, self.span = message, span


def call_of(name: str, args: tuple, span: ast.Span) -> ast.Call:
    return ast.Call(func=ast.ComponentRef((ast.RefPart(name, (), span),), span), args=args, span=span)


def integer_number(value: int, span: ast.Span) -> ast.Number:
    return ast.Number(value=float(value), text=str(value), span=span, is_integer=True)


def _is_clock_sample(e: ast.Call) -> bool:
    """``sample(u, clock)`` or ``sample(u)`` (not the when-condition ``sample(start, interval)``)."""
    if e.name != "sample" or len(e.func.parts) != 1:
        return False
    return len(e.args) == 1 or len(e.args) == 2 and isinstance(e.args[1], ast.Call) and e.args[1].name == "Clock"


def _clocked_name(e: ast.Expr) -> str | None:
    if isinstance(e, ast.Call) and len(e.func.parts) == 1:
        if _is_clock_sample(e):
            return "sample"
        if e.name in CLOCKED_OPERATORS:
            return e.name
    return None


def children(e: ast.Expr) -> tuple:
    if isinstance(e, ast.UnaryOp):
        return (e.operand,)
    if isinstance(e, ast.BinaryOp):
        return (e.left, e.right)
    if isinstance(e, ast.IfExpr):
        return tuple(x for pair in e.branches for x in pair) + (e.else_,)
    if isinstance(e, ast.Call):
        return tuple(e.args) + tuple(n.value for n in e.named_args)
    if isinstance(e, ast.ArrayLit):
        return tuple(e.elements)
    return ()


def uses_clocked(e: ast.Expr) -> ast.Call | None:
    """The first clocked operator call in ``e``, if any."""
    if _clocked_name(e) is not None:
        return e
    for c in children(e):
        found = uses_clocked(c)
        if found is not None:
            return found
    return None


# ============================================================================ one equation


@dataclass
class Conversion:
    """``op(u, ...)`` in an equation: the variables of u and the clock change, as functions of
    u's clock (q, s) (interval and shift in units of the reference clock)."""

    op: str
    names: set[str]
    ratio: Fraction
    shift: Fraction
    span: ast.Span


@dataclass
class Scan:
    """What one equation holds: variables read directly, in ``sample()`` (continuous), in
    ``hold()``; its conversions, clock constructors and whether it is clocked by itself."""

    direct: set[str] = field(default_factory=set)
    sampled: set[str] = field(default_factory=set)
    held: list[tuple[set[str], ast.Span]] = field(default_factory=list)
    conversions: list[Conversion] = field(default_factory=list)
    clocks: list[ast.Call] = field(default_factory=list)
    marked: bool = False
    der: ast.Span | None = None


class Scanner:
    """Scans equations; ``variables`` are the names of the model's non-parameter variables."""

    def __init__(self, variables: frozenset[str]):
        self.variables = variables

    def scan(self, eq: FlatEquation) -> Scan:
        out = Scan()
        for side in (eq.lhs, eq.rhs):
            self.walk(side, out, "direct")
        return out

    def names(self, e: ast.Expr) -> set[str]:
        if isinstance(e, ast.ComponentRef):
            return {e.dotted} if e.dotted in self.variables else set()
        return set().union(*(self.names(c) for c in children(e))) if children(e) else set()

    def walk(self, e: ast.Expr, out: Scan, mode: str) -> None:
        if isinstance(e, ast.ComponentRef):
            if e.dotted in self.variables:
                getattr(out, mode).add(e.dotted)
            return
        name = _clocked_name(e)
        if name is not None and mode == "sampled":
            raise ClockError(f"'{name}()' inside the argument of sample(): sample() takes a continuous-time "
                             "expression", e.span)
        if name is None:
            if isinstance(e, ast.Call) and e.name == "der" and out.der is None:
                out.der = e.span
            for c in children(e):
                self.walk(c, out, mode)
            return
        self.operator(name, e, out)

    def operator(self, name: str, e: ast.Call, out: Scan) -> None:
        if e.named_args:
            raise ClockError(f"'{name}()' with the named argument '{e.named_args[0].name}' is not supported: "
                             f"{_SUBSET}, and their operators with positional arguments", e.named_args[0].span)
        least, most = CLOCKED_OPERATORS.get(name, (1, 2))
        if not least <= len(e.args) <= most:
            raise ClockError(f"'{name}' takes {least}{'' if least == most else f' to {most}'} arguments, "
                             f"{len(e.args)} given", e.span)
        if name == "hold":
            out.held.append((self.names(e.args[0]), e.span))
            return
        if name == "Clock":
            raise ClockError("a clock is used here outside sample(u, clock): only sample() takes a clock (clock "
                             "expressions and operators on clocks are not supported)", e.span)
        out.marked = True
        if name == "sample":
            self.walk(e.args[0], out, "sampled")
            out.clocks.extend(e.args[1:])
        elif name in CONVERSIONS:
            out.conversions.append(self.conversion(name, e))
        else:                                  # previous(x), interval(x), firstTick(x): x on this clock
            for c in e.args:
                self.walk(c, out, "direct")

    def conversion(self, name: str, e: ast.Call) -> Conversion:
        counts = [_integer(a, name) for a in e.args[1:]]
        if name in ("subSample", "superSample"):
            if not counts or counts[0] == 0:
                raise ClockError(f"'{name}()' without its factor (a factor inferred from the other clocks) is not "
                                 f"supported: give it, {name}(u, 2)", e.span)
            factor = Fraction(counts[0])
            ratio, shift = (factor, Fraction(0)) if name == "subSample" else (1 / factor, Fraction(0))
        else:
            resolution = counts[1] if len(counts) > 1 else 1
            if resolution <= 0:
                raise ClockError(f"the resolution of '{name}()' must be a positive Integer", e.span)
            fraction = Fraction(counts[0], resolution)
            ratio, shift = Fraction(1), fraction
        names = self.names(e.args[0])
        if uses_clocked(e.args[0]) is not None:
            nested = uses_clocked(e.args[0])
            raise ClockError(f"'{nested.name}()' inside the argument of '{name}()' is not supported: introduce a "
                             "variable for it", nested.span)
        if not names:
            raise ClockError(f"the argument of '{name}()' must be a clocked expression of variables", e.span)
        return Conversion(op=name, names=names, ratio=ratio, shift=shift, span=e.span)


def _integer(e: ast.Expr, op: str) -> int:
    if isinstance(e, ast.Number) and e.is_integer and e.value >= 0:
        return int(e.value)
    raise ClockError(f"the factors and counters of '{op}()' must be Integer literals (0, 1, 2, ...)",
                     getattr(e, "span", ast.NOWHERE))


# ============================================================================ clock constructors


@dataclass(frozen=True)
class Constructor:
    """A periodic clock as written: its interval (an expression in seconds), for ``Clock(n, r)``
    and literal intervals the exact rational value, and the solver method a solver clock
    ``Clock(c, solverMethod=...)`` names (None: none)."""

    interval: ast.Expr
    exact: Fraction | None
    span: ast.Span
    method: str | None = None
    method_span: ast.Span = ast.NOWHERE


def constructor(e: ast.Expr, parameters: frozenset[str]) -> Constructor:
    """``Clock(interval)``, ``Clock(intervalCounter, resolution)`` or a solver clock on one of
    them; the other clocks refused."""
    span = getattr(e, "span", ast.NOWHERE)
    if not isinstance(e, ast.Call) or e.name != "Clock":
        raise ClockError("the clock of sample(u, clock) must be a periodic clock Clock(...) or a Clock variable "
                         "bound to one", span)
    solver = _solver_clock(e)
    if solver is not None:
        inner, method, method_span = solver
        if _solver_clock(inner) is not None:
            raise ClockError("a solver clock of a solver clock is not supported: write Clock(Clock(T), "
                             "solverMethod=...) once", inner.span)
        return replace(constructor(inner, parameters), method=method, method_span=method_span)
    if e.named_args:
        named = e.named_args[0]
        raise ClockError(f"Clock() with the named argument '{named.name}' is not supported: {_SUBSET}", named.span)
    args = e.args
    if not args:
        raise ClockError(f"Clock() without an interval (a clock inferred from its partition) is not supported: "
                         f"{_SUBSET}", span)
    first = args[0]
    if _logical(first, parameters):
        raise ClockError(f"an event clock Clock(condition) is not supported: {_SUBSET}", span)
    if len(args) == 2:
        counts = [_integer(a, "Clock") for a in args]
        if counts[0] == 0 or counts[1] == 0:
            raise ClockError("Clock(intervalCounter, resolution) needs positive Integers", span)
        exact = Fraction(counts[0], counts[1])
        return Constructor(interval=ast.BinaryOp(op="/", left=integer_number(exact.numerator, span),
                                                 right=integer_number(exact.denominator, span), span=span),
                           exact=exact, span=span)
    names = _free_names(first) - parameters
    if names:
        raise ClockError(f"the interval of Clock() must be a parameter expression ('{sorted(names)[0]}' is a "
                         "variable)", span)
    if isinstance(first, ast.Number) and first.value <= 0:
        raise ClockError(f"the interval of Clock() must be positive, not {first.value:g}", span)
    exact = Fraction(first.text) if isinstance(first, ast.Number) else None
    return Constructor(interval=first, exact=exact, span=span)


def _solver_clock(e: ast.Call) -> tuple[ast.Expr, str, ast.Span] | None:
    """(the clock, the method, its place) of ``Clock(c, solverMethod=m)`` or ``Clock(c, m)``;
    None for another clock. A method but ExplicitEuler and ImplicitEuler is refused by name."""
    named = [a for a in e.named_args if a.name == "solverMethod"]
    if named and len(e.args) == 1:
        value, where = named[0].value, named[0].span
    elif not e.named_args and len(e.args) == 2 and isinstance(e.args[1], ast.String):
        value, where = e.args[1], e.args[1].span
    elif not e.named_args and len(e.args) == 1 and isinstance(e.args[0], ast.Call) and e.args[0].name == "Clock":
        raise ClockError('Clock(c) of a clock without its solverMethod is not supported: write Clock(c, '
                         'solverMethod="ExplicitEuler") or c itself', e.span)
    else:
        return None
    inner = e.args[0]
    if not isinstance(value, ast.String):
        raise ClockError('the solverMethod of a clock must be a String literal, "ExplicitEuler" or '
                         '"ImplicitEuler"', where)
    if value.value not in SOLVER_METHODS:
        raise ClockError(f"the solverMethod \"{value.value}\" is not supported: only "
                         + " and ".join(f'"{m}"' for m in SOLVER_METHODS) + " discretize a clocked partition's der()",
                         where)
    return inner, value.value, where


def _logical(e: ast.Expr, parameters: frozenset[str]) -> bool:
    if isinstance(e, ast.Bool):
        return True
    if isinstance(e, ast.UnaryOp):
        return e.op == "not"
    if isinstance(e, ast.BinaryOp):
        return e.op in ("<", "<=", ">", ">=", "==", "<>", "and", "or")
    return False


def _free_names(e: ast.Expr) -> set[str]:
    if isinstance(e, ast.ComponentRef):
        return {e.dotted}
    return set().union(*(_free_names(c) for c in children(e))) if children(e) else set()


def fraction_gcd(values) -> Fraction:
    """The greatest common divisor of positive fractions (gcd of numerators over lcm of denominators)."""
    values = [v for v in values if v != 0]
    num = 0
    den = 1
    for v in values:
        num = gcd(num, v.numerator)
        den = lcm(den, v.denominator)
    return Fraction(num, den)


def with_operator_replaced(e: ast.Expr, rewrite) -> ast.Expr:
    """``e`` with each clocked call replaced by ``rewrite(call)`` (bottom-up on other nodes)."""
    if _clocked_name(e) is not None:
        return rewrite(e)
    if isinstance(e, ast.UnaryOp):
        return replace(e, operand=with_operator_replaced(e.operand, rewrite))
    if isinstance(e, ast.BinaryOp):
        return replace(e, left=with_operator_replaced(e.left, rewrite), right=with_operator_replaced(e.right, rewrite))
    if isinstance(e, ast.IfExpr):
        return replace(e, branches=tuple((with_operator_replaced(c, rewrite), with_operator_replaced(v, rewrite))
                                         for c, v in e.branches), else_=with_operator_replaced(e.else_, rewrite))
    if isinstance(e, ast.Call):
        return replace(e, args=tuple(with_operator_replaced(a, rewrite) for a in e.args))
    return e
