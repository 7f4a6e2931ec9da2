"""Stable inversion (thesis chapter 3): relative degree, ξ and η, ψ⁻¹, α, β, zero dynamics.

``invert(ss)`` follows the thesis' steps (section 3.3):

1. the (vector) relative degree by repeated Lie derivatives (3.3)–(3.4); the decoupling matrix
   β̃ (3.5) must be non-singular at the operating point; where β vanishes is reported;
   inputs may enter non-affinely as long as φ_r(x, u) = y⁽ʳ⁾ is solvable for u (3.1.3);
2. the coordinates ξ = (y, y′, …, y⁽ʳ⁻¹⁾) and η, a subset of the states, chosen so that ψ is a
   local diffeomorphism (its Jacobian is non-singular at the operating point) and every
   if-expression of ξ whose condition depends on a state is decided by η or the outputs
   (section 3.2); the ``eta`` annotation or command line may impose η;
3. ψ⁻¹ in closed form where the equations ξ(x) = Y can be solved symbolically, otherwise a
   torn Newton solve on the fewest unknowns (``algebra``);
4. u = β⁻¹(y⁽ʳ⁾ − α) (3.9), evaluated numerically (β is never inverted as a function), and the
   zero dynamics η′ = s(η, Y) (3.10);
5. the linearisation of the zero dynamics at the operating point (implicit differentiation
   through ψ⁻¹ and (3.9)), its eigenvalues and class: none / stable / unstable / marginal.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass, replace
from typing import Mapping

import numpy as np
import sympy as sp

from mdlsim.dsl.diagnostics import Diagnostic, MdlError, suggest

from . import algebra, numeric_calls
from .inverse_delays import known_delays
from .hybrid_inverse import known_discrete
from .ir import InverseSystem, NewtonBlock, OperatingPoint, StateSpace
from .symbolic import LAMBDIFY_MODULES, TIME, NoEvent, var_symbol, xreplace_shared


#: random points near the operating point at which an expression is tested for being zero
N_PROBES = 3
PROBE_SEED = 7
#: where β vanishes is searched for on a grid of ROOT_GRID points over [0, ROOT_RANGE × the operating point]
ROOT_GRID = 4001
ROOT_RANGE = 4.0
#: the trim's residuals, relative to their size at the start values, at most
TRIM_TOL = 1e-9
#: the characters of a condition shown in a message, at most
SHOWN_CONDITION = 240


def y_symbol(output: str, k: int) -> sp.Symbol:
    """The symbol of the k-th derivative of a prescribed output (an entry of Y_d)."""
    return sp.Symbol(f"Y[{output}][{k}]", real=True)


# ============================================================================ helpers

def _fail(ss: StateSpace, message: str, notes=()) -> MdlError:
    return MdlError(Diagnostic(message, None, file=ss.file, notes=tuple(notes)))


def _param_values(ss: StateSpace) -> dict[sp.Symbol, float]:
    values = {var_symbol(n): float(v) for n, v in ss.parameter_values.items()}
    for n, expr in ss.dependent:
        values[var_symbol(n)] = float(expr.xreplace(values))
    return values


def _evaluate(expr, values, memo: dict | None = None) -> float:
    with np.errstate(all="ignore"):
        try:
            v = expr.xreplace(values) if memo is None else xreplace_shared(expr, values, memo)
            if not isinstance(v, sp.Basic):
                return float(v)
            v = v.evalf()
            if v.has(sp.nan, sp.zoo, sp.oo, -sp.oo):
                return float("nan")
            c = complex(v)
        except (TypeError, ValueError):
            # sympy builds every branch's relation with the numbers substituted, also the branches
            # not taken, and refuses a comparison of a complex or NaN value there (e.g. the
            # negative branch of abs(w)^1.8 folded into an if-condition; min/max of a NaN: "The
            # argument 'nan' is not comparable"): evaluate numerically
            return _evaluate_numerically(expr, values)
    return c.real if abs(c.imag) <= 1e-12 * max(1.0, abs(c.real)) else float("nan")


def _evaluate_numerically(expr, values) -> float:
    """``expr`` at ``values`` in complex arithmetic, each if-expression's branch chosen by its
    condition (the branches not taken are never evaluated; a condition on a complex or NaN value
    is false); NaN where the value is not a finite real number."""
    try:
        with np.errstate(all="ignore"):
            c = _complex_value(expr, values, {})
    except (TypeError, ValueError, ZeroDivisionError, OverflowError, KeyError):
        return float("nan")
    if not np.isfinite(c):
        return float("nan")
    return c.real if abs(c.imag) <= 1e-12 * max(1.0, abs(c.real)) else float("nan")


_RELATIONS = {sp.StrictLessThan: lambda a, b: a < b, sp.LessThan: lambda a, b: a <= b,
              sp.StrictGreaterThan: lambda a, b: a > b, sp.GreaterThan: lambda a, b: a >= b,
              sp.Eq: lambda a, b: a == b, sp.Ne: lambda a, b: a != b}


def _complex_value(e, values, memo: dict):
    """The value of the expression or condition ``e`` (see ``_evaluate_numerically``)."""
    if e in memo:
        return memo[e]
    if e.is_Symbol:
        out = complex(values[e])
    elif e.is_Number or e in (sp.pi, sp.E):
        out = complex(e)
    elif e in (sp.true, sp.false):
        out = bool(e)
    elif isinstance(e, sp.Piecewise):
        out = next((_complex_value(v, values, memo) for v, c in e.args if _complex_value(c, values, memo)),
                   complex("nan"))
    elif type(e) in _RELATIONS:
        a, b = (_complex_value(x, values, memo) for x in e.args)
        real = abs(a.imag) <= 1e-12 * max(1.0, abs(a.real)) and abs(b.imag) <= 1e-12 * max(1.0, abs(b.real))
        out = bool(real and _RELATIONS[type(e)](a.real, b.real))
    elif isinstance(e, sp.ITE):
        c, a, b = e.args
        out = _complex_value(a if _complex_value(c, values, memo) else b, values, memo)
    elif isinstance(e, (sp.And, sp.Or, sp.Not)):
        parts = [_complex_value(x, values, memo) for x in e.args]
        out = all(parts) if isinstance(e, sp.And) else any(parts) if isinstance(e, sp.Or) else not parts[0]
    else:
        out = _complex_node(e, [_complex_value(x, values, memo) for x in e.args])
    memo[e] = out
    return out


def _complex_node(e, args: list):
    """One arithmetic node of ``_complex_value`` on its arguments' values."""
    if e.is_Add:
        return complex(sum(args))
    if e.is_Mul:
        return complex(np.prod(args))
    if e.is_Pow:
        return complex(args[0] ** args[1])
    if isinstance(e, NoEvent):
        return args[0]
    if isinstance(e, (sp.Min, sp.Max)):
        if any(a.imag != 0 or np.isnan(a.real) for a in args):
            return complex("nan")
        return complex((min if isinstance(e, sp.Min) else max)(a.real for a in args))
    return complex(e.func(*[sp.Float(a.real) if a.imag == 0 else sp.sympify(a) for a in args]).evalf())


def _lambdified(unknowns: list, exprs, fixed: Mapping):
    """The NumPy function of ``unknowns`` giving ``exprs`` (a list, or one expression) with the
    symbols of ``fixed`` substituted, or passed as numbers where sympy refuses the substitution
    (``_numeric_function``)."""
    one = isinstance(exprs, sp.Basic)
    try:
        subs = exprs.xreplace(fixed) if one else [e.xreplace(fixed) for e in exprs]
    except (TypeError, ValueError):
        return _numeric_function(unknowns, exprs, fixed)
    return sp.lambdify(unknowns[0] if one and len(unknowns) == 1 else unknowns, subs, modules=LAMBDIFY_MODULES)


def _numeric_function(unknowns: list, exprs, fixed: Mapping):
    """The NumPy function of ``unknowns`` giving ``exprs`` (a list, or one expression) with the
    symbols of ``fixed`` at their values: the values are passed as numbers, not substituted
    symbolically (sympy refuses to build an if-condition of a complex or NaN value, also in a
    branch not taken)."""
    one = isinstance(exprs, sp.Basic)
    exprs = exprs if one else list(exprs)
    atoms = exprs.free_symbols if one else set().union(*(e.free_symbols for e in exprs))
    names = sorted(atoms - set(unknowns), key=str)
    bound = [fixed[n] for n in names if n in fixed]
    names = [n for n in names if n in fixed]
    f = sp.lambdify(list(unknowns) + names, exprs, modules=LAMBDIFY_MODULES)
    return lambda *z: f(*z, *bound)


def _matrix(rows, values, memo: dict | None = None) -> np.ndarray:
    """The entries of ``rows`` at the point ``values`` (symbol -> number); ``memo`` (see
    ``xreplace_shared``) may be shared by the matrices evaluated at one point."""
    values = {k: sp.Float(v) if isinstance(v, float) else v for k, v in values.items()}
    memo = {} if memo is None else memo
    return np.array([[_evaluate(e, values, memo) for e in row] for row in rows], dtype=float).reshape(
        len(rows), len(rows[0]) if rows else 0)


def _atomic_conditions(expr: sp.Expr) -> list[sp.Basic]:
    """Conditions of the if-expressions of ``expr``; those under ``noEvent`` are left out: the modeller
    declared them continuous switches (e.g. ``noEvent(abs(x))``), evaluated like any function."""
    out: list = []
    expr = expr.replace(NoEvent, lambda a: sp.Integer(0))
    for pw in expr.atoms(sp.Piecewise):
        for _, cond in pw.args:
            if cond is sp.true:
                continue
            stack = [cond]
            while stack:
                c = stack.pop()
                if isinstance(c, (sp.And, sp.Or, sp.Not)):
                    stack.extend(c.args)
                elif isinstance(c, sp.core.relational.Relational) and c not in out:
                    out.append(c)
    return out


def _is_zero(expr: sp.Expr, probe_points: list[dict]) -> bool:
    """Identically zero? Structurally, else numerically at random points, confirmed by simplify."""
    if expr == 0:
        return True
    vals = [_evaluate(expr, pt) for pt in probe_points]
    finite = [v for v in vals if np.isfinite(v)]
    if finite and max(abs(v) for v in finite) > 1e-12:
        return False
    try:
        return sp.simplify(expr) == 0
    except Exception:  # noqa: BLE001 - simplify failing means we cannot prove it zero
        return bool(finite)


# ============================================================================ the pass

def point_values(ss: StateSpace, values: Mapping[str, float]) -> dict:
    """Symbol → value at a point: parameters, the given states and inputs, time 0, and the
    piecewise-constant variables computed from them (e.g. the engaged gear ratio)."""
    out = _param_values(ss)
    out.update({var_symbol(k): float(v) for k, v in values.items()})
    out[TIME] = 0.0
    for b in ss.known_blocks:
        out[b.var] = _evaluate(b.expr, out)
    return out


def operating_point(ss: StateSpace, at: Mapping[str, float] | None = None) -> OperatingPoint:
    """The start values of states and inputs, with those given in ``at`` instead."""
    pv = _param_values(ss)
    values: dict[str, float] = {}
    for names, starts in ((ss.states, ss.x0), (ss.inputs, ss.u0), (ss.known, ss.w0)):
        for n, e in zip(names, starts):
            values[n] = _evaluate(sp.sympify(e), pv)
    source = "start values"
    if at:
        pool = set(ss.states) | set(ss.inputs) | set(ss.known)
        for n, v in at.items():
            target, coefficient = resolve_alias(ss, n, pool)
            if target is None:
                names = pool | {a.name for a in ss.aliases}
                raise _fail(ss, f"--at: '{n}' is not a state or input of the model (nor an alias of one)"
                                f"{suggest(n, names)}")
            values[target] = float(v) / coefficient
        source = "start values, with " + ", ".join(f"{n}={v:g}" for n, v in at.items()) + " given"
    return OperatingPoint(values=values, source=source)


def resolve_alias(ss: StateSpace, name: str, pool) -> tuple[str | None, float]:
    """``(variable of pool, coefficient)`` with ``name = coefficient * variable``: ``name`` itself
    (coefficient 1), or the variable ``name`` is an alias of (alias elimination kept that one,
    e.g. the output ``phi_out`` for ``rotor.phi``); ``(None, 0)`` where it is neither."""
    if name in pool:
        return name, 1.0
    for a in ss.aliases:
        if a.name == name and a.target in pool:
            coefficient = _evaluate(sp.sympify(a.coefficient), _param_values(ss))
            if np.isfinite(coefficient) and coefficient != 0:
                return a.target, coefficient
    return None, 0.0


@dataclass(frozen=True, kw_only=True)
class _Problem:
    """What every step of the inversion reads: the state space, its symbols, f and h, the
    operating point and a few random points near it (for the zero tests of ``_is_zero``)."""

    ss: StateSpace
    xs: list[sp.Symbol]
    us: list[sp.Symbol]
    continuous_w: list[sp.Symbol]          # known inputs that are not discrete
    f: list[sp.Expr]
    h: list[sp.Expr]                       # the prescribed outputs' closed forms
    op: OperatingPoint
    op_values: dict
    probes: list[dict]


@dataclass(frozen=True, kw_only=True)
class _Degrees:
    """Step 1: the relative degrees, ξ = (y, y', ..., y^(r-1)) per output, y^(r) = φ_r(x, u) and
    L_f^(r-1) h (whose Lie derivative φ_r is)."""

    relative_degree: list[int]
    xi: list[sp.Expr]
    phi_r: list[sp.Expr]
    before_r: list[sp.Expr | None]

    @property
    def rho(self) -> int:
        return sum(self.relative_degree)


def invert(ss: StateSpace, at: Mapping[str, float] | None = None) -> InverseSystem:
    """The inverse system of ``ss`` (see the module docstring)."""
    ss = known_discrete(ss)
    _check_posed(ss)
    ss, delays = known_delays(ss)
    p = _problem(ss, at)
    n, q = len(p.xs), len(p.h)
    # ------------------------------------------------------------ 1. relative degree
    deg = _relative_degrees(p)
    if deg.rho > n:
        raise _fail(ss, f"the relative degrees {tuple(deg.relative_degree)} add up to more than the {n} states")
    beta = [[sp.diff(pr, u) for u in p.us] for pr in deg.phi_r]
    jac_xi = [[sp.diff(e, x) for x in p.xs] for e in deg.xi]
    jac_f = [[sp.diff(fi, x) for x in p.xs] for fi in p.f]
    _check_derivatives(ss, [e for rows in (beta, jac_xi, jac_f) for row in rows for e in row])
    # ∂φ_r/∂x, also the linearisation's
    phi_x = [_lie_jacobian(p, psi, jac_f) if r == 1 else [sp.diff(pr, x) for x in p.xs]
             for pr, psi, r in zip(deg.phi_r, deg.before_r, deg.relative_degree)]
    if not at:
        usable = (beta, jac_xi, jac_f, phi_x, deg.rho)
        p = _trimmed(p, usable)
        if not (_regular(beta, jac_xi, jac_f, p.op_values, deg.rho) and _smooth_at(phi_x, p.op_values)):
            p = _at_equilibrium(p, beta, jac_xi, jac_f, phi_x, deg.rho)
    # decoupling matrix (3.5) at the operating point
    decoupling = _matrix(beta, p.op_values)
    singular_where = _where_singular(ss, beta, p.xs)
    if not np.all(np.isfinite(decoupling)) or np.linalg.matrix_rank(decoupling) < q:
        raise _undefined_degree(ss, p.op, decoupling, singular_where)
    affine = all(not (e.free_symbols & set(p.us)) for row in beta for e in row)
    alpha = [pr.xreplace({u: 0 for u in p.us}) for pr in deg.phi_r] if affine else []
    # ------------------------------------------------------------ 2. η
    y_syms = tuple(tuple(y_symbol(o, k) for k in range(r + 1)) for o, r in zip(ss.outputs, deg.relative_degree))
    eta, reason = _choose_eta(p, deg, _matrix(jac_xi, p.op_values) if deg.xi else np.zeros((0, n)))
    # ------------------------------------------------------------ 3. ψ⁻¹
    xi_syms = [s for ys, r in zip(y_syms, deg.relative_degree) for s in ys[:r]]
    rest = [x for x in p.xs if x not in eta]
    try:
        psi_blocks = algebra.solve_system([e - ys for e, ys in zip(deg.xi, xi_syms)], rest) if rest else []
    except ValueError:
        raise _fail(ss, "the inverse coordinate change ψ⁻¹ is structurally singular") from None
    psi_closed = not any(isinstance(b, NewtonBlock) for b in psi_blocks)
    # ------------------------------------------------------------ 4. α, β, zero dynamics
    eta_idx = [p.xs.index(e) for e in eta]
    f_eta = [p.f[k] for k in eta_idx]
    jac_psi = [[sp.diff(e, x) for x in p.xs] for e in deg.xi] + \
        [[sp.Integer(1 if x == e else 0) for x in p.xs] for e in eta]
    lin = _Linearisation(jac_psi=jac_psi, beta=beta, phi_x=phi_x, f_eta_x=[jac_f[k] for k in eta_idx],
                         f_eta_u=[[sp.diff(fe, u) for u in p.us] for fe in f_eta], rho=deg.rho, d=len(eta))
    # ------------------------------------------------------------ 5. linearised zero dynamics
    zd, eig, zd_class, reason = _classify_zero_dynamics(p, lin, reason)
    zd_linear = len(eta) > 0 and _is_linear_zero_dynamics(f_eta, p.xs + p.us, psi_blocks, deg.phi_r) \
        and psi_closed and affine
    notes = []
    if singular_where:
        notes.append("the relative degree is only generically defined: β vanishes where "
                     + "; ".join(singular_where))
    return InverseSystem(
        statespace=ss, relative_degree=tuple(deg.relative_degree), xi=tuple(deg.xi), y_symbols=y_syms,
        eta=tuple(e.name for e in eta), eta_reason=reason, psi_blocks=tuple(psi_blocks), psi_closed=psi_closed,
        phi_r=tuple(deg.phi_r), affine=affine, alpha=tuple(alpha), beta=tuple(tuple(r) for r in beta),
        f_eta=tuple(f_eta), jac_psi=tuple(tuple(r) for r in jac_psi), phi_x=tuple(tuple(r) for r in phi_x),
        f_eta_x=tuple(tuple(r) for r in lin.f_eta_x), f_eta_u=tuple(tuple(r) for r in lin.f_eta_u),
        operating_point=p.op, decoupling=decoupling, zd_matrix=zd, zd_eigenvalues=eig, zd_class=zd_class,
        zd_linear=zd_linear, singular_where=tuple(singular_where),
        singular_conditions=tuple(_zero_branches(beta, p.us)), notes=tuple(notes), known_delays=delays)


def _check_posed(ss: StateSpace) -> None:
    """An explicit state space with as many inputs to solve for as outputs prescribed."""
    if ss.f is None:
        raise _fail(ss, "the inverse needs an explicit state-space form, but some algebraic blocks of this "
                        "model stay implicit (Newton solves)")
    q = len(ss.outputs)
    if len(ss.inputs) != q:
        raise _fail(ss, f"inverse problem is not well posed: {q} output{'s' if q != 1 else ''} prescribed, "
                        f"{len(ss.inputs)} input{'s' if len(ss.inputs) != 1 else ''} to solve for",
                    [f"prescribed outputs: {', '.join(ss.outputs) or '(none)'}",
                     f"inputs solved for: {', '.join(ss.inputs) or '(none)'}",
                     "choose them with annotation(inverse(inputs={...}, outputs={...})) or --inputs/--outputs"])
    if q == 0:
        raise _fail(ss, "the model has no outputs to prescribe")


def _problem(ss: StateSpace, at) -> _Problem:
    xs = [var_symbol(s) for s in ss.states]
    us = [var_symbol(s) for s in ss.inputs]
    op = operating_point(ss, at)
    op_values = point_values(ss, op.values)
    rng = np.random.default_rng(PROBE_SEED)
    probes = []
    for _ in range(N_PROBES):
        pt = dict(op_values)
        for s in xs + us:
            base = op_values.get(s, 0.0)
            pt[s] = base + (abs(base) * 0.1 + 0.1) * float(rng.uniform(0.5, 1.5))
        probes.append(pt)
    return _Problem(ss=ss, xs=xs, us=us,
                    continuous_w=[var_symbol(s) for s in ss.known if s not in ss.discrete],
                    f=list(ss.f), h=list(ss.h[:len(ss.outputs)]), op=op, op_values=op_values, probes=probes)


def _lie(p: _Problem, phi: sp.Expr) -> sp.Expr:
    """L_f φ (3.3), refused where φ depends on a continuous known input (its derivative is unknown)."""
    out = sum((sp.diff(phi, xj) * fj for xj, fj in zip(p.xs, p.f)), sp.Integer(0)) + sp.diff(phi, TIME)
    _check_derivatives(p.ss, [out])
    for wv in p.continuous_w:
        if sp.diff(phi, wv) != 0 and wv.name.startswith("delay("):
            raise _fail(p.ss, f"the inverse needs the time derivative of {wv.name} (the Lie derivatives of stable "
                              "inversion), which is not kept: the operator 'delay()' is not differentiated")
        if sp.diff(phi, wv) != 0:
            raise _fail(p.ss, f"the inverse needs the time derivative of the known input '{wv.name}'; "
                              "make it a parameter or a discrete (Integer) input")
    return out


def _check_derivatives(ss: StateSpace, exprs) -> None:
    """A Lie derivative or Jacobian of the inverse (3.3)-(3.5) through a function without a derivative."""
    names = numeric_calls.missing_derivatives(exprs)
    if names:
        raise _fail(ss, "the inverse differentiates the model through a function (the Lie derivatives and "
                        f"Jacobians of stable inversion): {numeric_calls.derivative_hint(names)}")


def _relative_degrees(p: _Problem) -> _Degrees:
    """Differentiate each output along f until an input appears (3.3)–(3.4)."""
    n = len(p.xs)
    relative_degree, xi, phi_r, before_r = [], [], [], []
    for i, hi in enumerate(p.h):
        phi, previous = hi, None
        for k in range(n + 1):
            _check_derivatives(p.ss, [sp.diff(phi, u) for u in p.us if u in phi.free_symbols])
            depends = [u for u in p.us if u in phi.free_symbols and not _is_zero(sp.diff(phi, u), p.probes)]
            if depends:
                relative_degree.append(k)
                phi_r.append(phi)
                before_r.append(previous)          # L_f^(r-1) h (phi is its Lie derivative)
                break
            if k == n:
                raise _fail(p.ss, f"output '{p.ss.outputs[i]}' does not depend on any input: its relative "
                                  "degree is infinite, so it cannot be prescribed",
                            [f"inputs: {', '.join(p.ss.inputs)}"])
            xi.append(phi)
            previous, phi = phi, _lie(p, phi)
    return _Degrees(relative_degree=relative_degree, xi=xi, phi_r=phi_r, before_r=before_r)


def _lie_jacobian(p: _Problem, psi: sp.Expr, jac_f) -> list[sp.Expr]:
    """∂(L_f ψ)/∂x by the chain rule, Σ_j ∂²ψ/∂x_j∂x_k f_j + ∂ψ/∂x_j ∂f_j/∂x_k + ∂²ψ/∂t∂x_k,
    from ψ's derivatives and the Jacobian of f: for a small ψ (an output of relative degree
    1) far cheaper than differentiating the large L_f ψ itself, and the same function."""
    xs, f, n = p.xs, p.f, len(p.xs)
    psi_x = [sp.diff(psi, xj) for xj in xs]
    psi_t = sp.diff(psi, TIME)
    hessian = {}                             # ∂²ψ/∂x_j∂x_k, symmetric: each pair once
    for j in range(n):
        for k in range(j, n):
            hessian[j, k] = hessian[k, j] = sp.diff(psi_x[j], xs[k])
    return [sum((hessian[j, k] * f[j] + psi_x[j] * jac_f[j][k] for j in range(n)), sp.Integer(0))
            + sp.diff(psi_t, xk) for k, xk in enumerate(xs)]


def _trimmed(p: _Problem, usable: tuple) -> _Problem:
    """The operating point at the trim: the prescribed outputs at their start values, every
    derivative zero (f(x, u) = 0, h(x) = h(x0)), solved for the states and the inputs from the
    start values; the start values themselves where there is no trim, or no regular one
    (``usable``: β, ∂ξ/∂x, ∂f/∂x, ∂φ_r/∂x and ρ, see ``_regular``)."""
    trim = _trim(p)
    beta, jac_xi, jac_f, phi_x, rho = usable
    if trim is None or not (_regular(beta, jac_xi, jac_f, trim, rho) and _smooth_at(phi_x, trim)):
        return replace(p, op=OperatingPoint(values=p.op.values, source="start values (no regular trim found)"))
    values = dict(p.op.values)
    values.update({s.name: float(trim[s]) for s in p.xs + p.us})
    outputs = ", ".join(f"{o}={_evaluate(h, p.op_values):g}" for o, h in zip(p.ss.outputs, p.h))
    op = OperatingPoint(values=values, source=f"trim: {outputs} (the outputs' start values) and every "
                                              "derivative zero, solved for the states and inputs")
    return replace(p, op=op, op_values=point_values(p.ss, values))


def _trim(p: _Problem) -> dict | None:
    """Symbol -> value at the trim (see ``_trimmed``) by scipy's root finders, or None."""
    from scipy.optimize import root

    unknowns = p.xs + p.us
    fixed = {k: v for k, v in p.op_values.items() if k not in unknowns}
    targets = [_evaluate(h, p.op_values) for h in p.h]
    if not all(np.isfinite(targets)):
        return None
    funcs = _lambdified(unknowns, list(p.f) + [h - y for h, y in zip(p.h, targets)], fixed)
    z0 = np.array([p.op_values.get(s, 0.0) for s in unknowns], dtype=float)

    def residual(z):
        return np.asarray(funcs(*z), dtype=float)

    with np.errstate(all="ignore"):
        scale = 1.0 + np.abs(residual(z0)) if np.all(np.isfinite(residual(z0))) else np.ones(len(p.f) + len(p.h))
        for method in ("hybr", "lm"):
            try:
                sol = root(residual, z0, method=method)
            except (ValueError, TypeError, ZeroDivisionError, OverflowError):
                continue
            if not np.all(np.isfinite(sol.x)):
                continue
            res = residual(sol.x)
            if np.all(np.isfinite(res)) and np.max(np.abs(res) / scale) < TRIM_TOL:
                out = dict(p.op_values)
                out.update({s: float(v) for s, v in zip(unknowns, sol.x)})
                return out
    return None


def _at_equilibrium(p: _Problem, beta, jac_xi, jac_f, phi_x, rho) -> _Problem:
    """The start values are a degenerate point (e.g. standstill): use an equilibrium instead, if
    there is a regular one."""
    eq = _equilibrium(p.ss, p.f, p.xs, p.op_values)
    if eq is None or not (_regular(beta, jac_xi, jac_f, eq, rho) and _smooth_at(phi_x, eq)):
        return p
    values = dict(p.op.values)
    values.update({x.name: float(eq[x]) for x in p.xs})
    op = OperatingPoint(values=values, source="an equilibrium at the inputs' start values (the start "
                                              "values themselves are a degenerate point)")
    return replace(p, op=op, op_values=point_values(p.ss, values))


def _undefined_degree(ss: StateSpace, op: OperatingPoint, decoupling, singular_where) -> MdlError:
    q = len(ss.outputs)
    what = "L_g L_f^(r-1) h vanishes" if q == 1 else "the decoupling matrix is singular"
    return _fail(ss, f"relative degree of output{'s' if q > 1 else ''} "
                     f"{', '.join(repr(o) for o in ss.outputs)} is undefined at the operating point "
                     f"({what} there)",
                 [f"operating point ({op.source}): " + ", ".join(f"{k}={v:g}" for k, v in op.values.items()),
                  f"decoupling matrix: {np.array2string(decoupling, precision=4)}"]
                 + ([f"it vanishes where {_shortened(w)}" for w in singular_where]))


def _shortened(text: str) -> str:
    """A condition for a message: as it is, or its first SHOWN_CONDITION characters and its length
    (nested min/max can make a condition of thousands of characters)."""
    if len(text) <= SHOWN_CONDITION:
        return text
    return f"{text[:SHOWN_CONDITION]}... ({len(text)} characters in all)"


# ============================================================================ step 2: η

class _EtaChoice:
    """Which states may be η (section 3.2): ψ = (ξ, η) must be a local diffeomorphism at the
    operating point, and every if-expression of ξ whose condition depends on a state must be
    decided by η or the outputs."""

    def __init__(self, p: _Problem, deg: _Degrees, jac_xi_num: np.ndarray):
        self.p = p
        self.rho = deg.rho
        self.jac_xi_num = jac_xi_num
        self.output_states = {hi for hi in p.h if hi in p.xs}
        self.cond_states = []
        for e in deg.xi:
            for c in _atomic_conditions(e):
                states = c.free_symbols & set(p.xs)
                if states:
                    self.cond_states.append((c, states))

    def admissible(self, eta_set: tuple[sp.Symbol, ...]) -> tuple[bool, str]:
        known = set(eta_set) | self.output_states
        for c, states in self.cond_states:
            if not states <= known:
                missing = ", ".join(sorted(s.name for s in states - known))
                return False, (f"the if-expression condition '{c}' in ξ depends on {missing}, which neither "
                               "η nor the outputs determine")
        rest = [k for k, x in enumerate(self.p.xs) if x not in eta_set]
        sub = self.jac_xi_num[:, rest] if rest else np.zeros((self.rho, 0))
        if self.rho and (not np.all(np.isfinite(sub)) or np.linalg.matrix_rank(sub) < self.rho):
            return False, "ψ is not a local diffeomorphism there (its Jacobian is singular at the operating point)"
        return True, ""

    def switches_in_dynamics(self, x) -> int:
        fi = self.p.f[self.p.xs.index(x)]
        return sum(1 for c in _atomic_conditions(fi) if c.free_symbols & (set(self.p.xs) - self.output_states))


def _choose_eta(p: _Problem, deg: _Degrees, jac_xi_num: np.ndarray) -> tuple[tuple[sp.Symbol, ...], str]:
    """η and the reason for it: none, the annotation's or command line's, or the best admissible choice."""
    ss, d = p.ss, len(p.xs) - deg.rho
    choice = _EtaChoice(p, deg, jac_xi_num)
    if ss.eta_hint:        # (checked also without zero dynamics: a given η of dimension 0 is refused)
        return _given_eta(ss, choice, d, deg), f"given by the {ss.eta_hint_source}"
    if d == 0:
        ok, why = choice.admissible(())
        if not ok:
            raise _fail(ss, f"no admissible coordinate change ψ: {why}")
        return (), "no zero dynamics: the relative degree equals the number of states"
    return _best_eta(p, choice, d)


def _given_eta(ss: StateSpace, choice: _EtaChoice, d: int, deg: _Degrees) -> tuple[sp.Symbol, ...]:
    names = tuple(resolve_alias(ss, nme, set(ss.states))[0] or nme for nme in ss.eta_hint)
    for nme in names:
        if nme not in ss.states:
            raise _fail(ss, f"eta ({ss.eta_hint_source}): '{nme}' is not a state (nor an alias of one)"
                            f"{suggest(nme, ss.states)}; states are {', '.join(ss.states)}")
    if len(names) != d:
        raise _fail(ss, f"eta ({ss.eta_hint_source}) names {len(names)} state(s), but the zero dynamics "
                        f"has dimension {d} (= {len(ss.states)} states - relative degrees "
                        f"{tuple(deg.relative_degree)})")
    eta = tuple(var_symbol(nm) for nm in names)
    ok, why = choice.admissible(eta)
    if not ok:
        raise _fail(ss, f"eta = ({', '.join(names)}) from the {ss.eta_hint_source} is not admissible: {why}")
    return eta


def _best_eta(p: _Problem, choice: _EtaChoice, d: int) -> tuple[tuple[sp.Symbol, ...], str]:
    """The admissible η with the fewest switches left in ξ's dynamics, then the latest states."""
    xs = p.xs
    candidates = []
    failures = []
    for combo in itertools.combinations(xs, d):
        ok, why = choice.admissible(combo)
        if ok:
            score = (-sum(choice.switches_in_dynamics(x) for x in combo), -sum(xs.index(x) for x in combo))
            candidates.append((score, combo))
        else:
            failures.append((combo, why))
    if not candidates:
        lines = [f"eta = ({', '.join(s.name for s in c)}): {why}" for c, why in failures[:6]]
        raise _fail(p.ss, "no admissible choice of η: every choice leaves ψ singular or an if-expression "
                          "undecided in ξ", lines)
    candidates.sort(key=lambda c: c[0])
    eta = candidates[0][1]
    reason_bits = []
    if -candidates[0][0][0]:
        switching = ", ".join(s.name for s in eta if choice.switches_in_dynamics(s))
        reason_bits.append(f"the if-expression(s) in the dynamics of {switching} then sit in the zero dynamics "
                           "(section 3.2)")
    if choice.cond_states:
        reason_bits.append("the conditions of ξ's if-expressions are decided by η and the outputs")
    reason_bits.append("ψ is a local diffeomorphism at the operating point")
    return eta, "; ".join(reason_bits)


# ============================================================================ step 5: linearisation

@dataclass(frozen=True, kw_only=True)
class _Linearisation:
    """The Jacobians the linearised zero dynamics are made of."""

    jac_psi: list                  # ∂(ξ, η)/∂x
    beta: list                     # ∂φ_r/∂u
    phi_x: list                    # ∂φ_r/∂x
    f_eta_x: list
    f_eta_u: list
    rho: int
    d: int

    def zd_matrix(self, values) -> np.ndarray:
        """∂s/∂η by implicit differentiation of ψ⁻¹ and (3.9) at a point."""
        E = np.vstack([np.zeros((self.rho, self.d)), np.eye(self.d)])
        memo: dict = {}
        dx = np.linalg.solve(_matrix(self.jac_psi, values, memo), E)
        du = -np.linalg.solve(_matrix(self.beta, values, memo), _matrix(self.phi_x, values, memo) @ dx)
        return _matrix(self.f_eta_x, values, memo) @ dx + _matrix(self.f_eta_u, values, memo) @ du


def _classify_zero_dynamics(p: _Problem, lin: _Linearisation, reason: str):
    """∂s/∂η at the operating point, its eigenvalues and class (and the reason, amended)."""
    d = lin.d
    zd = lin.zd_matrix(p.op_values) if d else np.zeros((0, 0))
    eig = np.linalg.eigvals(zd) if d else np.zeros(0, dtype=complex)
    zd_class = classify(eig)
    if d and zd_class == "marginal" and not np.any(zd):
        # eta' does not depend on eta at all (thesis example 3.4): an integral of known signals,
        # stable in the thesis' sense -- it is integrated as an initial value problem
        try:
            elsewhere = [lin.zd_matrix(pt) for pt in p.probes]
        except np.linalg.LinAlgError:
            elsewhere = [np.ones((d, d))]
        if all(np.all(np.isfinite(m)) and not np.any(m) for m in elsewhere):
            zd_class = "stable"
            reason = reason + "; eta' does not depend on eta (an integral of the prescribed outputs, " \
                              "as in the thesis' example 3.4), so it is integrated causally"
    return zd, eig, zd_class, reason


def _regular(beta, jac_xi, jac_f, values, rho) -> bool:
    """Is the point usable for the linearisation: β non-singular, ξ's Jacobian of full rank, f smooth?"""
    B = _matrix(beta, values)
    if not np.all(np.isfinite(B)) or np.linalg.matrix_rank(B) < len(beta):
        return False
    if rho:
        J = _matrix(jac_xi, values)
        if not np.all(np.isfinite(J)) or np.linalg.matrix_rank(J) < rho:
            return False
    return bool(np.all(np.isfinite(_matrix(jac_f, values))))


def _smooth_at(phi_x, values) -> bool:
    """Are the derivatives of y^(r) finite there (not, e.g., omega^0.8 differentiated at omega = 0)?"""
    return bool(np.all(np.isfinite(_matrix(phi_x, values))))


def _equilibrium(ss: StateSpace, f, xs, values) -> dict | None:
    """A state x with f(x, u0, w0) = 0 near the start values (scipy's root finders), or None."""
    from scipy.optimize import root

    fixed = {k: v for k, v in values.items() if k not in xs}
    funcs = _lambdified(xs, f, fixed)
    x0 = np.array([values[x] for x in xs], dtype=float)
    scale = np.maximum(np.abs(x0), 1.0)

    def residual(z):
        return np.asarray(funcs(*z), dtype=float)

    for offset in (0.1, 1.0, 10.0):
        for method in ("hybr", "lm"):
            with np.errstate(all="ignore"):
                try:
                    sol = root(residual, x0 + offset * scale, method=method)
                except (ValueError, TypeError, ZeroDivisionError):
                    continue
                res = residual(sol.x) if np.all(np.isfinite(sol.x)) else None
            if sol.success and res is not None and np.all(np.isfinite(res)) and np.max(np.abs(res)) < 1e-6:
                out = dict(values)
                out.update({x: float(v) for x, v in zip(xs, sol.x)})
                return out
    return None


def classify(eig: np.ndarray) -> str:
    """Zero-dynamics class from its eigenvalues: none / stable / unstable / marginal."""
    if len(eig) == 0:
        return "none"
    scale = max(1.0, float(np.max(np.abs(eig))))
    tol = 1e-9 * scale
    re = np.real(eig)
    if np.any(re > tol):
        return "unstable"
    if np.any(np.abs(re) <= tol):
        return "marginal"
    return "stable"


def _is_linear_zero_dynamics(f_eta, symbols, psi_blocks, phi_r) -> bool:
    """True when f_η, φ_r and ψ⁻¹ are linear in ``symbols`` (x and u) with constant coefficients."""
    exprs = list(f_eta) + list(phi_r)
    for b in psi_blocks:
        if isinstance(b, NewtonBlock):
            return False
        exprs.append(b.expr)
    syms = set(symbols)
    for e in exprs:
        if e.atoms(sp.Piecewise, NoEvent):
            return False
        for s in syms:
            if sp.diff(e, s).free_symbols & syms:
                return False
    return True


def _zero_branches(beta, us) -> list[sp.Basic]:
    """The conditions of the if-expression branches where an entry of β is zero (e.g. no flow
    through the throttle once the manifold pressure reaches the ambient one): a single input's β
    vanishes there (several inputs: not searched)."""
    found: list[sp.Basic] = []
    if len(beta) != 1:
        return found
    for row in beta:
        for entry in row:
            for factor in sp.Mul.make_args(sp.factor_terms(entry)):
                if not isinstance(factor, sp.Piecewise):
                    continue
                for value, cond in factor.args:
                    if value == 0 and cond is not sp.true and not (cond.free_symbols & set(us)) \
                            and cond not in found:
                        found.append(cond)
    return found


def _where_singular(ss: StateSpace, beta, xs) -> list[str]:
    """Where β's state-dependent factors vanish (e.g. 'p_i = p_a'): zero branches of if-expressions,
    and roots of each factor along its state, found numerically around the operating point. A
    factor of several states (β a sum: a throttle's path and a brake's, each with its own states)
    is searched along each of them, the others at the operating point, for where it vanishes on a
    whole interval (a limit that is hit: no flow beyond p_i = p_a) or its real domain ends."""
    found: list[str] = []
    if len(beta) != 1 or len(beta[0]) != 1:
        return found
    op = operating_point(ss)
    pv = point_values(ss, op.values)
    for factor in sp.Mul.make_args(sp.factor_terms(beta[0][0])):
        states = sorted(factor.free_symbols & set(xs), key=lambda s: s.name)
        several = len(states) > 1
        pieces = factor.args if isinstance(factor, sp.Piecewise) and not several else [(factor, sp.true)]
        for x in states:
            for value, cond in pieces:
                if value == 0:
                    if cond is not sp.true:
                        _add(found, str(cond))
                    continue
                g = _lambdified([x], value, {k: v for k, v in pv.items() if k != x})
                for root in _roots(g, abs(op.values.get(x.name, 1.0)) or 1.0, intervals_only=several):
                    if root > 0:
                        _add(found, _root_label(x, root, ss.parameter_values))
    return found


def _add(found: list[str], label: str) -> None:
    if label not in found:
        found.append(label)


def _roots(g, x0: float, intervals_only: bool = False) -> list[float]:
    """Roots of ``g`` on [0, ROOT_RANGE x0]: sign changes on a grid refined by brentq, and the end of
    its real domain where it goes to zero there (the square-root factors of flow functions);
    ``intervals_only``: the starts of the intervals where it is 0 and the end of its domain only."""
    from scipy.optimize import brentq

    grid = np.linspace(0.0, ROOT_RANGE * x0, ROOT_GRID)
    with np.errstate(all="ignore"):
        vals = np.broadcast_to(np.asarray(g(grid.astype(complex)), dtype=complex), grid.shape)
    vals = np.where(np.abs(vals.imag) <= 1e-12 * (1 + np.abs(vals.real)), vals.real, np.nan)
    roots = []
    for k in range(len(grid) - 1):
        a, b = vals[k], vals[k + 1]
        if not (np.isfinite(a) and np.isfinite(b)):
            continue
        if a == 0.0 and (b == 0.0 or not intervals_only):
            if k == 0 or vals[k - 1] != 0.0:     # a stretch of zeros (beta = 0 on an interval) once
                roots.append(grid[k])
        elif a * b < 0 and not intervals_only:
            try:
                roots.append(brentq(lambda z: float(np.real(g(complex(z)))), grid[k], grid[k + 1]))
            except (ValueError, RuntimeError):
                pass
    tail = np.nonzero(np.isfinite(vals))[0]
    if len(tail) and tail[-1] < len(grid) - 1 and abs(vals[tail[-1]]) < 1e-3 * np.nanmax(np.abs(vals)):
        roots.append(grid[tail[-1]])
    return roots


def _root_label(x: sp.Symbol, root: float, parameters: Mapping[str, float]) -> str:
    """``x = 1.2`` or, where the root is a parameter's value, ``x = p_a (1e+05)``."""
    for pname, pval in parameters.items():
        if pval and abs(root - pval) <= 1e-3 * abs(pval):
            return f"{x.name} = {pname} ({pval:g})"
    return f"{x.name} = {root:.6g}"
