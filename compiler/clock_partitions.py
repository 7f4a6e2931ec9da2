"""The clocked partitions of a flat model (Modelica 16.7), for ``flatten``: which equations are
clocked, their sub-partitions and base partitions, each sub-clock as (factor, shift) in ticks of
its base clock, and the equations rewritten into plain expressions (see ``clock_inference``).
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, replace
from fractions import Fraction
from typing import Mapping

from mdlsim.dsl import ast
from mdlsim.dsl.diagnostics import DiagnosticSink

from . import clock_solvers
from .clock_inference import (ClockError, Constructor, Scan, Scanner, call_of, children, constructor, fraction_gcd,
                              integer_number,
                              uses_clocked, with_operator_replaced)
from .ir import FlatEquation, FlatPartition, FlatVariable, FlatWhen

#: a sub-clock relative to its partition's reference clock: (interval ratio, shift in reference intervals)
Relative = tuple[Fraction, Fraction]


class _Union:
    def __init__(self):
        self.parent: dict = {}

    def find(self, x):
        self.parent.setdefault(x, x)
        while self.parent[x] != x:
            self.parent[x] = self.parent[self.parent[x]]
            x = self.parent[x]
        return x

    def union(self, a, b) -> None:
        self.parent[self.find(a)] = self.find(b)


def _clocked_set(scans: list[Scan]) -> tuple[set[int], dict[str, int], dict[int, str]]:
    """The clocked equations (by index), the clocked variables (each with the first clocked
    equation that reads it directly) and why an equation without a clocked operator is clocked
    (the clocked variable it reads): the fixpoint of 'an equation with a clocked operator or a
    clocked variable is clocked; the variables it reads directly are'."""
    clocked = {i for i, s in enumerate(scans) if s.marked}
    origin: dict[str, int] = {}
    for i in sorted(clocked):
        for name in scans[i].direct:
            origin.setdefault(name, i)
    pulled: dict[int, str] = {}
    changed = True
    while changed:
        changed = False
        for i, s in enumerate(scans):
            if i not in clocked and s.direct & origin.keys():
                clocked.add(i)
                pulled[i] = sorted(s.direct & origin.keys())[0]
                for name in s.direct:
                    origin.setdefault(name, i)
                changed = True
    return clocked, origin, pulled


@dataclass
class _Sub:
    """A sub-partition: its equations, variables, clock constructors and its clock once known."""

    equations: list[int]
    names: set[str]
    clocks: list[Constructor]
    relative: Relative | None = None


class Partitioner:
    """Partitions the equations of one model (``variables`` by name)."""

    def __init__(self, variables: Mapping[str, FlatVariable]):
        self.variables = variables
        self.parameters = frozenset(n for n, v in variables.items() if v.is_parameter)
        self.scanner = Scanner(frozenset(variables) - self.parameters)

    def run(self, equations: tuple[FlatEquation, ...]) -> tuple[tuple[FlatEquation, ...], tuple[FlatPartition, ...],
                                                                tuple[FlatVariable, ...]]:
        """(the continuous equations, the partitions, the variables the solver clocks add)."""
        scans = [self.scanner.scan(eq) for eq in equations]
        clocked, origin, pulled = _clocked_set(scans)
        names = set(origin)
        for i in sorted(clocked):
            for c in scans[i].clocks:
                constructor(c, self.parameters)         # a refused clock first: it is the cause
        self.check_inputs(origin, equations)
        for i in sorted(clocked):
            read = sorted(scans[i].sampled & names)
            if read:
                raise ClockError(f"sample() takes a continuous-time expression, and '{read[0]}' is clocked: read it "
                                 "directly on its own clock, or through subSample/superSample/shiftSample",
                                 equations[i].span)
        continuous = []
        for i, eq in enumerate(equations):
            if i not in clocked:
                continuous.append(self.continuous(eq, scans[i], names))
        subs, links = self.sub_partitions(sorted(clocked), scans)
        discretizer = clock_solvers.Discretizer(equations, self.variables)
        for key, method in clock_solvers.methods(subs, links).items():
            with_der = [i for i in subs[key].equations if scans[i].der is not None]
            if with_der and method is None:
                raise ClockError(_der_message(pulled.get(with_der[0]), origin, equations), scans[with_der[0]].der)
            if with_der:
                discretizer.sub(subs[key], method)
        equations = tuple(discretizer.equations)
        out = [self.partition(group, subs, links, equations) for group in self.base_partitions(subs, links)]
        return tuple(continuous), tuple(out), tuple(discretizer.added)

    def check_inputs(self, origin: dict[str, int], equations: tuple[FlatEquation, ...]) -> None:
        """A top-level input read directly in a clocked equation is refused there (it is continuous)."""
        for name in sorted(origin):
            var = self.variables.get(name)
            if var is not None and var.causality == "input" and var.top_level:
                raise ClockError(f"the input '{name}' is read in this clocked equation without sample(): an input is "
                                 f"a continuous-time signal, write sample({name}) (or sample({name}, Clock(...)))",
                                 equations[origin[name]].span)

    def continuous(self, eq: FlatEquation, scan: Scan, names: set[str]) -> FlatEquation:
        """A continuous equation with ``hold(x)`` as x (x clocked)."""
        for held, span in scan.held:
            if not held or not held <= names:
                what = f"'{sorted(held - names)[0]}' is not a clocked variable" if held else "it has no variable"
                raise ClockError(f"hold() takes a clocked expression: {what}", span)
        return replace(eq, lhs=with_operator_replaced(eq.lhs, _unheld), rhs=with_operator_replaced(eq.rhs, _unheld))

    def sub_partitions(self, clocked: list[int], scans: list[Scan]):
        """The sub-partitions (equations linked by the variables they read directly) and the
        conversions between them: (result's sub, argument's sub, conversion)."""
        uf = _Union()
        for i in clocked:
            uf.find(("e", i))
            for name in scans[i].direct:
                uf.union(("e", i), ("v", name))
            for conv in scans[i].conversions:
                first = sorted(conv.names)[0]
                for name in conv.names:
                    uf.union(("v", name), ("v", first))
        subs: dict = {}
        for i in clocked:
            sub = subs.setdefault(uf.find(("e", i)), _Sub(equations=[], names=set(), clocks=[]))
            sub.equations.append(i)
            sub.names |= scans[i].direct
            sub.clocks.extend(constructor(c, self.parameters) for c in scans[i].clocks)
        links = []
        for i in clocked:
            for conv in scans[i].conversions:
                arg = uf.find(("v", sorted(conv.names)[0]))
                if arg not in subs:
                    raise ClockError(f"the argument of '{conv.op}()' must be a clocked variable: "
                                     f"'{sorted(conv.names)[0]}' is not defined by a clocked equation", conv.span)
                links.append((uf.find(("e", i)), arg, conv))
        return subs, links

    def base_partitions(self, subs: dict, links: list) -> list[list]:
        uf = _Union()
        for key in subs:
            uf.find(key)
        for a, b, _ in links:
            uf.union(a, b)
        groups: dict = {}
        for key in subs:
            groups.setdefault(uf.find(key), []).append(key)
        return list(groups.values())

    def partition(self, group: list, subs: dict, links: list, equations) -> FlatPartition:
        first = min(group, key=lambda k: subs[k].equations[0])
        start = next((k for k in sorted(group, key=lambda k: subs[k].equations[0]) if subs[k].clocks), None)
        span = equations[subs[first].equations[0]].span
        if start is None:
            raise ClockError("this clocked partition has no clock: sample one of its inputs with a periodic clock, "
                             "sample(u, Clock(0.1)) (a clock inferred without an interval, Clock(), is not "
                             "supported)", span)
        _propagate(start, subs, [lk for lk in links if lk[0] in group])
        reference = subs[start].clocks[0]
        for key in group:
            for c in subs[key].clocks:
                _check_same(reference, c, subs[key].relative)
        return _lattice(group, subs, reference, equations, span)


def _der_message(pulled: str | None, origin: dict[str, int], equations: tuple[FlatEquation, ...]) -> str:
    why = ""
    if pulled is not None:
        line = equations[origin[pulled]].span.line
        why = (f": this equation is clocked because it reads '{pulled}', a variable of the clocked equation at line "
               f"{line} (read a continuous-time variable in a clocked equation through sample(), a clocked one in a "
               "continuous-time equation through hold())")
    return ("der() in a clocked equation whose partition has no solverMethod clock (a continuous-time partition "
            'discretized by a solver needs one, Clock(Clock(0.1), solverMethod="ExplicitEuler"))'
            + (why or ": read continuous variables in clocked equations through sample(x, clock)"))


def _propagate(start, subs: dict, links: list) -> None:
    """Each sub-partition's clock relative to ``start``'s, through the conversions (both ways)."""
    subs[start].relative = (Fraction(1), Fraction(0))
    todo = deque([start])
    while todo:
        key = todo.popleft()
        q, s = subs[key].relative
        for result, arg, conv in links:
            if arg == key:
                other, value = result, (q * conv.ratio, s + q * conv.shift)
            elif result == key:
                other, value = arg, (q / conv.ratio, s - q / conv.ratio * conv.shift)
            else:
                continue
            if value[1] < 0:
                which = "result" if other == result else "argument"
                raise ClockError(f"'{conv.op}()' shifts this clock before the first tick of the partition's clock "
                                 f"(its {which} ticks earlier): ticks before the base clock's first tick are not "
                                 "supported", conv.span)
            if subs[other].relative is None:
                subs[other].relative = value
                todo.append(other)
            elif subs[other].relative != value:
                raise ClockError(f"the clocks of this partition do not agree: '{conv.op}()' here gives its "
                                 "variables another clock than the rest of the partition does", conv.span)


def _check_same(reference: Constructor, c: Constructor, relative: Relative) -> None:
    q, s = relative
    if reference.exact is not None and c.exact is not None:
        same = c.exact == reference.exact * q and s == 0
    else:
        same = c.interval == reference.interval and q == 1 and s == 0
    if not same:
        raise ClockError("this clock differs from the clock of the partition it is in (at "
                         f"line {reference.span.line}): a clocked partition has one base clock, use subSample, "
                         "superSample or shiftSample to relate clocks", c.span)


def _lattice(group: list, subs: dict, reference: Constructor, equations, span: ast.Span) -> FlatPartition:
    """The partition on its base clock: the gcd of the sub-clocks' intervals and shifts."""
    unit = fraction_gcd([v for k in group for v in subs[k].relative])
    base = _scaled(reference.interval, unit, span)
    eq_clocks, var_clocks, order = {}, {}, []
    for key in group:
        q, s = subs[key].relative
        clock = (int(q / unit), int(s / unit))
        for i in subs[key].equations:
            eq_clocks[i] = clock
        for name in subs[key].names:
            var_clocks[name] = clock
    order = sorted(eq_clocks)
    rewriter = _Rewriter(base, var_clocks, span)
    rewritten = tuple(rewriter.equation(equations[i], eq_clocks[i]) for i in order)
    names = tuple(sorted(var_clocks))
    return FlatPartition(interval=base, equations=rewritten, variables=names,
                         equation_clocks=tuple(eq_clocks[i] for i in order),
                         variable_clocks=tuple(var_clocks[n] for n in names), span=span)


def _scaled(interval: ast.Expr, unit: Fraction, span: ast.Span) -> ast.Expr:
    if unit == 1:
        return interval
    ratio = ast.BinaryOp(op="/", left=integer_number(unit.numerator, span),
                         right=integer_number(unit.denominator, span), span=span)
    return ast.BinaryOp(op="*", left=interval, right=ratio, span=span)


class _Rewriter:
    """A clocked equation in plain expressions, on base clock ``base`` (seconds)."""

    def __init__(self, base: ast.Expr, clocks: dict[str, tuple[int, int]], span: ast.Span):
        self.base, self.clocks, self.span = base, clocks, span
        self.clock = (1, 0)

    def equation(self, eq: FlatEquation, clock: tuple[int, int]) -> FlatEquation:
        self.clock = clock
        return replace(eq, lhs=with_operator_replaced(eq.lhs, self.call), rhs=with_operator_replaced(eq.rhs, self.call),
                       origin="clocked")

    def call(self, e: ast.Call) -> ast.Expr:
        name = "sample" if e.name == "sample" else e.name
        if name == "hold":
            raise ClockError("hold() in a clocked equation: hold(x) gives a continuous-time signal, use x here", e.span)
        if name == "previous":
            if not isinstance(e.args[0], ast.ComponentRef):
                raise ClockError("the argument of previous() must be a clocked variable", e.span)
            return call_of("pre", e.args, e.span)
        if name in ("interval", "firstTick"):
            return self.clock_query(name, e)
        return with_operator_replaced(e.args[0], self.call)        # sample(u, c), subSample(u, f), ...

    def clock_of(self, e: ast.Call) -> tuple[int, int]:
        if not e.args:
            return self.clock
        names = [n for n in self.clocks if _mentions(e.args[0], n)]
        if not names:
            raise ClockError(f"the argument of '{e.name}()' must be a clocked expression of variables", e.span)
        return self.clocks[names[0]]

    def clock_query(self, name: str, e: ast.Call) -> ast.Expr:
        factor, shift = self.clock_of(e)
        span = e.span
        if name == "interval":
            return ast.BinaryOp(op="*", left=self.base, right=integer_number(factor, span), span=span)
        return ast.BinaryOp(op="==", left=tick_index(self.base, span), right=integer_number(shift, span),
                            span=span)


def tick_index(base: ast.Expr, span: ast.Span) -> ast.Expr:
    """The index k of the base tick at time = k·base (rounded: the tick's time is exact to rounding)."""
    time = ast.ComponentRef((ast.RefPart("time", (), span),), span)
    ratio = ast.BinaryOp(op="/", left=time, right=base, span=span)
    half = ast.Number(value=0.5, text="0.5", span=span)
    return call_of("floor", (ast.BinaryOp(op="+", left=ratio, right=half, span=span),), span)


def _mentions(e: ast.Expr, name: str) -> bool:
    if isinstance(e, ast.ComponentRef):
        return e.dotted == name
    return any(_mentions(c, name) for c in children(e))


def _unheld(e: ast.Call) -> ast.Expr:
    if e.name != "hold":
        raise ClockError(f"'{e.name}()' in a continuous-time equation", e.span)
    return e.args[0]


def partitions(equations: tuple[FlatEquation, ...], variables: Mapping[str, FlatVariable],
               sink: DiagnosticSink, clocks: Mapping[str, ast.Expr] | None = None
               ) -> tuple[tuple[FlatEquation, ...], tuple[FlatPartition, ...], tuple[FlatVariable, ...]]:
    """(the continuous equations, the clocked partitions, the variables der(x) that solver clocks
    add); ``clocks``: the Clock variables and their clocks, put in their places. A refused
    construct is reported to ``sink`` (then the equations come back without the clocked ones,
    and no partition)."""
    try:
        if clocks:
            equations = tuple(_with_clocks(eq, _resolved_clocks(clocks)) for eq in equations)
        if not any(uses_clocked(side) is not None for eq in equations for side in (eq.lhs, eq.rhs)):
            return equations, (), ()
        return Partitioner(variables).run(equations)
    except ClockError as err:
        sink.add(err.message, err.span)
        return tuple(eq for eq in equations if uses_clocked(eq.lhs) is None and uses_clocked(eq.rhs) is None), (), ()


def _resolved_clocks(clocks: Mapping[str, ast.Expr]) -> dict[str, ast.Expr]:
    """Each Clock variable's periodic clock, through the variables it is bound to (Clock c2 = c)."""
    out = {}
    for name, value in clocks.items():
        seen = {name}
        while isinstance(value, ast.ComponentRef) and value.dotted in clocks and value.dotted not in seen:
            seen.add(value.dotted)
            value = clocks[value.dotted]
        if not (isinstance(value, ast.Call) and value.name == "Clock"):
            raise ClockError(f"the Clock variable '{name}' must be bound to a periodic clock Clock(...): clock "
                             "expressions (subSample(c, 2), ...) and clocks without one are not supported",
                             getattr(value, "span", ast.NOWHERE))
        out[name] = value
    return out


def _with_clocks(eq: FlatEquation, clocks: dict[str, ast.Expr]) -> FlatEquation:
    def put(e: ast.Expr) -> ast.Expr:
        if isinstance(e, ast.ComponentRef):
            return replace(clocks[e.dotted], span=e.span) if e.dotted in clocks else e
        if isinstance(e, ast.UnaryOp):
            return replace(e, operand=put(e.operand))
        if isinstance(e, ast.BinaryOp):
            return replace(e, left=put(e.left), right=put(e.right))
        if isinstance(e, ast.IfExpr):
            return replace(e, branches=tuple((put(c), put(v)) for c, v in e.branches), else_=put(e.else_))
        if isinstance(e, ast.Call):
            return replace(e, args=tuple(put(a) for a in e.args))
        return e
    return replace(eq, lhs=put(eq.lhs), rhs=put(eq.rhs))


def refuse_in_when(whens: tuple[FlatWhen, ...], initial: tuple[FlatEquation, ...], sink: DiagnosticSink) -> None:
    """Clocked operators in when-clauses and initial equations are refused at their place."""
    for eq in initial:
        found = uses_clocked(eq.lhs) or uses_clocked(eq.rhs)
        if found is not None:
            sink.add(f"'{found.name}()' in an initial equation is not supported: a clocked variable starts from its "
                     "start value (previous(x) before the first tick)", found.span)
    for w in whens:
        for cond, actions in w.branches:
            for e in (cond,) + tuple(a.value for a in actions if a.value is not None):
                found = uses_clocked(e)
                if found is not None:
                    sink.add(f"'{found.name}()' in a when-clause is not supported: clocked equations are written "
                             "outside when-clauses", found.span)
