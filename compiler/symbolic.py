"""AST expressions → sympy (the second pass after ``flatten``).

Every variable becomes a real sympy ``Symbol`` whose name is the model name (``engine.omega``,
``i[2]``); ``der(x)`` becomes the symbol ``der(x)``; if-expressions become ``Piecewise`` (with
``min``/``max``/``abs``/``sign`` rewritten to ``Piecewise`` so that every switch is an explicit
condition); ``noEvent(e)`` and ``smooth(p, e)`` are kept as the marker ``NoEvent(e)``; user
functions are inlined by executing their algorithm symbolically; constants are substituted.
Equations are residuals ``lhs - rhs`` that keep their source span.
"""
from __future__ import annotations

import math
import operator
from dataclasses import replace
from pathlib import Path
from typing import Mapping

import numpy as np
import sympy as sp
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components
from sympy.logic.boolalg import BooleanAtom, BooleanFunction

from mdlsim.dsl import ast
from mdlsim.dsl.ast import Span
from mdlsim.dsl.diagnostics import Diagnostic, DiagnosticSink, suggest

from . import tables
from . import clock_equations, discrete_equations, function_asserts, initial_pre
from . import numeric_calls
from .computed_parameters import ORIGIN as COMPUTED
from .delays import delay_of
from .minmax import piecewise_max, piecewise_min
from .hybrid import as_number, hybrid_part
from .ir import FlatEquation, FlatFunction, FlatModel, SymbolicModel, SymEquation


class NoEvent(sp.Function):
    """``noEvent(e)``: the value of ``e``, but its switches generate no events (Modelica)."""

    nargs = 1

    @classmethod
    def eval(cls, arg):
        if arg.is_number:           # a switch of constants is no switch
            return arg
        return None

    def _eval_derivative(self, s):
        return NoEvent(self.args[0].diff(s))

    def _eval_is_real(self):
        return self.args[0].is_real


TIME = sp.Symbol("time", real=True)
#: ``terminal()``: true at the end of a run only (when-clauses)
TERMINAL = sp.Symbol("_terminal")
#: ``initial()``: a Boolean symbol, true in the initial system, false in the model's equations
#: after it (the initialization pass and the state space substitute it)
INITIAL = sp.Symbol("initial()")

def _select(condlist, choicelist, default=0):
    """``numpy.select`` for lambdified Piecewise at one point as well: a condition that is a
    scalar (a Python or NumPy bool: a literal False left by substituting parameters, or a
    comparison of floats) counts as a Boolean array (NumPy's own select refuses it)."""
    import numpy as np
    return np.select([np.asarray(c, dtype=bool) for c in condlist], choicelist, default)


#: ``sympy.lambdify`` modules that know the NoEvent marker (it is the identity numerically), tables,
#: and Piecewise's ``select`` at scalar points
LAMBDIFY_MODULES = [{"NoEvent": lambda a: a, "TableSpline": tables.evaluate,
                     "TableSpline2D": tables.evaluate2d, "select": _select,
                     "_numeric_call": numeric_calls.evaluate}, "numpy"]


class NotInlinable(Exception):
    """The algorithm of the function being inlined is decided by the model's values (a while-loop
    on them, break, return, whole arrays, slices, subscripts or ranges computed from them): the
    function is called as a numeric function instead (:mod:`.numeric_calls`)."""


def no_event(arg):
    """``noEvent(e)``: ``NoEvent(e)``; for a condition (``if noEvent(x > 1) then``) the marker goes on the
    relation's operands, because a condition must stay a Boolean (``NoEvent(x - 1) > 0``)."""
    if isinstance(arg, sp.core.relational.Relational):
        return arg.func(NoEvent(arg.lhs - arg.rhs), 0)
    if isinstance(arg, (sp.And, sp.Or, sp.Not)):
        return arg.func(*[no_event(a) for a in arg.args])
    if isinstance(arg, sp.logic.boolalg.BooleanAtom):
        return arg
    return NoEvent(arg)


#: calls of the discrete part (when-clauses), with their numbers of arguments
_EVENT_CALLS = {"pre": 1, "edge": 1, "change": 1, "sample": 2, "terminal": 0}


def pre_symbol(name: str) -> sp.Symbol:
    """``pre(v)`` in a when-clause: v's value before the event."""
    return sp.Symbol(f"pre({name})", real=True)


def der_symbol(name: str) -> sp.Symbol:
    return sp.Symbol(f"der({name})", real=True)


def var_symbol(name: str) -> sp.Symbol:
    return sp.Symbol(name, real=True)


def is_der(sym: sp.Symbol) -> bool:
    return sym.name.startswith("der(") and sym.name.endswith(")")


def base_of(sym: sp.Symbol) -> str:
    """``'v'`` for ``der(v)`` (and for ``der(der(v))`` the inner ``der(v)``)."""
    return sym.name[4:-1]


_RELATIONS = {"<": sp.Lt, "<=": sp.Le, ">": sp.Gt, ">=": sp.Ge, "==": sp.Eq, "<>": sp.Ne}
_FUNCTIONS = {"sqrt": sp.sqrt, "exp": sp.exp, "log": sp.log, "sin": sp.sin, "cos": sp.cos, "tan": sp.tan,
              "asin": sp.asin, "acos": sp.acos, "atan": sp.atan, "sinh": sp.sinh, "cosh": sp.cosh,
              "tanh": sp.tanh}
class StepFloor(sp.floor):
    """floor() of a value that changes at events only: piecewise constant, its derivative zero
    (sympy's has none; the printers print it as floor, by its base class)."""

    def fdiff(self, argindex=1):
        return sp.Integer(0)


class StepCeiling(sp.ceiling):
    """ceil() of a value that changes at events only (as StepFloor)."""

    def fdiff(self, argindex=1):
        return sp.Integer(0)


class StepSign(sp.sign):
    """sign() inside div() and rem() (as StepFloor)."""

    def fdiff(self, argindex=1):
        return sp.Integer(0)


#: the integer functions (Modelica 3.7.1) with their numbers of arguments (``integer_call``)
#: how many bindings of a parameter to another are followed to size a function's array
PARAMETER_CHAIN = 8

_INTEGER_CALLS = {"floor": 1, "ceil": 1, "integer": 1, "div": 2, "mod": 2, "rem": 2}


def xreplace_shared(expr: sp.Basic, rule: Mapping, memo: dict) -> sp.Basic:
    """``expr.xreplace(rule)`` with each distinct subexpression rebuilt once: ``xreplace`` rebuilds
    a shared subexpression at every place it occurs, and the expressions of the inverse (Lie
    derivatives, chain-rule Jacobians) hold the same large pieces many times. ``memo`` carries
    the results to further calls with the same ``rule``."""
    hit = rule.get(expr)
    if hit is not None:
        return hit
    hit = memo.get(expr)
    if hit is not None:
        return hit
    out = expr
    if expr.args:
        args = [xreplace_shared(a, rule, memo) for a in expr.args]
        if any(a is not b for a, b in zip(args, expr.args)):
            out = expr.func(*args)
    memo[expr] = out
    return out


def distinct_subexpressions(exprs) -> set:
    """Every distinct subexpression of ``exprs`` (each visited once, shared ones too)."""
    seen: set = set()
    stack = list(exprs)
    while stack:
        e = stack.pop()
        if e not in seen:
            seen.add(e)
            stack.extend(e.args)
    return seen


def piecewise_abs(a):
    return sp.Piecewise((a, sp.Ge(a, 0)), (-a, True))


def piecewise_sign(a):
    return sp.Piecewise((sp.Integer(1), sp.Gt(a, 0)), (sp.Integer(-1), sp.Lt(a, 0)), (sp.Integer(0), True))


_BINARY = {"+": operator.add, "-": operator.sub, "*": operator.mul, "/": operator.truediv, "^": operator.pow,
           "and": sp.And, "or": sp.Or, **_RELATIONS}
#: built-in operators and functions beyond ``_FUNCTIONS``, on the converted arguments
_BUILTIN_CALLS = {
    "noEvent": lambda args: no_event(args[0]),
    "smooth": lambda args: NoEvent(args[1]) if len(args) == 2 else sp.Integer(0),
    "initial": lambda args: INITIAL,
    "abs": lambda args: piecewise_abs(args[0]),
    "sign": lambda args: piecewise_sign(args[0]),
    "max": lambda args: piecewise_max(args[0], args[1]),
    "min": lambda args: piecewise_min(args[0], args[1]),
    "atan2": lambda args: sp.atan2(args[0], args[1]),
    "log10": lambda args: sp.log(args[0], 10),
    # semiLinear(x, k_pos, k_neg) = smooth(0, if x >= 0 then k_pos*x else k_neg*x) (Modelica 3.7.2)
    "semiLinear": lambda args: sp.Piecewise((args[1] * args[0], sp.Ge(args[0], 0)), (args[2] * args[0], True)),
}


#: the decimal exponent of the largest float (1.8e308): a constant power beyond it is an error
MAX_DECIMAL_EXPONENT = 308


def _short(value: sp.Expr) -> str:
    text = f"{float(value):g}"
    return f"({text})" if text.startswith("-") else text


def _number(e: ast.Number) -> sp.Expr:
    if e.is_integer:
        return sp.Integer(int(e.text))
    return sp.Float(e.text, 17) if len(e.text) > 15 else sp.Float(e.value)


class _Converter:
    """AST expressions of one flat model → sympy, with its constants and functions."""

    def __init__(self, model: FlatModel, sink: DiagnosticSink, constants: dict[str, sp.Expr],
                 discrete: frozenset[str]):
        self.model = model
        self.sink = sink
        self.constants = constants
        self.discrete = discrete
        self.functions = {f.name: f for f in model.functions}
        self.strings = frozenset(v.name for v in model.variables if v.type == "String")
        self._inline_depth = 0
        #: the ``sample(start, interval)`` calls met (start, interval), each the symbol ``_sample<k>``
        self.samples: list[tuple[sp.Expr, sp.Expr]] = []
        #: converting a when-clause's condition or equations (where pre, edge, change, sample are events')
        self.in_when = False
        #: converting an equation v = f(pre(v), ...) (discrete_equations) or an initial equation
        #: (initial_pre): pre(v) is the symbol pre(v)
        self.keep_pre = False
        #: the Boolean variables an equation b = <condition> defines
        self.defined_booleans: set[str] = set()
        self.table_files: set[str] = set()
        #: how many delay() calls were converted (the index of the next one)
        self.delays = 0
        #: the assert statements of the functions inlined, and where the one being run is
        self.function_asserts: list[function_asserts.FunctionAssert] = []
        self._inlining: list[function_asserts.InlineContext] = []
        #: the depth of noEvent(...) calls the conversion is inside
        self.no_event = 0
        #: converting a value a when-clause sets at its event (evaluated there only, not watched)
        self.in_action = False
        self._event_only: set[str] | None = None
        #: pre(v) met outside when-clauses (read as v, which it equals once the event iteration has
        #: settled), with where it was written
        self.pre_reads: list[tuple[str, ast.Span]] = []

    def with_pre(self, e: ast.Expr) -> sp.Basic:
        """``e`` with its pre() calls kept as the symbols pre(v) (an equation v = f(pre(v)))."""
        self.keep_pre = True
        try:
            return _logical_if(self.expr(e))
        finally:
            self.keep_pre = False

    def constant_in_time(self, expr: sp.Expr) -> bool:
        """Are all of ``expr``'s symbols parameters (or constants)?"""
        return all((v := self.model.variable(s.name)) is not None and v.is_parameter for s in expr.free_symbols)

    def expr(self, e: ast.Expr, env: Mapping[str, sp.Expr] | None = None) -> sp.Expr:
        if isinstance(e, ast.Number):
            return _number(e)
        if isinstance(e, ast.Bool):
            return sp.true if e.value else sp.false
        if isinstance(e, ast.String):
            self.sink.add("strings cannot be used in equations", e.span)
            return sp.Integer(0)
        if isinstance(e, ast.ComponentRef):
            return self.reference(e, env)
        if isinstance(e, ast.UnaryOp):
            a = self.expr(e.operand, env)
            return -a if e.op == "-" else a if e.op == "+" else sp.Not(a)
        if isinstance(e, ast.BinaryOp):
            a, b = self.expr(e.left, env), self.expr(e.right, env)
            op = e.op.lstrip(".") if e.op.startswith(".") and len(e.op) > 1 else e.op
            if op not in _BINARY:
                raise AssertionError(op)
            if op == "^" and a.is_Number and b.is_Number:
                return self.constant_power(a, b, e.span)
            return _BINARY[op](a, b)
        if isinstance(e, ast.IfExpr):
            return self.if_expression(e, env)
        if isinstance(e, ast.ArrayLit):
            self.not_inlinable("array values can only be given to parameter arrays", e.span)
            return sp.Integer(0)
        if isinstance(e, ast.Call):
            return self.call(e, env)
        if self._inlining and isinstance(e, (ast.MatrixLit, ast.Range, ast.Comprehension)):
            raise NotInlinable
        raise TypeError(type(e).__name__)

    def if_expression(self, e: ast.IfExpr, env) -> sp.Expr:
        """``if c then a elseif ... else b`` as a Piecewise; a branch whose condition is decided
        (false, or true: the branches after it) is not converted, so that a recursive function
        inlined with constant arguments (``if x > 0 then x*fac(x - 1) else 1``) ends."""
        pieces = []
        for cond, v in e.branches:
            c = self.expr(cond, env)
            if c == sp.false:
                continue
            pieces.append((self.expr(v, env), c))
            if c == sp.true:
                return sp.Piecewise(*pieces)
        pieces.append((self.expr(e.else_, env), sp.true))
        return sp.Piecewise(*pieces)

    def not_inlinable(self, message: str, span: Span) -> None:
        """Inside a function being inlined: it cannot be (:class:`NotInlinable`); elsewhere an error."""
        if self._inlining:
            raise NotInlinable
        self.sink.add(message, span)

    def constant_power(self, a: sp.Expr, b: sp.Expr, span) -> sp.Expr:
        """``a^b`` of two numbers, folded only if the result is a number (a tower such as
        10^(10^10) would take sympy's exact arithmetic hours and gigabytes): else an error here."""
        fa, fb = float(a), float(b)
        if fa == 0 and fb < 0:
            why = "is infinite (zero to a negative power)"
        elif fa != 0 and fb * math.log10(abs(fa)) > MAX_DECIMAL_EXPONENT:
            why = f"is larger than the largest number (about 1e{MAX_DECIMAL_EXPONENT})"
        elif fa < 0 and not fb.is_integer():
            why = "is not a real number (a negative number to a fractional power)"
        else:
            return a ** b
        self.sink.add(f"the constant {_short(a)}^{_short(b)} {why}", span)
        return sp.Integer(0)

    def reference(self, e: ast.ComponentRef, env) -> sp.Expr:
        name = e.parts[0].name if len(e.parts) == 1 else e.dotted
        if env is not None and name in env:
            value = env[name]
            if isinstance(value, np.ndarray):
                return self.element(value, e, env)
            return value
        if name == "time":
            return TIME
        if name in self.constants:
            return self.constants[name]
        if name in self.strings:
            self.sink.add(f"'{name}' is a String: strings cannot be used in equations", e.span)
            return sp.Integer(0)
        return var_symbol(name)

    def element(self, value: np.ndarray, e: ast.ComponentRef, env) -> sp.Expr:
        """``c[i]`` (``A[i, j]``) of an array input of a function being inlined."""
        part = e.parts[0]
        if len(part.subscripts) != value.ndim:
            what = "whole-array expressions" if not part.subscripts else "slices"
            self.not_inlinable(f"{what} of the array '{part.name}' are not supported in functions yet: "
                               f"use its elements ({part.name}[i]) in a for-loop", e.span)
            return sp.Integer(0)
        index = self._index(part, value.shape, e, env)
        if index is None:
            return sp.Integer(0)
        if value[index] is None:
            self.sink.add(f"'{part.name}[{', '.join(str(k + 1) for k in index)}]' is read before it is assigned",
                          e.span)
            return sp.Integer(0)
        return value[index]

    def argument(self, a: ast.Expr, env):
        """An argument of a user function: a scalar, or an array ({...} or an array input passed on)."""
        if isinstance(a, ast.ArrayLit):
            return np.array([self.argument(x, env) for x in a.elements], dtype=object)
        if isinstance(a, ast.MatrixLit) and all(not isinstance(x, (ast.ArrayLit, ast.MatrixLit))
                                                for row in a.rows for x in row):
            # [a, b; c, d] of scalars: a matrix, row by row (10.4.2)
            return np.array([[self.expr(x, env) for x in row] for row in a.rows], dtype=object)
        if isinstance(a, ast.ComponentRef) and len(a.parts) == 1 and not a.parts[0].subscripts \
                and env is not None and isinstance(env.get(a.parts[0].name), np.ndarray):
            return env[a.parts[0].name]
        return self.expr(a, env)

    def array_call(self, e: ast.Call, env) -> sp.Expr | None:
        """``size(c, k)``, ``sum(c)`` and ``product(c)`` of an array input inside a function."""
        if e.name not in ("size", "sum", "product") or not e.args:
            return None
        value = self.argument(e.args[0], env)
        if not isinstance(value, np.ndarray):
            return None
        if e.name != "size":
            return sp.Add(*value.ravel()) if e.name == "sum" else sp.Mul(*value.ravel())
        k = self.expr(e.args[1], env) if len(e.args) == 2 else None
        if k is None or not k.is_Integer or not 1 <= int(k) <= value.ndim:
            self.sink.add(f"size(a, k) needs a dimension k from 1 to {value.ndim}", e.span)
            return sp.Integer(0)
        return sp.Integer(value.shape[int(k) - 1])

    def call(self, e: ast.Call, env) -> sp.Expr:
        name = e.name
        if name == "table1D":
            return self.table(e, env)
        if name == "table2D":
            return self.table2d(e, env)
        folded = self.array_call(e, env) if env is not None else None
        if folded is not None:
            return folded
        if name in self.functions:
            return self.inline(self.functions[name], [self.argument(a, env) for a in e.args], e)
        if name == "noEvent":
            self.no_event += 1
        try:
            args = [self.expr(a, env) for a in e.args]
        finally:
            self.no_event -= name == "noEvent"
        if name == "der":
            return self.derivative(args[0], e.span)
        if name == "delay":
            return self.delay(args, e)
        if name in ("min", "max") and len(args) == 2:
            return (piecewise_min if name == "min" else piecewise_max)(args[0], args[1], self.constant_in_time)
        if name in _BUILTIN_CALLS:
            return _BUILTIN_CALLS[name](args)
        if name in _EVENT_CALLS:
            return self.event_call(name, args, e)
        if name in _INTEGER_CALLS:
            return self.integer_call(name, args, e)
        if name in _FUNCTIONS:
            return _FUNCTIONS[name](args[0])
        func = self.functions.get(name)
        if func is None:
            self.sink.add(f"unknown function '{name}'", e.span)
            return sp.Integer(0)
        return self.inline(func, args, e)

    def delay(self, args: list, e: ast.Call) -> sp.Expr:
        """``delay(expr, delayTime[, delayMax])`` (Modelica 3.7.4.1): delayTime a parameter
        expression, or any expression with delayMax one; both at least 0 where they are numbers."""
        if self.in_when:
            self.sink.add("delay() in a when-clause is not supported: its value at the event is not kept", e.span)
            return sp.Integer(0)
        bounds = args[2:] if len(args) == 3 else args[1:2]
        varying = sorted(s.name for b in bounds for s in b.free_symbols if not self.constant_in_time(s))
        if varying:
            which = "delayMax" if len(args) == 3 else "delayTime"
            self.sink.add(f"the {which} of delay() must be a parameter expression ('{varying[0]}' is a variable)"
                          + ("" if len(args) == 3 else ": give delayMax, delay(expr, delayTime, delayMax), for a "
                             "delay time that varies"), e.span)
            return sp.Integer(0)
        negative = [b for b in args[1:] if b.is_number and float(b) < 0]
        if negative:
            self.sink.add(f"the delay time of delay() must be at least 0, not {float(negative[0]):g}", e.span)
            return sp.Integer(0)
        if len(args) == 3 and args[1].is_number and args[2].is_number and float(args[1]) > float(args[2]):
            self.sink.add(f"the delayTime of delay() ({float(args[1]):g}) exceeds its delayMax "
                          f"({float(args[2]):g})", e.span)
            return sp.Integer(0)
        self.delays += 1
        place = f"{Path(e.span.file).name}:{e.span.line}" if e.span is not None and e.span.file else "?"
        return delay_of(self.delays - 1, TIME, tuple(args), place)

    def integer_call(self, name: str, args: list, e: ast.Call) -> sp.Expr:
        """``floor``, ``ceil``, ``integer``, ``div``, ``mod``, ``rem`` (Modelica 3.7.1): exact where
        their arguments change at events only (parameters, Integer, Boolean and discrete variables,
        variables assigned in when-clauses, pre()), under noEvent() and in a value a when-clause
        sets at its event; elsewhere, of a continuous variable or time, they would generate events
        where their value jumps, which is refused."""
        wanted = _INTEGER_CALLS[name]
        if len(args) != wanted:
            self.sink.add(f"'{name}()' takes {wanted} argument{'s' if wanted != 1 else ''}, {len(args)} given", e.span)
            return sp.Integer(0)
        continuous = sorted(s.name for a in args for s in a.free_symbols if not self.changes_at_events_only(s))
        if continuous and not (self.no_event or self.in_action):
            self.sink.add(f"'{name}()' of '{continuous[0]}', which changes continuously, is not supported: Modelica "
                          "generates an event wherever its value jumps. Use it on parameters, Integer or discrete "
                          f"variables (those when-clauses assign), or write noEvent({name}(...)) for its value "
                          "without events", e.span)
            return sp.Integer(0)
        a = args[0]
        if name in ("floor", "integer"):
            return StepFloor(a)
        if name == "ceil":
            return StepCeiling(a)
        b = args[1]
        if name == "mod":
            return a - StepFloor(a / b) * b
        truncated = StepSign(a / b) * StepFloor(sp.Abs(a / b))      # toward zero
        return truncated if name == "div" else a - truncated * b

    def changes_at_events_only(self, s: sp.Symbol) -> bool:
        """Whether the symbol ``s`` keeps its value between events (a parameter, constant, discrete
        variable, pre(), a sample or initial() flag)."""
        if self._event_only is None:
            assigned = {a.target for w in self.model.whens for _, acts in w.branches for a in acts
                        if a.kind == "assign"} | {n for p in self.model.partitions for n in p.variables}
            self._event_only = (set(self.discrete) | assigned | set(self.constants)
                                | {v.name for v in self.model.variables if v.is_parameter})
        name = s.name
        return (name in self._event_only or name.startswith("pre(") or name.startswith("_sample")
                or s in (INITIAL, TERMINAL))

    def event_call(self, name: str, args: list, e: ast.Call) -> sp.Basic:
        """``pre(v)`` (the symbol ``pre(v)``; outside when-clauses v itself, which it equals between
        events), ``edge(b)``, ``change(v)``, ``sample(start, interval)`` and ``terminal()``; the
        last four only in when-clauses."""
        if len(args) != _EVENT_CALLS[name]:
            self.sink.add(f"'{name}()' takes {_EVENT_CALLS[name]} argument{'s' if _EVENT_CALLS[name] != 1 else ''}, "
                          f"{len(args)} given", e.span)
            return sp.false
        if name != "pre" and not self.in_when:
            self.sink.add(f"'{name}()' can only be used in the condition of a when-clause", e.span)
            return sp.false
        if name == "terminal":
            return TERMINAL
        if name == "sample":
            return self.sample(args, e.span)
        a = args[0]
        if a.is_number or a in (sp.true, sp.false):
            return sp.false if name in ("edge", "change") else a
        if not isinstance(a, sp.Symbol) or is_der(a):
            self.sink.add(f"the argument of '{name}()' must be a variable", e.span)
            return sp.false
        pre = pre_symbol(a.name) if self.in_when or self.keep_pre else a
        if name == "pre":
            if not (self.in_when or self.keep_pre):
                self.pre_reads.append((a.name, e.span))
            return pre
        return sp.And(a, sp.Not(pre)) if name == "edge" else sp.Ne(a, pre)

    def sample(self, args: list, span: Span) -> sp.Symbol:
        start, interval = args
        bad = sorted(s.name for s in (start.free_symbols | interval.free_symbols)
                     if (v := self.model.variable(s.name)) is None or not v.is_parameter)
        if bad:
            self.sink.add(f"the start and interval of sample() must be parameter expressions ('{bad[0]}' is a "
                          "variable)", span)
        elif interval.is_number and float(interval) <= 0:
            self.sink.add(f"the interval of sample() must be positive, not {float(interval):g}", span)
        if (start, interval) not in self.samples:
            self.samples.append((start, interval))
        return sp.Symbol(f"_sample{self.samples.index((start, interval))}")

    def table(self, e: ast.Call, env) -> sp.Expr:
        """``table1D(x, {nodes}, {values})`` or ``table1D(x, "file.csv")`` (:mod:`.tables`)."""
        x = self.expr(e.args[0], env)
        try:
            if len(e.args) == 2 and isinstance(e.args[1], ast.String):
                path = Path(e.span.file).parent / e.args[1].value
                self.table_files.add(str(path))
                return tables.table(x, *tables.read_table_csv(path))
            lists = [self._numbers(a, env) for a in e.args[1:]]
            if None in lists:
                raise tables.TableError("the nodes and the values must be lists of numbers, "
                                        "e.g. {0, 1, 2, 3}, or a CSV file name")
            return tables.table(x, *lists)
        except tables.TableError as exc:
            self.sink.add(f"table1D: {exc}", e.span)
            return sp.Integer(0)

    def table2d(self, e: ast.Call, env) -> sp.Expr:
        """``table2D(x1, x2, {nodes 1}, {nodes 2}, {{values}, ...})`` or ``table2D(x1, x2, "f.csv")``."""
        x1, x2 = self.expr(e.args[0], env), self.expr(e.args[1], env)
        try:
            if len(e.args) == 3 and isinstance(e.args[2], ast.String):
                path = Path(e.span.file).parent / e.args[2].value
                self.table_files.add(str(path))
                return tables.table2d(x1, x2, *tables.read_table2d_csv(path))
            nodes = [self._numbers(a, env) for a in e.args[2:4]]
            rows = e.args[4].elements if isinstance(e.args[4], ast.ArrayLit) else None
            values = None if rows is None else [self._numbers(r, env) for r in rows]
            if None in nodes or values is None or None in values:
                raise tables.TableError("the nodes must be lists of numbers and the values a list of "
                                        "rows of numbers, e.g. {{1, 2}, {3, 4}}, or a CSV file name")
            return tables.table2d(x1, x2, *nodes, values)
        except tables.TableError as exc:
            self.sink.add(f"table2D: {exc}", e.span)
            return sp.Integer(0)

    def _numbers(self, a: ast.Expr, env) -> list[float] | None:
        """The numbers of an array literal (constants allowed), or None."""
        if not isinstance(a, ast.ArrayLit):
            return None
        values = [self.expr(v, env) for v in a.elements]
        if not all(v.is_number for v in values):
            return None
        return [float(v) for v in values]

    def derivative(self, a: sp.Expr, span: Span) -> sp.Expr:
        """der(expression): the total time derivative (der of a variable is its der symbol)."""
        out = sp.Integer(0)
        for sym in sorted(a.free_symbols, key=lambda s: s.name):
            if sym == TIME:
                out += sp.diff(a, sym)
                continue
            name = sym.name
            if name in self.discrete or name in self.constants:
                continue
            var = self.model.variable(name)
            if var is not None and var.is_parameter:
                continue
            if is_der(sym):
                self.sink.add("der(der(x)) is not supported: introduce a variable for der(x)", span)
                continue
            out += sp.diff(a, sym) * der_symbol(name)
        return out

    def inline(self, func: FlatFunction, args: list[sp.Expr], call: ast.Call) -> sp.Expr:
        """The output ``call.output`` of ``func`` at ``args``: its algorithm run symbolically, or,
        where the model's values decide it (:class:`NotInlinable`), a call of the numeric function
        compiled from it (:func:`.numeric_calls.make_call`)."""
        if func.external is not None:
            return numeric_calls.make_call(self, func, args, call)
        sink, asserts, trial = self.sink, len(self.function_asserts), DiagnosticSink()
        self.sink = trial
        try:
            value = self._inline(func, args, call)
        except NotInlinable:
            value = None
        finally:
            self.sink = sink
        if value is None:
            del self.function_asserts[asserts:]
            return numeric_calls.make_call(self, func, args, call)
        sink.items.extend(trial.items)
        return value

    def _inline(self, func: FlatFunction, args: list[sp.Expr], call: ast.Call) -> sp.Expr:
        env = self.run_function(func, args, call)
        if env is None:
            return sp.Integer(0)
        out = func.outputs[call.output] if call.output < len(func.outputs) else None
        value = env.get(out) if out is not None else None
        if isinstance(value, np.ndarray):
            value = value[call.element] if len(call.element) == value.ndim else None
        if value is None:
            what = f"'{out}'" + (f" (element {[k + 1 for k in call.element]})" if call.element else "")
            self.sink.add(f"function '{func.name}' does not assign its output {what} on every path", call.span)
            return sp.Integer(0)
        return value

    def run_function(self, func: FlatFunction, args: list[sp.Expr], call: ast.Call) -> dict | None:
        """The values of ``func``'s variables after its algorithm, run on ``args`` (None after
        reporting a problem of the call)."""
        if self._inline_depth > 20:
            self.sink.add(f"function '{func.name}' calls itself recursively; recursion cannot be inlined",
                          call.span)
            return None
        env: dict[str, sp.Expr] = {}
        names = [n for n, _ in func.inputs]
        if len(args) > len(names):
            self.sink.add(f"'{func.name}' takes {len(names)} inputs, {len(args)} given", call.span)
            return None
        for (name, default), value in zip(func.inputs, args):
            env[name] = value
        for named in call.named_args:
            if named.name not in names:
                self.sink.add(f"'{func.name}' has no input '{named.name}'{suggest(named.name, names)}", named.span)
                continue
            env[named.name] = self.argument(named.value, None)      # (an array too: A = {1, 2, 3})
        if not self._array_inputs_fit(func, env, call):
            return None
        self._inline_depth += 1
        self._inlining.append(function_asserts.InlineContext(func.name, call.span))
        try:
            for name, default in func.inputs:
                if name not in env:
                    if default is None:
                        self.sink.add(f"input '{name}' of '{func.name}' is not given", call.span)
                        env[name] = sp.Integer(0)
                    else:
                        env[name] = self.expr(default, env)
            for name, dims in func.array_variables:       # array outputs and locals, unassigned
                shape = tuple(self._dimension(d, env, name) for d in dims)
                if None in shape:
                    return None
                env[name] = np.full(shape, None, dtype=object)
            for name, init in func.locals:
                if init is not None:
                    env[name] = self.argument(init, env)
            self.statements(func.algorithm, env)
        finally:
            self._inline_depth -= 1
            self._inlining.pop()
        return env

    def statements(self, stmts, env: dict[str, sp.Expr]) -> None:
        for s in stmts:
            if isinstance(s, ast.Assignment):
                self._assign(s, env)
                continue
            if isinstance(s, ast.ForStatement):
                self._for_loop(s.indices, s.body, env)
                continue
            if isinstance(s, ast.WhileStatement):
                self._while_loop(s, env)
                continue
            if isinstance(s, ast.TupleAssignment):
                self._tuple_assignment(s, env)
                continue
            if isinstance(s, (ast.Break, ast.Return)):
                raise NotInlinable
            if isinstance(s, ast.CallStatement):
                found = function_asserts.assertion(self, s, env, self._inlining[-1], self.sink)
                if found is not None:
                    self.function_asserts.append(found)
                continue
            # if-statement: run every branch on a copy, merge assigned values with Piecewise
            branch_envs = []
            conds = []
            for cond, body in s.branches:
                conds.append(self.expr(cond, env))
                guard = sp.And(conds[-1], *[sp.Not(c) for c in conds[:-1]])
                branch_envs.append(self._branch(body, env, guard))
            else_env = self._branch(s.else_, env, sp.And(*[sp.Not(c) for c in conds]))
            _merge_branches(env, conds, branch_envs, else_env)

    def _branch(self, body, env: dict, guard: sp.Basic) -> dict:
        """The values after one branch of an if-statement (run on a copy of ``env``); the assert
        statements in it hold where ``guard`` is true."""
        local = dict(env)
        where = self._inlining[-1]
        self._inlining[-1] = replace(where, path=where.path + (guard,))
        try:
            self.statements(body, local)
        finally:
            self._inlining[-1] = where
        return local


    def _array_inputs_fit(self, func: FlatFunction, env: dict, call: ast.Call) -> bool:
        """Whether each array input is given an array of its declared size (and no other input one)."""
        declared = dict(func.array_inputs)
        for name, _ in func.inputs:
            value = env.get(name)
            if name not in declared:
                if isinstance(value, np.ndarray):
                    self.sink.add(f"input '{name}' of '{func.name}' is a scalar, given an array", call.span)
                    return False
                continue
            if value is not None and not isinstance(value, np.ndarray):
                self.sink.add(f"input '{name}' of '{func.name}' is an array, given a scalar", call.span)
                return False
            dims = declared[name]
            if value is None or len(dims) != value.ndim:
                if value is not None:
                    self.sink.add(f"input '{name}' of '{func.name}' has {len(dims)} dimension(s), given "
                                  f"{value.ndim}", call.span)
                    return False
                continue
            for d, size in zip(dims, value.shape):
                if isinstance(d, ast.ComponentRef) and d.dotted == ":":
                    continue
                want = self.expr(d, env)
                if want.is_Number and int(want) != size:
                    self.sink.add(f"input '{name}' of '{func.name}' has the size {int(want)}, given {size}",
                                  call.span)
                    return False
        return True

    def _assign(self, s: ast.Assignment, env: dict) -> None:
        """``v := e``; ``y[i] := e`` of an array output or local (the array copied, so that the
        branches of an if-statement keep their own); ``y := {...}`` of a whole array."""
        name, part = s.target.dotted, s.target.parts[-1]
        current = env.get(name)
        if not isinstance(current, np.ndarray):
            env[name] = self.expr(s.value, env)
            return
        if not part.subscripts:
            value = self.argument(s.value, env)
            if not isinstance(value, np.ndarray):
                raise NotInlinable
            if value.shape != current.shape:
                self.sink.add(f"'{name}' is an array of size {list(current.shape)}: assign it an array of that "
                              "size ({...}) or its elements", s.span)
                return
            env[name] = value
            return
        index = self._index(part, current.shape, s.target, env)
        if index is not None:
            updated = current.copy()
            updated[index] = self.expr(s.value, env)
            env[name] = updated

    def _index(self, part: ast.RefPart, shape, ref, env) -> tuple | None:
        """The 0-based index of ``part``'s subscripts into an array of ``shape`` (None after reporting)."""
        if len(part.subscripts) != len(shape) or any(
                isinstance(sub, ast.Range) or isinstance(sub, ast.ComponentRef) and sub.dotted == ":"
                for sub in part.subscripts):
            self.not_inlinable(f"'{part.name}' has {len(shape)} dimension(s): index every one "
                               "(slices are not supported in functions yet)", ref.span)
            return None
        index = []
        for sub, size in zip(part.subscripts, shape):
            k = self.expr(sub, env)
            if not (k.is_Integer or k.is_Float and float(k).is_integer()):
                self.not_inlinable(f"the index of '{part.name}' must be known when the function is inlined",
                                   sub.span)
                return None
            if not 1 <= int(k) <= size:
                self.sink.add(f"index {int(k)} of '{part.name}' is out of its bounds 1..{size}", sub.span)
                return None
            index.append(int(k) - 1)
        return tuple(index)

    def _tuple_assignment(self, s: ast.TupleAssignment, env: dict[str, sp.Expr]) -> None:
        """``(a, b) := f(x)``: the function's outputs, in order, into the targets given."""
        func = self.functions.get(s.call.name)
        if func is None:
            self.sink.add(f"(a, b) := {s.call.name}(...): '{s.call.name}' is not a function with several outputs",
                          s.call.span)
            return
        if len(s.targets) > len(func.outputs):
            self.sink.add(f"'{func.name}' has {len(func.outputs)} output(s), {len(s.targets)} are taken here", s.span)
            return
        args = [self.argument(a, env) for a in s.call.args]
        local = self.run_function(func, args, s.call)
        for target, out in zip(s.targets, func.outputs):
            if target is None or local is None:
                continue
            if out not in local:
                self.sink.add(f"function '{func.name}' does not assign its output '{out}' on every path", s.span)
                continue
            env[target.dotted] = local[out]

    def _for_loop(self, indices, body, env: dict[str, sp.Expr]) -> None:
        """``for i in a:b loop ... end for``, run once per value of ``i``: its range must be known
        when the function is inlined (numbers, constants, sizes)."""
        index, rest = indices[0], indices[1:]
        values = self._range_values(index, env)
        if values is None:
            return
        saved = env.get(index.name)
        for value in values:
            env[index.name] = value
            if rest:
                self._for_loop(rest, body, env)
            else:
                self.statements(body, env)
        if saved is None:
            env.pop(index.name, None)
        else:
            env[index.name] = saved

    def _dimension(self, d: ast.Expr, env: dict, name: str) -> int | None:
        """The size ``d`` of a function's array ``name``, a number when the function is inlined: an
        input it depends on may be a parameter (``f(n)`` for ``output Real p[n]``), whose value sizes
        the model's arrays as well (through the bindings of parameters bound to parameters)."""
        value = self.expr(d, env)
        for _ in range(PARAMETER_CHAIN):
            if value.is_number:
                return int(value)
            bound = {}
            for s in value.free_symbols:
                var = self.model.variable(s.name)
                if var is not None and var.is_parameter and var.binding is not None:
                    bound[s] = self.expr(var.binding)
            if not bound:
                break
            value = value.xreplace(bound)
        self.not_inlinable(f"the size of the array '{name}' must be known when the function is inlined (numbers, "
                           "constants, parameters)", d.span)
        return None

    def _range_values(self, index: ast.ForIndex, env=None) -> list | None:
        r = index.range
        if isinstance(r, ast.Range):
            bounds = [self.expr(e, env) if e is not None else sp.Integer(1) for e in (r.start, r.step, r.stop)]
            if not all(b.is_number for b in bounds):
                self.not_inlinable(f"the range of the for-loop over '{index.name}' must be known when the function is "
                              "inlined (numbers, constants, parameters)", r.span)
                return None
            start, step, stop = (sp.nsimplify(b) for b in bounds)
            count = int(sp.floor((stop - start) / step)) + 1 if step != 0 else 0
            return [start + k * step for k in range(max(count, 0))]
        self.sink.add(f"the for-loop over '{index.name}' needs a range a:b", getattr(r, "span", index.span))
        return None

    def _while_loop(self, s: ast.WhileStatement, env: dict[str, sp.Expr]) -> None:
        """``while c loop ... end while``, run while ``c`` is true: ``c`` must be decided when the
        function is inlined (a counter, not a value of the model's variables)."""
        for _ in range(MAX_WHILE_ITERATIONS):
            condition = self.expr(s.condition, env)
            if condition is sp.false:
                return
            if condition is not sp.true:
                self.not_inlinable("the condition of this while-loop depends on the model's variables: the function "
                              "cannot be inlined (only loops whose condition is decided by numbers and counters)",
                              s.span)
                return
            self.statements(s.body, env)
        self.sink.add(f"this while-loop runs more than {MAX_WHILE_ITERATIONS} times", s.span)


#: the most iterations of a while-loop executed when a function is inlined
MAX_WHILE_ITERATIONS = 100_000


def _merge_branches(env: dict, conds: list, branch_envs: list[dict], else_env: dict) -> None:
    """The values an if-statement assigns, as ``Piecewise`` over its conditions, into ``env``."""
    assigned = set()
    for local in branch_envs + [else_env]:
        assigned.update(k for k in local if local.get(k) is not env.get(k))
    for name in sorted(assigned):
        if any(isinstance(local.get(name), np.ndarray) for local in branch_envs + [else_env, env]):
            env[name] = _merge_arrays(name, env, conds, branch_envs, else_env)
            continue
        if all(name in local for local in branch_envs) and name in else_env:
            pieces = [(local[name], cond) for cond, local in zip(conds, branch_envs)]
            pieces.append((else_env[name], sp.true))
        elif name in env:
            # assigned on some paths only: the others keep the value from before
            pieces = [(local.get(name, env[name]), cond) for cond, local in zip(conds, branch_envs)]
            pieces.append((else_env.get(name, env[name]), sp.true))
        else:
            continue        # assigned on some paths only and undefined before: left undefined
        env[name] = sp.Piecewise(*pieces)


def _merge_arrays(name: str, env: dict, conds: list, branch_envs: list[dict], else_env: dict) -> np.ndarray:
    """An array an if-statement assigns elements of: each element a ``Piecewise`` over the
    conditions (an element no path assigns stays unassigned)."""
    before = env[name]
    out = before.copy()
    for k in np.ndindex(before.shape):
        values = [local[name][k] for local in branch_envs] + [else_env[name][k]]
        if all(v is before[k] for v in values):
            continue
        if any(v is None for v in values):
            out[k] = None            # assigned on some paths only, and not before: unassigned
            continue
        out[k] = sp.Piecewise(*[(v, c) for v, c in zip(values, conds)], (values[-1], sp.true))
    return out


def _is_logical(e) -> bool:
    return isinstance(e, (sp.core.relational.Relational, BooleanFunction, BooleanAtom))


def _evaluate_constant(expr: sp.Expr) -> float | None:
    if isinstance(expr, BooleanAtom):           # a Boolean parameter's value: true is 1, false 0
        return 1.0 if expr == sp.true else 0.0
    if expr.free_symbols or numeric_calls.makes_objects(expr):
        return None
    try:
        value = complex(expr.evalf())
    except (TypeError, ValueError):
        return None
    if value.imag != 0:
        return None
    return value.real


def to_symbolic(model: FlatModel) -> SymbolicModel:
    """Convert a flat model (see the module docstring)."""
    sink = DiagnosticSink()
    variables = {v.name: v for v in model.variables}
    discrete = frozenset(v.name for v in model.variables
                         if v.variability == "discrete" or v.type in ("Integer", "Boolean"))
    conv = _Converter(model, sink, {}, discrete)
    _define_constants(model, conv, sink)
    free, values, dependent_raw = _parameters(model, conv, sink)
    known = set(free)
    dependent = _order_dependent(dependent_raw, known, variables, sink)
    inputs = tuple(v.name for v in model.variables if v.causality == "input" and v.top_level
                   and not v.is_parameter)
    outputs = tuple(v.name for v in model.variables if v.causality == "output" and v.top_level
                    and not v.is_parameter)
    unknowns = tuple(v.name for v in model.variables
                     if not v.is_parameter and v.name not in inputs and v.type != "String")
    booleans = {v.name for v in model.variables if v.type == "Boolean" and not v.is_parameter}
    level, model_equations = discrete_equations.split(model, conv.with_pre, sink)
    equations = _equations(model_equations, conv, sink, booleans)
    discrete = discrete - conv.defined_booleans           # b = x > 0: an algebraic variable, 1 or 0
    discrete = discrete - _piecewise_constant(equations, discrete, set(free) | {n for n, _ in dependent})
    boolean_starts, initial_equations, boolean_conditions = _boolean_initial_values(model, conv, sink)
    conv.keep_pre = True                                  # pre(d) there: resolved by initial_pre
    initial = _equations(initial_equations, conv, sink) + boolean_conditions
    conv.keep_pre = False
    computed_parameters = {eq.lhs.args[0].dotted for eq in model.equations if eq.origin == COMPUTED}
    starts = _starts(model, conv, known | computed_parameters, sink)
    starts.update(boolean_starts)
    clocked = clock_equations.clauses(model, conv, sink)
    hybrid, held = hybrid_part(model, conv, sink,
                               level + function_asserts.clauses(conv.function_asserts) + clocked)
    if hybrid is not None:
        equations += held
        discrete = discrete - set(hybrid.discrete_states)
        starts.update({n: sp.Integer(0) for n in hybrid.discrete_states if n not in starts})
    computed = set(conv.discrete) - set(discrete) - set(hybrid.discrete_states if hybrid is not None else ())
    initial = initial_pre.resolve(initial, model, computed, starts, sink)
    sink.raise_if_any()
    used = _symbols_in((equations, initial, dependent, tuple(starts.values()), hybrid))
    warnings = start_only_parameters(model, values, used)
    return SymbolicModel(name=model.name, file=model.file, unknowns=unknowns, inputs=inputs, outputs=outputs,
                         discrete=discrete, parameters=tuple(free), parameter_values=values,
                         dependent=tuple(dependent), equations=equations, initial_equations=initial,
                         variables=variables, starts=starts, inverse=model.inverse, description=model.description,
                         hybrid=hybrid, table_files=tuple(sorted(conv.table_files)), warnings=warnings,
                         pre_reads=tuple(conv.pre_reads))


def _define_constants(model: FlatModel, conv: _Converter, sink: DiagnosticSink) -> None:
    """The constants' values into ``conv.constants``, in declaration order; one that uses a constant
    declared after it (``R.useHeatPort = use``, fixed by a structural condition) once that one is known."""
    constants = conv.constants
    pending = [v for v in model.variables if v.variability == "constant" and v.type != "String"]
    while pending:
        names = {v.name for v in pending}
        waiting = []
        for v in pending:
            if v.binding is None:
                sink.add(f"constant '{v.name}' has no value", v.span)
                continue
            value = conv.expr(v.binding)
            later = {s.name for s in value.free_symbols} <= names
            if value.free_symbols and not later:
                sink.add(f"the value of constant '{v.name}' must not depend on variables or parameters: "
                         + ", ".join(sorted(s.name for s in value.free_symbols)), v.span)
            elif value.free_symbols:
                waiting.append(v)
            else:
                constants[v.name] = value
        if len(waiting) == len(pending):
            for v in waiting:
                sink.add(f"the value of constant '{v.name}' depends on itself", v.span)
            return
        pending = waiting


def _parameters(model: FlatModel, conv: _Converter, sink: DiagnosticSink):
    """Free parameters (a numeric value) and their values, and dependent ones (computed from others)."""
    free: list[str] = []
    values: dict[str, float] = {}
    dependent_raw: dict[str, sp.Expr] = {}
    for v in model.variables:
        if v.variability != "parameter" or v.type == "String":     # a String is a label, never a number
            continue
        expr = v.binding
        if expr is None:
            expr = v.attr("start")
            if expr is None:
                sink.add(f"parameter '{v.name}' has no value: give it one, e.g. "
                         f"parameter Real {v.name.rpartition('.')[2]} = ...;", v.span)
                continue
        value = conv.expr(expr)
        number = _evaluate_constant(value)
        if number is not None:
            free.append(v.name)
            values[v.name] = number
        else:
            dependent_raw[v.name] = value
    return free, values, dependent_raw


def _symbols_in(obj, depth: int = 0) -> set[str]:
    """The names of the sympy symbols anywhere in ``obj`` (expressions, and the tuples, dicts and
    dataclasses that hold them: equations, when-clauses)."""
    if isinstance(obj, sp.Basic):
        return {str(s) for s in obj.free_symbols}
    if depth > _SYMBOL_DEPTH or obj is None or isinstance(obj, (str, int, float, bool)):
        return set()
    if isinstance(obj, dict):
        obj = tuple(obj.values())
    elif hasattr(obj, "__dataclass_fields__"):
        obj = tuple(getattr(obj, f) for f in obj.__dataclass_fields__)
    if isinstance(obj, (tuple, list, set, frozenset)):
        return set().union(*(_symbols_in(item, depth + 1) for item in obj)) if obj else set()
    return set()


#: how deep ``_symbols_in`` looks into nested containers
_SYMBOL_DEPTH = 8


def start_only_parameters(model: FlatModel, values: Mapping[str, float], used: set[str]) -> tuple[Diagnostic, ...]:
    """A warning for each parameter that the model uses (``used``) and that has a start value and no
    value (the MSL's ``parameter SI.Time T(start = 1)`` of FirstOrder, left unset): its start value is
    its value, as in Modelica tools, which warn in the same way."""
    out = []
    for v in model.variables:
        if v.variability != "parameter" or v.type == "String" or v.binding is not None or v.attr("start") is None:
            continue
        if v.name not in used and not v.top_level:      # (the MSL 3 name freqHz of a Sine given f)
            continue
        owner, _, leaf = v.name.rpartition(".")
        value = f"{values[v.name]:g}" if v.name in values else "..."
        hint = f"{owner}({leaf} = {value})" if owner else f"{leaf} = {value}"
        out.append(Diagnostic(f"parameter '{v.name}' has no value: its start value {value} is used (give it "
                              f"a value: {hint})", v.span, severity="warning"))
    return tuple(out)


def _order_dependent(dependent_raw: dict, known: set[str], variables, sink: DiagnosticSink) -> list:
    """Dependent parameters in evaluation order (``known`` grows with them); references to
    variables and cycles are reported."""
    dependent: list[tuple[str, sp.Expr]] = []
    pending = dict(dependent_raw)
    while pending:
        progressed = False
        for name, expr in list(pending.items()):
            deps = {s.name for s in expr.free_symbols}
            bad = [d for d in deps if d not in known and d not in pending]
            if bad:
                sink.add(f"parameter '{name}' depends on '{sorted(bad)[0]}', which is not a parameter",
                         variables[name].span)
                del pending[name]
                progressed = True
                continue
            if deps <= known:
                dependent.append((name, expr))
                known.add(name)
                del pending[name]
                progressed = True
        if not progressed:
            cycle = ", ".join(sorted(pending))
            sink.add(f"parameters depend on each other in a cycle: {cycle}", variables[sorted(pending)[0]].span)
            break
    return dependent


def _equations(eqs: tuple[FlatEquation, ...], conv: _Converter, sink: DiagnosticSink,
               booleans: set[str] | None = None) -> tuple[SymEquation, ...]:
    """The residuals; ``b = <condition>`` of a Boolean variable b (in ``booleans``, which keeps
    those so defined and loses the others) is ``b = if condition then 1 else 0``."""
    out = []
    conditions: dict[sp.Symbol, sp.Basic] = {}
    for eq in eqs:
        lhs, rhs = conv.expr(eq.lhs), _logical_if(conv.expr(eq.rhs))
        if _is_logical(rhs) and isinstance(lhs, sp.Symbol) and booleans is not None and lhs.name in booleans:
            booleans.discard(lhs.name)
            conv.defined_booleans.add(lhs.name)
            conditions[lhs] = (rhs, len(out))
            rhs = as_number(rhs)
        elif isinstance(lhs, sp.Symbol) and lhs.name.startswith("pre(") and _is_logical(rhs):
            rhs = as_number(rhs)                          # an initial equation pre(b) = false
        elif _is_logical(lhs) or _is_logical(rhs):
            sink.add("an equation cannot equate logical (Boolean) expressions", eq.span)
            continue
        out.append(SymEquation(residual=sp.sympify(lhs - rhs), span=eq.span, text=eq.text, origin=eq.origin))
    if booleans is not None:
        _boolean_aliases(out, conditions, booleans, conv)
    _check_boolean_loops(conditions, out, {name for name, _ in conv.pre_reads}, sink)
    return tuple(_with_conditions(out, conditions))


def _symbol_pair(residual: sp.Expr) -> tuple[sp.Symbol, sp.Symbol] | None:
    """(b, a) where the residual is ``b - a`` of two variables, else None."""
    if not isinstance(residual, sp.Add) or len(residual.args) != 2:
        return None
    neg = [a for a in residual.args if a.could_extract_minus_sign()]
    pos = [a for a in residual.args if not a.could_extract_minus_sign()]
    if len(neg) != 1 or len(pos) != 1 or not isinstance(pos[0], sp.Symbol) or not isinstance(-neg[0], sp.Symbol):
        return None
    return pos[0], -neg[0]


def _boolean_aliases(eqs: list[SymEquation], conditions: dict, booleans: set[str], conv: _Converter) -> None:
    """``b = a`` of two Booleans where a is defined by a condition (``a = time > 0.5``, or a connect()
    of Boolean ports): b is defined by a's condition too (into ``conditions``), as if written out."""
    pending = {k: pair for k, eq in enumerate(eqs) if (pair := _symbol_pair(eq.residual)) is not None}
    changed = True
    while changed:
        changed = False
        for k, (b, a) in list(pending.items()):
            for lhs, rhs in ((b, a), (a, b)):
                if rhs in conditions and lhs not in conditions and lhs.name in booleans:
                    booleans.discard(lhs.name)
                    conv.defined_booleans.add(lhs.name)
                    conditions[lhs] = (rhs, k)
                    del pending[k]
                    changed = True
                    break


def _check_boolean_loops(conditions: dict, eqs: list[SymEquation], pre_read: set[str],
                         sink: DiagnosticSink) -> None:
    """Booleans defined through each other in a loop (``y = not pre(y) and u > 0.8 or pre(y) and u >=
    0.2``, a latch or flip-flop): pre(v) outside when-clauses is read as v, so such a loop has as
    many solutions as the memory it stands for (and without pre() it has no unique one at all)."""
    names = list(conditions)
    index = {b: i for i, b in enumerate(names)}
    rows, cols = [], []
    for b, (cond, _) in conditions.items():
        for s in cond.free_symbols & set(index):
            rows.append(index[b])
            cols.append(index[s])
    n = len(names)
    _, labels = connected_components(csr_matrix(([1] * len(rows), (rows, cols)), shape=(n, n)),
                                     directed=True, connection="strong")
    for label in sorted(set(labels)):
        loop = [names[i] for i in range(n) if labels[i] == label]
        if len(loop) == 1 and loop[0] not in conditions[loop[0]][0].free_symbols:
            continue
        which = ", ".join(sorted(b.name for b in loop))
        first = min(loop, key=lambda b: conditions[b][1])
        with_pre = sorted(b.name for b in loop if b.name in pre_read)
        if with_pre:
            v = with_pre[0]
            why = (f"a loop of several variables through pre() needs the event iteration to solve them together "
                   f"from pre({v}), which is not supported yet (one variable defined from its own pre() is: y = not "
                   f"pre(y) and u > uHigh or pre(y) and u >= uLow); assign '{v}' in a when-clause instead (when u > "
                   f"uHigh then {v} = true; elsewhen u < uLow then {v} = false; end when;)")
        else:
            v = min(b.name for b in loop)
            why = (f"such a loop has no unique solution: write pre({v}) for its value before the event (a latch: "
                   f"{v} = pre({v}) or c), or assign it in a when-clause")
        what = (f"the Boolean '{which}' is defined through itself" if len(loop) == 1 else
                f"the Booleans {which} are defined through each other in a loop")
        sink.add(f"{what} (pre(v) outside a when-clause is v once the event iteration settles): {why}",
                 eqs[conditions[first][1]].span)


def _piecewise_constant(equations, discrete: frozenset, parameters: set) -> set[str]:
    """The discrete variables an equation defines by an if-expression of constant values
    (``d = if x > 0.5 then 1 else 2``): algebraic variables that change only at the events of
    their relations, as an Integer or a discrete Real may."""
    out = set()
    for eq in equations:
        r = eq.residual
        if not isinstance(r, sp.Add):
            continue
        for d in (s for s in r.args if isinstance(s, sp.Symbol) and s.name in discrete):
            pw = d - r
            if isinstance(pw, sp.Piecewise) and all({x.name for x in v.free_symbols} <= parameters
                                                     for v, _ in pw.args):
                out.add(d.name)
    return out


def _logical_if(e: sp.Basic) -> sp.Basic:
    """An if-expression whose values are all truth values (``if fed and u <= 0.5 then false else
    true``, as an algorithm's Boolean assignments become) as the condition it is; anything else
    as it is."""
    if not isinstance(e, sp.Piecewise) or not all(_is_logical(v) for v, _ in e.args):
        return e
    value = e.args[-1][0] if e.args[-1][1] == sp.true else sp.false
    for v, c in reversed(e.args[:-1] if e.args[-1][1] == sp.true else e.args):
        value = sp.ITE(c, v, value)
    return value


def _with_conditions(eqs: list[SymEquation], conditions: dict) -> list[SymEquation]:
    """Where a Boolean b defined by ``b = <condition>`` (``conditions``: b -> (condition, the index
    of its equation)) is itself a condition (``if b then``), its condition in place of b (b's
    value is 1 or 0, not a truth value); b's own equation keeps it. Definitions that use each
    other (c = b and x > 0) are resolved first."""
    if not conditions:
        return eqs
    truth = {b: c for b, (c, _) in conditions.items()}
    for _ in range(len(truth)):
        truth = {b: c.xreplace(truth) for b, c in truth.items()}
    own = {k: b for b, (_, k) in conditions.items()}
    out = []
    for k, eq in enumerate(eqs):
        if k in own:            # b - (if condition then 1 else 0), with the other Booleans resolved
            residual = own[k] - as_number(truth[own[k]])
        else:
            residual = eq.residual.xreplace(truth)
        out.append(SymEquation(residual=residual, span=eq.span, text=eq.text, origin=eq.origin))
    return out


def _boolean_initial_values(model: FlatModel, conv: _Converter, sink: DiagnosticSink):
    """Initial equations ``b = true`` / ``b = false`` (or a Boolean parameter) of a Boolean variable
    b (Modelica by Example's ``initial equation heat = false;``): its value at the start, as its
    start value would give it; ``b = if T < Tset then true else false`` (a condition on the
    variables) is an initial equation ``b = 1 or 0`` of the initial system. ``(those values, the
    other initial equations, those conditions)``; b that an equation already defines is refused."""
    values, rest, conditions = {}, [], []
    for eq in model.initial_equations:
        lhs = conv.expr(eq.lhs)
        var = model.variable(lhs.name) if isinstance(lhs, sp.Symbol) else None
        of_pre = isinstance(eq.lhs, ast.Call) and eq.lhs.func.dotted == "pre"
        if var is None or var.type != "Boolean" or var.is_parameter or (of_pre and var.name in conv.defined_booleans):
            rest.append(eq)                              # (pre(b) of a b an equation defines: initial_pre)
            continue
        value = _logical_if(conv.expr(eq.rhs))
        if lhs.name in conv.defined_booleans:
            sink.add(f"'{lhs.name}' is defined by an equation: an initial equation cannot also give it a "
                     "value (over-determined)", eq.span)
        elif isinstance(value, BooleanAtom):
            values[lhs.name] = sp.Integer(1 if value == sp.true else 0)
        elif conv.constant_in_time(value):           # a Boolean parameter (pre(y) = pre_y_start)
            values[lhs.name] = as_number(value)
        else:                                        # a condition: solved in the initial system
            conditions.append(SymEquation(residual=lhs - as_number(value), span=eq.span, text=eq.text))
    return values, tuple(rest), tuple(conditions)


def _starts(model: FlatModel, conv: _Converter, known: set[str], sink: DiagnosticSink) -> dict[str, sp.Expr]:
    """Start values of the variables, which must be computable from parameters (``known``; those
    the initial equations compute among them: ``Real z(start = q)``, q a parameter of fixed =
    false, starts z at q where z's start value is a condition of the initial system)."""
    starts: dict[str, sp.Expr] = {}
    for v in model.variables:
        if v.is_parameter:
            continue
        start = v.attr("start")
        if start is not None:
            value = conv.expr(start)
            bad = [s.name for s in value.free_symbols if s.name not in known]
            if bad:
                sink.add(f"the start value of '{v.name}' must be computable from parameters "
                         f"('{bad[0]}' is a variable)", start.span)
                continue
            starts[v.name] = as_number(value)
    return starts


def piecewise_conditions(expr: sp.Expr, events_only: bool = True) -> list[sp.Basic]:
    """The conditions of the ``Piecewise`` terms of ``expr`` (skipping those under ``NoEvent``)."""
    found: list[sp.Basic] = []

    def walk(e, hidden):
        if isinstance(e, NoEvent):
            hidden = True
        if isinstance(e, sp.Piecewise):
            for value, cond in e.args:
                if cond is not sp.true and not (events_only and hidden) and cond not in found:
                    found.append(cond)
        for a in e.args:
            if isinstance(a, sp.Basic):
                walk(a, hidden)

    walk(expr, False)
    return found
