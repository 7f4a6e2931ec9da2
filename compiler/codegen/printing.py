"""sympy → Python text: the NumPy printer of whole-array code, the plain-Python printer of the
solvers' one-point calls, the numba-compilable printer, and common subexpressions."""
from __future__ import annotations

import hashlib
from functools import lru_cache
from typing import Sequence

import sympy as sp
from sympy.printing.numpy import NumPyPrinter
from sympy.printing.precedence import PRECEDENCE

from .. import numeric_calls
from ..function_source import PREFIX
from ..symbolic import TIME, distinct_subexpressions, xreplace_shared
from .names import Names


class Printer(NumPyPrinter):
    """sympy → NumPy code with our identifiers; Piecewise as nested ``np.where``."""

    def __init__(self, names: Names, fast_powers: bool = False, zero_division_raises: bool = False):
        super().__init__({"fully_qualified_modules": True, "inline": True, "allow_unknown_functions": False})
        self.names = names
        #: powers of one base shared (``share_powers``) and a constant non-integer power as
        #: exp(e log b): the inverse module's whole-grid passes; the forward module's functions,
        #: which its solvers call at single points, keep pow as differentiated
        self.fast_powers = fast_powers
        #: code that runs where 1/0 raises but pow(0, -1) is inf (numba's Python error model, the
        #: forward module's compiled flavour): a reciprocal stays a power there
        self.zero_division_raises = zero_division_raises

    def _is_reciprocal(self, expr) -> bool:
        """``b**-k`` (k a positive integer), printed ``1/b**k``."""
        return (isinstance(expr, sp.Pow) and expr.exp.is_Integer and expr.exp.is_negative
                and not expr.base.is_Number and not self.zero_division_raises)

    def parenthesize(self, item, level, strict=False):
        if self._is_reciprocal(item):      # a quotient binds as a product does, not as a power
            text = self._print(item)
            prec = PRECEDENCE["Mul"]
            return f"({text})" if prec < level or (not strict and prec <= level) else text
        return super().parenthesize(item, level, strict)

    def _module_format(self, fqn, register=True):
        if fqn.startswith("numpy."):
            return "np." + fqn[len("numpy."):]
        return super()._module_format(fqn, register)

    def _print_Symbol(self, expr):
        if expr == TIME:
            return "t"
        if expr.name.startswith("_") and not expr.is_real:
            # made by the compiler (event conditions _c<k>, common subexpressions _t<k>, ...): model
            # symbols are real, and model names starting with '_' get a trailing '_' (Names._base)
            return expr.name
        return self.names[expr.name]

    def _print_Float(self, expr):
        return repr(float(expr))

    def _print_Min(self, expr):
        # (the bounds of a chain of min/max over parameters only, compiler.minmax)
        return self._nested("np.minimum", expr.args)

    def _print_Max(self, expr):
        return self._nested("np.maximum", expr.args)

    def _nested(self, fn: str, args) -> str:
        text = self._print(args[-1])
        for a in reversed(args[:-1]):
            text = f"{fn}({self._print(a)}, {text})"
        return text

    def _print_NoEvent(self, expr):
        # parenthesised: the marker is a function call in sympy's tree, so a sum inside it binds
        # tighter than the product around it (k*noEvent(a + b) is k*(a + b))
        return f"({self._print(expr.args[0])})"

    def _print_TableSpline(self, expr):
        x, nu, (degree, knots, coefficients) = expr.args
        numbers = [", ".join(repr(float(v)) for v in seq) for seq in (knots, coefficients)]
        return (f"_rt.table_spline({self._print(x)}, {int(nu)}, {int(degree)}, "
                f"({numbers[0]},), ({numbers[1]},))")

    def _print_TableSpline2D(self, expr):
        x1, x2, nu1, nu2, data = expr.args
        numbers = [", ".join(repr(float(v)) for v in seq) for seq in data]
        return (f"_rt.table_spline2d({self._print(x1)}, {self._print(x2)}, {int(nu1)}, {int(nu2)}, "
                f"({numbers[0]},), ({numbers[1]},), ({numbers[2]},))")

    def delay_call(self, expr):
        # the history's value of the argument at t - T (its argument is computed by _delay_args_s)
        position = self.names.delays.get(expr.index, expr.index)
        return f"_rt.delayed(guess, {position}, t, {self._print(expr.delay_time)})"

    def numeric_call(self, expr) -> str:
        """A call of a function compiled from its algorithm over whole arrays (``_rt.functions.elementwise``)."""
        fn = expr.function
        self.names.numeric.add(fn.key)
        output = tuple(int(k) for k in expr.args[1])
        args = ", ".join(self._print(a) for a in expr.args[2:])
        return f"_rt.functions.elementwise({fn.python}, {output!r}, {fn.shapes!r}, {args})"

    def _numeric_arguments(self, expr):
        fn = expr.function
        self.names.numeric.add(fn.key)
        return fn, [_nested(v) for v in numeric_calls.grouped(fn, [self._print(a) for a in expr.args[2:]])]

    def _print_MissingDerivative(self, expr):
        raise AssertionError(f"the derivative of '{expr.function}' is not known and should not be printed")

    def _print_SharedPow(self, expr):
        return self._print(sp.Pow(*expr.args, evaluate=False))

    def _print_Pow(self, expr, rational=False):
        base, exp = expr.args
        if self._is_reciprocal(expr):
            k = -int(exp)
            denominator = self.parenthesize(base, PRECEDENCE["Pow"], strict=False)
            return f"1/{denominator}" if k == 1 else f"1/{denominator}**{k}"
        if not self.fast_powers:
            return super()._print_Pow(expr, rational)
        if exp.is_Number and not exp.is_Integer and abs(exp) != sp.S.Half and not base.is_Number \
                and not float(exp).is_integer():
            # exp(e log b) is a third faster than NumPy's pow for a non-integer constant e, and the
            # same for every base: NaN for b < 0, 0 or inf for b = 0, to rounding (1e-15) elsewhere
            return f"np.exp({self._print(exp)}*np.log({self._print(base)}))"
        if not exp.is_Number and not base.is_Number and exp.free_symbols and not exp.has(TIME):
            # an exponent of parameters only: the same, decided at run time (``_rt.power``)
            return f"_rt.power({self._print(base)}, {self._print(exp)})"
        return super()._print_Pow(expr, rational)

    def _print_Piecewise(self, expr):
        pieces = list(expr.args)
        value, cond = pieces[-1]
        if cond is not sp.true:
            out = "np.nan"
            tail = pieces
        else:
            out = self._print(value)
            tail = pieces[:-1]
        for value, cond in reversed(tail):
            out = f"np.where({self._print(cond)}, {self._print(value)}, {out})"
        return out

    def _print_And(self, expr):
        args = [self._print(a) for a in expr.args]
        out = args[0]
        for a in args[1:]:
            out = f"np.logical_and({out}, {a})"     # broadcasts scalars with arrays (reduce does not)
        return out

    def _print_Or(self, expr):
        args = [self._print(a) for a in expr.args]
        out = args[0]
        for a in args[1:]:
            out = f"np.logical_or({out}, {a})"
        return out

    def _print_Not(self, expr):
        return f"np.logical_not({self._print(expr.args[0])})"

    def _print_StepFloor(self, expr):           # (compiler.symbolic's floor with a zero derivative)
        return self._print(sp.floor(expr.args[0], evaluate=False))

    def _print_StepCeiling(self, expr):
        return self._print(sp.ceiling(expr.args[0], evaluate=False))

    def _print_StepSign(self, expr):
        return self._print(sp.sign(expr.args[0], evaluate=False))

    def _print_ComplexInfinity(self, expr):
        # a division by zero in a branch (e.g. 1/Psi where the flow function is 0): undefined there
        return "np.nan"

    _print_NaN = _print_ComplexInfinity

    def _print_Infinity(self, expr):
        return "np.inf"

    def _print_NegativeInfinity(self, expr):
        return "(-np.inf)"

    def _print_BooleanTrue(self, expr):
        return "True"

    def _print_BooleanFalse(self, expr):
        return "False"


class SharedPow(sp.Function):
    """``b**c`` kept apart so that sympy does not merge it into ``b * b**c`` (see share_powers)."""
    nargs = 2


def _split_exponent(e: sp.Expr):
    """``e = m + n*core`` with m an integer and n > 0 (numbers: ``core`` is the fractional part
    and n = 1), or None."""
    if e.is_Integer or (e.is_Number and float(e).is_integer()):
        return None
    if e.is_Number:
        m = sp.floor(e)
        frac = e - m
        return int(m), sp.S.One, frac
    m, rest = sp.expand(e).as_coeff_Add()
    if not m.is_Integer:
        return None
    n, core = rest.as_coeff_Mul()
    if not (n.is_Rational and n > 0):
        return None
    return int(m), n, core


def share_powers(exprs: Sequence[sp.Expr]) -> list[sp.Expr]:
    """Powers of one base whose exponents differ by integers or are small multiples of one another
    computed from one power: ``b**1.8, b**0.8`` -> ``b * q, q`` with ``q = b**0.8``, and
    ``b**(2/g), b**(1 + 1/g)`` -> ``q**2, b * q`` with ``q = b**(1/g)``. A non-integer power is the
    most expensive operation of the generated code (several times a product); the identities hold
    wherever the powers are real (for b < 0 both sides are NaN, at b = 0 both are 0: only
    non-negative integer offsets m are taken)."""
    exprs = [sp.sympify(e) for e in exprs]
    groups: dict = {}
    # (sorted: the generated code does not depend on the order of a set)
    for p in sorted((e for e in distinct_subexpressions(exprs) if e.is_Pow), key=sp.default_sort_key):
        split = _split_exponent(p.exp)
        if split is not None and split[0] >= 0:
            # (b**-1 * b**0.8 would be inf * 0 at b = 0 where b**-0.2 is inf: no negative m)
            m, n, core = split
            key = (p.base, float(core) if core.is_Number else core)
            groups.setdefault(key, {})[p] = (m, n, core)
    repl = {}
    for (base, _), members in groups.items():
        if len(members) < 2:
            continue
        unit = min(n for _, n, _ in members.values())
        core = next(iter(members.values()))[2]
        root = SharedPow(base, unit * core)
        for p, (m, n, _) in members.items():
            k = n / unit
            if k.is_Integer and 1 <= k <= 4:
                repl[p] = base ** m * (root if k == 1 else root ** int(k))
    if not repl:
        return exprs
    memo: dict = {}
    return [xreplace_shared(e, repl, memo) for e in exprs]


def cse_lines(printer: Printer, exprs: Sequence[sp.Expr], indent: str,
              prefix: str = "_t") -> tuple[list[str], list[str]]:
    """Common subexpressions of ``exprs``: the intermediate lines and the final expressions."""
    repl, reduced = _cse(tuple(sp.sympify(e) for e in exprs), prefix, bool(getattr(printer, "fast_powers", False)))
    lines = [f"{indent}{printer.doprint(sym)} = {printer.doprint(val)}" for sym, val in repl]
    return lines, [printer.doprint(e) for e in reduced]


@lru_cache(maxsize=64)
def _cse(exprs: tuple, prefix: str, shared_powers: bool):
    """sympy's cse of ``exprs``, kept for the module's other flavours of the same expressions (the
    NumPy and the compiled ``_inputs`` print one elimination twice)."""
    # no pre-optimisations: their factor_terms passes cost most of a compile, for little gain
    # shared powers in the inverse module only, where a power is a pass over the whole grid or
    # the costliest operation of a compiled loop (the forward solvers meet corner points, p_i = 0
    # in a Rosenbrock stage, where the rewritten forms of the Jacobian divide by zero)
    if shared_powers:
        exprs = tuple(share_powers(exprs))
    return sp.cse(list(exprs), symbols=sp.numbered_symbols(prefix), optimizations=None, order="canonical")


class ScalarPrinter(Printer):
    """sympy → plain-Python scalar code (``math``), for the solver's one-point-at-a-time calls:
    if-expressions become lazy ``a if c else b`` (the branch not taken is never evaluated)."""

    def _module_format(self, fqn, register=True):
        if fqn.startswith("numpy."):
            name = fqn[len("numpy."):]
            return {"sqrt": "math.sqrt", "exp": "math.exp", "log": "math.log", "sin": "math.sin",
                    "cos": "math.cos", "tan": "math.tan", "arcsin": "math.asin", "arccos": "math.acos",
                    "arctan": "math.atan", "arctan2": "math.atan2", "sinh": "math.sinh", "cosh": "math.cosh",
                    "tanh": "math.tanh", "floor": "math.floor", "ceil": "math.ceil", "pi": "math.pi",
                    "e": "math.e", "nan": "math.nan", "inf": "math.inf"}.get(name, "np." + name)
        return super()._module_format(fqn, register)

    def _print_Min(self, expr):
        return f"min({', '.join(self._print(a) for a in expr.args)})"

    def _print_Max(self, expr):
        return f"max({', '.join(self._print(a) for a in expr.args)})"

    def _print_Piecewise(self, expr):
        pieces = list(expr.args)
        value, cond = pieces[-1]
        if cond is not sp.true:
            out, tail = "math.nan", pieces
        else:
            out, tail = self._print(value), pieces[:-1]
        for value, cond in reversed(tail):
            out = f"({self._print(value)} if {self._print(cond)} else {out})"
        return out

    def _print_ComplexInfinity(self, expr):
        return "math.nan"

    _print_NaN = _print_ComplexInfinity

    def _print_Infinity(self, expr):
        return "math.inf"

    def _print_NegativeInfinity(self, expr):
        return "(-math.inf)"

    def _print_Relational(self, expr):
        op = {"==": "==", "!=": "!=", "<": "<", "<=": "<=", ">": ">", ">=": ">="}[expr.rel_op]
        return f"({self._print(expr.lhs)} {op} {self._print(expr.rhs)})"

    def _print_And(self, expr):
        return "(" + " and ".join(self._print(a) for a in expr.args) + ")"

    def _print_Or(self, expr):
        return "(" + " or ".join(self._print(a) for a in expr.args) + ")"

    def _print_Not(self, expr):
        return f"(not {self._print(expr.args[0])})"

    def _print_Pow(self, expr, rational=False):
        base, exp = expr.args
        if exp.is_Integer:
            return super()._print_Pow(expr, rational)
        if exp == sp.Rational(1, 2):
            return f"_rt.sqrt({self._print(base)})"
        if exp == -sp.Rational(1, 2):
            return f"(1/_rt.sqrt({self._print(base)}))"
        # a real power of a negative base is NaN (as in NumPy), never a complex number
        return f"_rt.rpow({self._print(base)}, {self._print(exp)})"

    def _print_Abs(self, expr):
        return f"abs({self._print(expr.args[0])})"

    def numeric_call(self, expr) -> str:
        """A call of a function compiled from its algorithm at one point: its output as indexed."""
        fn, args = self._numeric_arguments(expr)
        output, *element = (int(k) for k in expr.args[1])
        return f"{fn.python}({', '.join(args)})[{output}]" + "".join(f"[{k}]" for k in element)


#: what compiled code cannot call: a table is scipy's BSpline (see mdlsim.compiler.tables)
TABLE_CALL = "_rt.table_spline"


def table_arrays(tables: dict) -> list[str]:
    """The module-level arrays of a compiled flavour's tables (:class:`CompiledPrinter`)."""
    return [f"{name} = np.array({list(values)!r})" for name, values in sorted(tables.items())]


def without_tables(lines: list[str], flag: str, what: str) -> list[str]:
    """``lines`` (a compiled flavour, ``flag = True`` first), or ``flag = False`` where they
    call a table or a function compiled from its algorithm: those run in the NumPy and
    plain-Python flavours only."""
    if any(TABLE_CALL in line for line in lines):
        return [f"{flag} = False   # a table (table1D) in {what}: NumPy only", ""]
    if calls_numeric_function(lines):
        return [f"{flag} = False   # a function compiled from its algorithm in {what}: NumPy only", ""]
    return lines


def calls_numeric_function(lines: Sequence[str]) -> bool:
    return any(PREFIX in line for line in lines)


def _nested(value) -> str:
    """Printed arguments grouped as an array input: nested tuples of the elements' text."""
    if isinstance(value, list):
        return "(" + ", ".join(_nested(v) for v in value) + ",)"
    return value


class CompiledPrinter(ScalarPrinter):
    """The scalar flavour in the subset of Python that numba compiles: guards written inline.

    With ``tables`` (a dict) a table is printed as a call of the runtime's numba spline
    (``_rt.spline1d_n``, ``_rt.spline2d_n``) on module-level arrays of its knots and
    coefficients, which ``tables`` collects (name -> numbers; :func:`table_arrays` writes them);
    without it, as the NumPy flavour's call, which :func:`without_tables` refuses."""

    def __init__(self, names: Names, tables: dict | None = None, **options):
        super().__init__(names, **options)
        self.tables = tables

    def _table_array(self, numbers) -> str:
        values = tuple(float(v) for v in numbers)
        name = "_TABLE_" + hashlib.sha1(repr(values).encode()).hexdigest()[:16]
        self.tables.setdefault(name, values)
        return name

    def _print_TableSpline(self, expr):
        if self.tables is None:
            return super()._print_TableSpline(expr)
        x, nu, (degree, knots, coefficients) = expr.args
        return (f"_rt.spline1d_n({self._print(x)}, {int(nu)}, {int(degree)}, {self._table_array(knots)}, "
                f"{self._table_array(coefficients)})")

    def _print_TableSpline2D(self, expr):
        if self.tables is None:
            return super()._print_TableSpline2D(expr)
        from ..tables import bicubic_knots
        x1, x2, nu1, nu2, data = expr.args
        knots1, knots2, coefficients = bicubic_knots(data)
        return (f"_rt.spline2d_n({self._print(x1)}, {self._print(x2)}, {int(nu1)}, {int(nu2)}, "
                f"{self._table_array(knots1)}, {self._table_array(knots2)}, {self._table_array(coefficients)})")

    def _print_Pow(self, expr, rational=False):
        base, exp = expr.args
        if exp.is_Integer:
            return super(ScalarPrinter, self)._print_Pow(expr, rational)
        b = self._print(base)
        if exp == sp.Rational(1, 2):
            return f"(math.sqrt({b}) if {b} >= 0.0 else math.nan)"
        e = self._print(exp)
        if self.fast_powers and exp.is_Number and not float(exp).is_integer() and not base.is_Number:
            # as Printer: exp(e log b) for a constant non-integer e (log(0) = -inf in compiled code)
            return f"(math.exp({e}*math.log({b})) if {b} >= 0.0 else math.nan)"
        return f"(({b}) ** ({e}) if {b} >= 0.0 else math.nan)"
