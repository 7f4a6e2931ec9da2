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
from typing import Mapping

import numpy as np
import sympy as sp

from mdlsim.dsl.diagnostics import Diagnostic, MdlError, suggest

from . import algebra
from .ir import InverseSystem, NewtonBlock, OperatingPoint, StateSpace
from .symbolic import LAMBDIFY_MODULES, TIME, NoEvent, var_symbol, xreplace_shared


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
            return float("nan")
    return c.real if abs(c.imag) <= 1e-12 * max(1.0, abs(c.real)) else float("nan")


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
    pv = _param_values(ss)
    values: dict[str, float] = {}
    for names, starts in ((ss.states, ss.x0), (ss.inputs, ss.u0), (ss.known, ss.w0)):
        for n, e in zip(names, starts):
            values[n] = _evaluate(sp.sympify(e), pv)
    source = "start values"
    if at:
        pool = set(ss.states) | set(ss.inputs) | set(ss.known)
        for n, v in at.items():
            if n not in pool:
                raise _fail(ss, f"--at: '{n}' is not a state or input of the model{suggest(n, pool)}")
            values[n] = float(v)
        source = "start values, with " + ", ".join(f"{n}={v:g}" for n, v in at.items()) + " given"
    return OperatingPoint(values=values, source=source)


def invert(ss: StateSpace, at: Mapping[str, float] | None = None) -> InverseSystem:
    """The inverse system of ``ss`` (see the module docstring)."""
    if ss.f is None:
        raise _fail(ss, "the inverse needs an explicit state-space form, but some algebraic blocks of this "
                        "model stay implicit (Newton solves)")
    n, q = len(ss.states), len(ss.outputs)
    if len(ss.inputs) != q:
        raise _fail(ss, f"inverse problem is not well posed: {q} output{'s' if q != 1 else ''} prescribed, "
                        f"{len(ss.inputs)} input{'s' if len(ss.inputs) != 1 else ''} to solve for",
                    [f"prescribed outputs: {', '.join(ss.outputs) or '(none)'}",
                     f"inputs solved for: {', '.join(ss.inputs) or '(none)'}",
                     "choose them with annotation(inverse(inputs={...}, outputs={...})) or --inputs/--outputs"])
    if q == 0:
        raise _fail(ss, "the model has no outputs to prescribe")
    xs = [var_symbol(s) for s in ss.states]
    us = [var_symbol(s) for s in ss.inputs]
    ws = [var_symbol(s) for s in ss.known]
    continuous_w = [w for w in ws if w.name not in ss.discrete]
    pv = _param_values(ss)
    op = operating_point(ss, at)
    op_values = point_values(ss, op.values)
    rng = np.random.default_rng(7)
    probes = []
    for _ in range(3):
        pt = dict(op_values)
        for s in xs + us:
            base = op_values.get(s, 0.0)
            pt[s] = base + (abs(base) * 0.1 + 0.1) * float(rng.uniform(0.5, 1.5))
        probes.append(pt)
    f = list(ss.f)
    h = list(ss.h[:q])

    def lie(phi):
        out = sum((sp.diff(phi, xj) * fj for xj, fj in zip(xs, f)), sp.Integer(0)) + sp.diff(phi, TIME)
        for wv in continuous_w:
            if sp.diff(phi, wv) != 0:
                raise _fail(ss, f"the inverse needs the time derivative of the known input '{wv.name}'; "
                                "make it a parameter or a discrete (Integer) input")
        return out

    # ------------------------------------------------------------ 1. relative degree
    relative_degree, xi, phi_r, before_r = [], [], [], []
    for i, hi in enumerate(h):
        phi, previous = hi, None
        for k in range(n + 1):
            depends = [u for u in us if u in phi.free_symbols and not _is_zero(sp.diff(phi, u), probes)]
            if depends:
                relative_degree.append(k)
                phi_r.append(phi)
                before_r.append(previous)          # L_f^(r-1) h (phi is its Lie derivative)
                break
            if k == n:
                raise _fail(ss, f"output '{ss.outputs[i]}' does not depend on any input: its relative degree "
                                "is infinite, so it cannot be prescribed",
                            [f"inputs: {', '.join(ss.inputs)}"])
            xi.append(phi)
            previous, phi = phi, lie(phi)
    rho = sum(relative_degree)
    if rho > n:
        raise _fail(ss, f"the relative degrees {tuple(relative_degree)} add up to more than the {n} states")
    # decoupling matrix (3.5) at the operating point
    beta = [[sp.diff(pr, u) for u in us] for pr in phi_r]
    jac_xi = [[sp.diff(e, x) for x in xs] for e in xi]
    jac_f = [[sp.diff(fi, x) for x in xs] for fi in f]

    def lie_jacobian(psi):
        """∂(L_f ψ)/∂x by the chain rule, Σ_j ∂²ψ/∂x_j∂x_k f_j + ∂ψ/∂x_j ∂f_j/∂x_k + ∂²ψ/∂t∂x_k,
        from ψ's derivatives and the Jacobian of f: for a small ψ (an output of relative degree
        1) far cheaper than differentiating the large L_f ψ itself, and the same function."""
        psi_x = [sp.diff(psi, xj) for xj in xs]
        psi_t = sp.diff(psi, TIME)
        hessian = {}                             # ∂²ψ/∂x_j∂x_k, symmetric: each pair once
        for j in range(n):
            for k in range(j, n):
                hessian[j, k] = hessian[k, j] = sp.diff(psi_x[j], xs[k])
        return [sum((hessian[j, k] * f[j] + psi_x[j] * jac_f[j][k] for j in range(n)), sp.Integer(0))
                + sp.diff(psi_t, xk) for k, xk in enumerate(xs)]

    # ∂φ_r/∂x, also the linearisation's
    phi_x = [lie_jacobian(psi) if r == 1 else [sp.diff(pr, x) for x in xs]
             for pr, psi, r in zip(phi_r, before_r, relative_degree)]
    if not at and not (_regular(beta, jac_xi, jac_f, op_values, rho) and _smooth_at(phi_x, op_values)):
        # the start values are a degenerate point (e.g. standstill): use an equilibrium instead
        eq = _equilibrium(ss, f, xs, op_values)
        if eq is not None and _regular(beta, jac_xi, jac_f, eq, rho) and _smooth_at(phi_x, eq):
            op_values = eq
            values = dict(op.values)
            values.update({x.name: float(eq[x]) for x in xs})
            op = OperatingPoint(values=values, source="an equilibrium at the inputs' start values (the start "
                                                      "values themselves are a degenerate point)")
            op_values = point_values(ss, values)
    decoupling = _matrix(beta, op_values)
    singular_where = _where_singular(ss, beta, xs)
    if not np.all(np.isfinite(decoupling)) or np.linalg.matrix_rank(decoupling) < q:
        what = "L_g L_f^(r-1) h vanishes" if q == 1 else "the decoupling matrix is singular"
        raise _fail(ss, f"relative degree of output{'s' if q > 1 else ''} "
                        f"{', '.join(repr(o) for o in ss.outputs)} is undefined at the operating point "
                        f"({what} there)",
                    [f"operating point ({op.source}): " + ", ".join(f"{k}={v:g}" for k, v in op.values.items()),
                     f"decoupling matrix: {np.array2string(decoupling, precision=4)}"]
                    + ([f"it vanishes where {w}" for w in singular_where]))
    affine = all(not (e.free_symbols & set(us)) for row in beta for e in row)
    alpha = [pr.xreplace({u: 0 for u in us}) for pr in phi_r] if affine else []

    # ------------------------------------------------------------ 2. η
    d = n - rho
    y_syms = tuple(tuple(y_symbol(o, k) for k in range(r + 1)) for o, r in zip(ss.outputs, relative_degree))
    output_states = set()
    for hi in h:
        if hi in xs:
            output_states.add(hi)
    cond_states = []
    for e in xi:
        for c in _atomic_conditions(e):
            states = c.free_symbols & set(xs)
            if states:
                cond_states.append((c, states))
    jac_xi_num = _matrix(jac_xi, op_values) if xi else np.zeros((0, n))

    def admissible(eta_set: tuple[sp.Symbol, ...]) -> tuple[bool, str]:
        known = set(eta_set) | output_states
        for c, states in cond_states:
            if not states <= known:
                missing = ", ".join(sorted(s.name for s in states - known))
                return False, f"the if-expression condition '{c}' in ξ depends on {missing}, which neither η nor the outputs determine"
        rest = [k for k, x in enumerate(xs) if x not in eta_set]
        sub = jac_xi_num[:, rest] if rest else np.zeros((rho, 0))
        if rho and (not np.all(np.isfinite(sub)) or np.linalg.matrix_rank(sub) < rho):
            return False, "ψ is not a local diffeomorphism there (its Jacobian is singular at the operating point)"
        return True, ""

    def switches_in_dynamics(x) -> int:
        fi = f[xs.index(x)]
        return sum(1 for c in _atomic_conditions(fi) if c.free_symbols & (set(xs) - output_states))

    if d == 0:
        eta: tuple[sp.Symbol, ...] = ()
        reason = "no zero dynamics: the relative degree equals the number of states"
        ok, why = admissible(())
        if not ok:
            raise _fail(ss, f"no admissible coordinate change ψ: {why}")
    elif ss.eta_hint:
        names = ss.eta_hint
        for nme in names:
            if nme not in ss.states:
                raise _fail(ss, f"eta ({ss.eta_hint_source}): '{nme}' is not a state{suggest(nme, ss.states)}; "
                                f"states are {', '.join(ss.states)}")
        if len(names) != d:
            raise _fail(ss, f"eta ({ss.eta_hint_source}) names {len(names)} state(s), but the zero dynamics "
                            f"has dimension {d} (= {n} states - relative degrees {tuple(relative_degree)})")
        eta = tuple(var_symbol(nm) for nm in names)
        ok, why = admissible(eta)
        if not ok:
            raise _fail(ss, f"eta = ({', '.join(names)}) from the {ss.eta_hint_source} is not admissible: {why}")
        reason = f"given by the {ss.eta_hint_source}"
    else:
        candidates = []
        failures = []
        for combo in itertools.combinations(xs, d):
            ok, why = admissible(combo)
            if ok:
                score = (-sum(switches_in_dynamics(x) for x in combo),
                         -sum(xs.index(x) for x in combo))
                candidates.append((score, combo))
            else:
                failures.append((combo, why))
        if not candidates:
            lines = [f"eta = ({', '.join(s.name for s in c)}): {why}" for c, why in failures[:6]]
            raise _fail(ss, "no admissible choice of η: every choice leaves ψ singular or an if-expression "
                            "undecided in ξ", lines)
        candidates.sort(key=lambda c: c[0])
        eta = candidates[0][1]
        sw = -candidates[0][0][0]
        reason_bits = []
        if sw:
            reason_bits.append(f"the if-expression(s) in the dynamics of {', '.join(s.name for s in eta if switches_in_dynamics(s))} "
                               "then sit in the zero dynamics (section 3.2)")
        if cond_states:
            reason_bits.append("the conditions of ξ's if-expressions are decided by η and the outputs")
        reason_bits.append("ψ is a local diffeomorphism at the operating point")
        reason = "; ".join(reason_bits)

    # ------------------------------------------------------------ 3. ψ⁻¹
    xi_syms = [s for ys, r in zip(y_syms, relative_degree) for s in ys[:r]]
    rest = [x for x in xs if x not in eta]
    residuals = [e - ys for e, ys in zip(xi, xi_syms)]
    try:
        psi_blocks = algebra.solve_system(residuals, rest) if rest else []
    except ValueError:
        raise _fail(ss, "the inverse coordinate change ψ⁻¹ is structurally singular") from None
    psi_closed = not any(isinstance(b, NewtonBlock) for b in psi_blocks)

    # ------------------------------------------------------------ 4. α, β, zero dynamics
    eta_idx = [xs.index(e) for e in eta]
    f_eta = [f[k] for k in eta_idx]
    jac_psi = [[sp.diff(e, x) for x in xs] for e in xi] + [[sp.Integer(1 if x == e else 0) for x in xs] for e in eta]
    f_eta_x = [jac_f[k] for k in eta_idx]
    f_eta_u = [[sp.diff(fe, u) for u in us] for fe in f_eta]

    # ------------------------------------------------------------ 5. linearised zero dynamics
    def zd_matrix(values) -> np.ndarray:
        """∂s/∂η by implicit differentiation of ψ⁻¹ and (3.9) at a point."""
        E = np.vstack([np.zeros((rho, d)), np.eye(d)])
        memo: dict = {}
        dx = np.linalg.solve(_matrix(jac_psi, values, memo), E)
        du = -np.linalg.solve(_matrix(beta, values, memo), _matrix(phi_x, values, memo) @ dx)
        return _matrix(f_eta_x, values, memo) @ dx + _matrix(f_eta_u, values, memo) @ du

    zd = zd_matrix(op_values) if d else np.zeros((0, 0))
    eig = np.linalg.eigvals(zd) if d else np.zeros(0, dtype=complex)
    zd_class = classify(eig)
    if d and zd_class == "marginal" and not np.any(zd):
        # eta' does not depend on eta at all (thesis example 3.4): an integral of known signals,
        # stable in the thesis' sense -- it is integrated as an initial value problem
        try:
            elsewhere = [zd_matrix(pt) for pt in probes]
        except np.linalg.LinAlgError:
            elsewhere = [np.ones((d, d))]
        if all(np.all(np.isfinite(m)) and not np.any(m) for m in elsewhere):
            zd_class = "stable"
            reason = reason + "; eta' does not depend on eta (an integral of the prescribed outputs, " \
                              "as in the thesis' example 3.4), so it is integrated causally"
    zd_linear = d > 0 and _is_linear_zero_dynamics(f_eta, xs, us, psi_closed, psi_blocks, eta, phi_r, affine)
    notes = []
    if singular_where:
        notes.append("the relative degree is only generically defined: β vanishes where "
                     + "; ".join(singular_where))
    return InverseSystem(
        statespace=ss, relative_degree=tuple(relative_degree), xi=tuple(xi), y_symbols=y_syms,
        eta=tuple(e.name for e in eta), eta_reason=reason, psi_blocks=tuple(psi_blocks), psi_closed=psi_closed,
        phi_r=tuple(phi_r), affine=affine, alpha=tuple(alpha), beta=tuple(tuple(r) for r in beta),
        f_eta=tuple(f_eta), jac_psi=tuple(tuple(r) for r in jac_psi), phi_x=tuple(tuple(r) for r in phi_x),
        f_eta_x=tuple(tuple(r) for r in f_eta_x), f_eta_u=tuple(tuple(r) for r in f_eta_u),
        operating_point=op, decoupling=decoupling, zd_matrix=zd, zd_eigenvalues=eig, zd_class=zd_class,
        zd_linear=zd_linear, singular_where=tuple(singular_where), notes=tuple(notes))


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
    funcs = sp.lambdify(xs, [fi.xreplace(fixed) for fi in f], modules=LAMBDIFY_MODULES)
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


def _is_linear_zero_dynamics(f_eta, xs, us, psi_closed, psi_blocks, eta, phi_r, affine) -> bool:
    """True when every expression involved is linear with constant coefficients (a linear model)."""
    exprs = list(f_eta) + list(phi_r)
    for b in psi_blocks:
        if isinstance(b, NewtonBlock):
            return False
        exprs.append(b.expr)
    syms = set(xs) | set(us)
    for e in exprs:
        if e.atoms(sp.Piecewise, NoEvent):
            return False
        for s in syms:
            if sp.diff(e, s).free_symbols & syms:
                return False
    return psi_closed and affine


def _where_singular(ss: StateSpace, beta, xs) -> list[str]:
    """Where β's state-dependent factors vanish (e.g. 'p_i = p_a'): zero branches of if-expressions,
    and roots of each factor along its state, found numerically around the operating point."""
    from scipy.optimize import brentq

    found: list[str] = []
    if len(beta) != 1 or len(beta[0]) != 1:
        return found
    pv = point_values(ss, operating_point(ss).values)
    op = operating_point(ss)
    others = {}
    expr = beta[0][0]
    for factor in sp.Mul.make_args(sp.factor_terms(expr)):
        states = factor.free_symbols & set(xs)
        if len(states) != 1:
            continue
        (x,) = states
        pieces = factor.args if isinstance(factor, sp.Piecewise) else [(factor, sp.true)]
        for value, cond in pieces:
            if value == 0:
                if cond is not sp.true:
                    found.append(str(cond))
                continue
            fixed = {k: v for k, v in {**pv, **others}.items() if k != x}
            g = sp.lambdify(x, value.xreplace(fixed), modules=LAMBDIFY_MODULES)
            x0 = abs(op.values.get(x.name, 1.0)) or 1.0
            grid = np.linspace(0.0, 4.0 * x0, 4001)
            with np.errstate(all="ignore"):
                vals = np.broadcast_to(np.asarray(g(grid.astype(complex)), dtype=complex), grid.shape)
            vals = np.where(np.abs(vals.imag) <= 1e-12 * (1 + np.abs(vals.real)), vals.real, np.nan)
            roots = []
            for k in range(len(grid) - 1):
                a, b = vals[k], vals[k + 1]
                if not (np.isfinite(a) and np.isfinite(b)):
                    continue
                if a == 0.0:
                    roots.append(grid[k])
                elif a * b < 0:
                    try:
                        roots.append(brentq(lambda z: float(np.real(g(complex(z)))), grid[k], grid[k + 1]))
                    except (ValueError, RuntimeError):
                        pass
            # the square-root factors of flow functions vanish at the end of their domain
            tail = np.nonzero(np.isfinite(vals))[0]
            if len(tail) and tail[-1] < len(grid) - 1 and abs(vals[tail[-1]]) < 1e-3 * np.nanmax(np.abs(vals)):
                roots.append(grid[tail[-1]])
            for root in roots:
                if root <= 0:
                    continue
                label = f"{x.name} = {root:.6g}"
                for pname, pval in ss.parameter_values.items():
                    if pval and abs(root - pval) <= 1e-3 * abs(pval):
                        label = f"{x.name} = {pname} ({pval:g})"
                        break
                if label not in found:
                    found.append(label)
    return found
