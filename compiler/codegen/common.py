"""What both generated module kinds share: identifiers, the NumPy printer, headers, block emission.

No text from a model file reaches generated code unescaped: names become identifiers made of
``[A-Za-z0-9_]`` only, and every other piece of model text (names as data, descriptions, units,
file names) is written with ``repr`` inside string literals; comments only carry sanitised text.
"""
from __future__ import annotations

import builtins
import keyword
import re
from functools import lru_cache
from typing import Iterable, Mapping, Sequence

import sympy as sp
from sympy.printing.numpy import NumPyPrinter

from ..algebra import Assignment, Block, NewtonBlock
from ..symbolic import TIME, NoEvent, distinct_subexpressions, xreplace_shared

#: identifiers the generated code itself uses: a model name equal to one of them (a parameter
#: called ``parameters``, ``beta`` or ``tuple``) would shadow it, so it gets a trailing underscore
RESERVED = {"np", "_rt", "t", "x", "u", "w", "P", "p", "mode", "math", "Y", "eta", "time"} | set(dir(builtins)) | {
    # module-level names of generated modules
    "MODEL", "MODE", "SOURCE", "DESCRIPTION", "DESCRIPTIONS", "STATES", "INPUTS", "KNOWN", "OUTPUTS",
    "EXTRA_OUTPUTS", "DISCRETE", "PARAMETERS", "DEPENDENT_PARAMETERS", "INPUT_LIMITS", "KNOWN_LIMITS",
    "STATE_LIMITS", "NOMINAL", "NUMBA_READY", "NUMBA_INVERSE", "NUMBA_ZERO_DYNAMICS", "NUMBA_OUTPUTS", "UNITS", "EVENTS", "ALGEBRAIC", "INPUT_START", "KNOWN_START",
    "ETA", "RELATIVE_DEGREE", "ETA_REASON", "PSI_INVERSE", "OPERATING_POINT", "ETA_OPERATING_POINT",
    "ZD_MATRIX", "ZD_EIGENVALUES", "ZD_CLASS", "ZD_LINEAR", "SINGULAR_WHERE", "NEWTON_START",
    "parameters", "initial_state", "rhs", "outputs", "jacobian", "algebraic", "simulate", "states", "inputs",
    "zero_dynamics",
    # locals and arguments of the generated functions
    "alpha", "beta", "y_r", "Jpsi", "Phi_x", "Phi_u", "F_x", "F_u", "frozen", "out", "x0", "eta0", "method",
    "rtol", "atol", "tol", "max_step", "iterations", "max_iterations", "guess",
}


def comment_text(text: str) -> str:
    """Text safe inside a ``#`` comment: printable ASCII, no line breaks."""
    return re.sub(r"[^ -~]", "?", str(text))[:200]


class Names:
    """Model names ↔ Python identifiers (unique, safe)."""

    def __init__(self) -> None:
        self.ident: dict[str, str] = {}
        self.used: set[str] = set()

    @staticmethod
    def _base(name: str) -> str:
        s = name
        while s.startswith("der(") and s.endswith(")"):
            s = "der_" + s[4:-1]
        s = s.replace("'", "q_").replace(".", "_").replace("[", "_").replace("]", "")
        s = re.sub(r"[^A-Za-z0-9_]", "_", s)
        if not s or s[0].isdigit():
            s = "v_" + s
        if keyword.iskeyword(s) or s in RESERVED or s.startswith("_"):
            s = s + "_"
        return s

    def add(self, name: str) -> str:
        if name in self.ident:
            return self.ident[name]
        base = self._base(name)
        ident, k = base, 2
        while ident in self.used:
            ident = f"{base}_{k}"
            k += 1
        self.ident[name] = ident
        self.used.add(ident)
        return ident

    def __getitem__(self, name: str) -> str:
        return self.ident[name] if name in self.ident else self.add(name)


class Printer(NumPyPrinter):
    """sympy → NumPy code with our identifiers; Piecewise as nested ``np.where``."""

    def __init__(self, names: Names, fast_powers: bool = False):
        super().__init__({"fully_qualified_modules": True, "inline": True, "allow_unknown_functions": False})
        self.names = names
        #: powers of one base shared (``share_powers``) and a constant non-integer power as
        #: exp(e log b): the inverse module's whole-grid passes; the forward module's functions,
        #: which its solvers call at single points, keep pow as differentiated
        self.fast_powers = fast_powers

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

    def _print_NoEvent(self, expr):
        # parenthesised: the marker is a function call in sympy's tree, so a sum inside it binds
        # tighter than the product around it (k*noEvent(a + b) is k*(a + b))
        return f"({self._print(expr.args[0])})"

    def _print_SharedPow(self, expr):
        return self._print(sp.Pow(*expr.args, evaluate=False))

    def _print_Pow(self, expr, rational=False):
        base, exp = expr.args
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


def print_expr(printer: Printer, expr: sp.Expr) -> str:
    return printer.doprint(expr)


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


def cse_lines(printer: Printer, exprs: Sequence[sp.Expr], indent: str, prefix: str = "_t") -> tuple[list[str], list[str]]:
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


def needed_blocks(blocks: Sequence[Block], targets: Iterable[sp.Symbol], conditions: Mapping) -> list[int]:
    """Indices of the blocks that ``targets`` depend on (transitively)."""
    need = set(targets)
    keep: list[int] = []
    for k in range(len(blocks) - 1, -1, -1):
        b = blocks[k]
        provides = {b.var} if isinstance(b, Assignment) else set(b.unknowns)
        if provides & need:
            keep.append(k)
            exprs = [b.expr] if isinstance(b, Assignment) else list(b.residuals) + [a.expr for a in b.inner]
            for e in exprs:
                syms = set(e.free_symbols)
                for s in list(syms):
                    if s in conditions:
                        syms |= conditions[s].free_symbols
                need |= syms
    return sorted(keep)


class BlockEmitter:
    """Emits the assignments of a block sequence, defining event conditions just before first use."""

    def __init__(self, printer: Printer, conditions: Mapping[sp.Symbol, sp.Basic], frozen: bool):
        self.p = printer
        self.conditions = conditions
        self.frozen = frozen
        self.defined: set[sp.Symbol] = set()

    def _define_conditions(self, expr, indent: str, lines: list[str]) -> None:
        for s in sorted(expr.free_symbols, key=lambda s: s.name):
            if s in self.conditions and s not in self.defined:
                k = int(s.name[2:])
                rel = self.p.doprint(self.conditions[s])
                if self.frozen:
                    lines.append(f"{indent}{s.name} = {rel} if mode is None else mode[{k}]")
                else:
                    lines.append(f"{indent}{s.name} = {rel}")
                self.defined.add(s)

    def emit(self, blocks: Sequence[Block], indices: Iterable[int], indent: str, block_names: Mapping[int, str],
             sources: Mapping[int, str] | None = None) -> list[str]:
        lines: list[str] = []
        for k in indices:
            b = blocks[k]
            if isinstance(b, Assignment):
                self._define_conditions(b.expr, indent, lines)
                where = sources.get(b.source) if sources else None
                tail = f"  # {comment_text(where)}" if where else ""
                lines.append(f"{indent}{self.p.doprint(b.var)} = {self.p.doprint(b.expr)}{tail}")
            else:
                lines.extend(self._newton(b, indent, block_names[k]))
        return lines

    def _newton(self, b: NewtonBlock, indent: str, label: str) -> list[str]:
        """A vectorised Newton solve of one torn block (the runtime does the iteration)."""
        lines: list[str] = []
        for e in list(b.residuals) + [a.expr for a in b.inner]:
            self._define_conditions(e, indent, lines)
        tears = [self.p.doprint(s) for s in b.tears]
        fn = f"_{label}"
        lines.append(f"{indent}def {fn}({', '.join(tears)}):")
        inner = indent + "    "
        for a in b.inner:
            lines.append(f"{inner}{self.p.doprint(a.var)} = {self.p.doprint(a.expr)}")
        res = ", ".join(self.p.doprint(r) for r in b.residuals)
        jac = ", ".join("(" + ", ".join(self.p.doprint(e) for e in row) + ",)" for row in b.jacobian)
        lines.append(f"{inner}return ({res},), ({jac},)")
        guess = ", ".join(tears)
        # the run-time error names the block by its unknowns (model names: as a literal)
        what = py_literal(f"{label} (unknowns {', '.join(s.name for s in b.unknowns)})")
        lines.append(f"{indent}{guess}, = _rt.newton({fn}, NEWTON_START[{label!r}], guess, t, {what})")
        if b.inner:
            names = ", ".join(self.p.doprint(a.var) for a in b.inner)
            lines.append(f"{indent}# the torn-out unknowns at the solution")
            for a in b.inner:
                lines.append(f"{indent}{self.p.doprint(a.var)} = {self.p.doprint(a.expr)}")
        return lines


def header(kind: str, ss, source_text_hash: str, version: str, regenerate: str) -> list[str]:
    return [
        f"# Generated by mdlc {comment_text(version)}: {kind} simulation of model {comment_text(ss.name)}.",
        f"# Source: {comment_text(ss.file)} (sha256 {source_text_hash[:16]}...).",
        f"# Regenerate with: {comment_text(regenerate)}",
        "# Do not edit: changes are lost when the model is compiled again.",
    ]


def py_literal(value) -> str:
    """A Python literal for model data (names, descriptions, units): always via repr."""
    return repr(value)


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


class CompiledPrinter(ScalarPrinter):
    """The scalar flavour in the subset of Python that numba compiles: guards written inline."""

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
