"""The inverse simulation module: ψ⁻¹ (``states``), u = β⁻¹(y⁽ʳ⁾ − α) (``inputs``, eq. 3.9), the
zero dynamics η′ = s(η, Y) (eq. 3.10) and its Jacobian, and ``simulate``.

Everything is evaluated on whole arrays: an algebraic inverse model (no zero dynamics) runs over
the whole time grid in one vectorised pass; the zero-dynamics solvers (``mdlsim.stdlib.zerodynamics``)
call these functions on whole trajectories too.
"""
from __future__ import annotations

import numpy as np
import sympy as sp

from ..algebra import Assignment, NewtonBlock
from ..inversion import InverseSystem
from ..symbolic import var_symbol
from .common import (BlockEmitter, CompiledPrinter, Printer, comment_text, cse_lines, header, needed_blocks,
                     py_literal)
from .forward import _names_for, _unpack, algebraic_symbols, model_function, preamble


def _matrix_lines(pr: Printer, name: str, rows, indent: str = "    ") -> list[str]:
    flat = [e for row in rows for e in row]
    if not flat:
        return [f"{indent}{name} = None"]
    lines, exprs = cse_lines(pr, flat, indent, prefix=f"_{name}")
    ncol = len(rows[0])
    body = ", ".join("[" + ", ".join(exprs[i * ncol:(i + 1) * ncol]) + "]" for i in range(len(rows)))
    lines.append(f"{indent}{name} = _rt.stack2([{body}])")
    return lines


def _closed_psi_inverse(inv: InverseSystem) -> list:
    """The closed-form blocks of psi^-1 in terms of (Y, eta) only (each block's expression with the
    earlier ones substituted), for one common-subexpression pass over all of them."""
    closed, sub = [], {}
    for b in inv.psi_blocks:
        sub[b.var] = b.expr.xreplace(sub)
        closed.append(sub[b.var])
    return closed


def _compiled_parameters(cpr: CompiledPrinter, ss) -> list[str]:
    """The compiled flavours' parameters, one local each from the array P."""
    allp = [cpr.names[n] for n in ss.parameters] + [cpr.names[n] for n, _ in ss.dependent]
    return [f"    {name} = P[{k}]" for k, name in enumerate(allp)]


def _compiled_point_data(cpr: CompiledPrinter, inv: InverseSystem, ind: str, w_at: str, y_at: str) -> list[str]:
    """The known inputs (``w_at.format(k)``), the piecewise-constant variables made from them and
    the prescribed outputs with their derivatives (``y_at.format(row)``) at one grid point."""
    ss = inv.statespace
    lines = [f"{ind}{cpr.names[n]} = {w_at.format(k)}" for k, n in enumerate(ss.known)]
    lines += [f"{ind}{cpr.doprint(b.var)} = {cpr.doprint(b.expr)}" for b in ss.known_blocks]
    symbols = [sym for group in inv.y_symbols for sym in group]
    lines += [f"{ind}{cpr.doprint(sym)} = {y_at.format(row)}" for row, sym in enumerate(symbols)]
    return lines


def _compiled_algebraic_inverse(inv: InverseSystem, names) -> list[str]:
    """The numba flavour of ``_states`` and ``_inputs`` for an algebraic inverse model (no zero
    dynamics, ψ⁻¹ in closed form, u affine): one loop over the grid computing x = ψ⁻¹(Y) and α, β
    of (3.9) point by point, without the whole-grid temporaries of the NumPy passes
    (``mdlsim.stdlib.fastode.algebraic_inverse`` compiles and calls it; the division by β stays there)."""
    ss = inv.statespace
    if inv.eta or not inv.psi_closed or not inv.affine:
        return ["NUMBA_INVERSE = False   # zero dynamics, a numeric psi^-1 or a non-affine input: NumPy only", ""]
    cpr = CompiledPrinter(names, fast_powers=True)
    q = len(ss.inputs)
    lines = ["NUMBA_INVERSE = True", "",
             "def _inverse_n(_tt, Y, w, P, _x, _ab):",
             '    """psi^-1 and alpha, beta of (3.9) at every grid point, one compiled loop: Y (rows of all',
             '    outputs and their derivatives, N), w (known inputs, N), P (parameters) -> _x (states, N),',
             '    _ab (alpha then beta row by row, N)."""']
    lines += _compiled_parameters(cpr, ss)
    lines.append("    for _k in range(_tt.shape[0]):")
    ind = "        "
    lines.append(f"{ind}t = _tt[_k]")
    lines += _compiled_point_data(cpr, inv, ind, "w[{}, _k]", "Y[{}, _k]")
    body, exprs = cse_lines(cpr, _closed_psi_inverse(inv), ind, prefix="_s")
    lines += body
    lines += [f"{ind}{cpr.doprint(b.var)} = {e}" for b, e in zip(inv.psi_blocks, exprs)]
    lines += [f"{ind}_x[{k}, _k] = {cpr.names[n]}" for k, n in enumerate(ss.states)]
    body, exprs = cse_lines(cpr, list(inv.alpha) + [e for r in inv.beta for e in r], ind, prefix="_a")
    lines += body
    lines += [f"{ind}_ab[{k}, _k] = {e}" for k, e in enumerate(exprs)]
    assert len(exprs) == q + q * q
    lines.append("")
    return lines


def _gauss_lines(m: int, ind: str, singular: str) -> list[str]:
    """Gaussian elimination with partial pivoting of the local array ``_A`` (m, m + 1), in place:
    the solution ends in its last column; ``singular`` is the statement run on a zero pivot (a
    NaN right-hand side comes out NaN)."""
    leave = [] if singular.startswith("return") else [f"{ind}        break"]
    return [f"{ind}for _j in range({m}):",
            f"{ind}    _p = _j",
            f"{ind}    for _i in range(_j + 1, {m}):",
            f"{ind}        if abs(_A[_i, _j]) > abs(_A[_p, _j]):",
            f"{ind}            _p = _i",
            f"{ind}    if not _A[_p, _j] != 0.0:",
            f"{ind}        {singular}"] + leave + [
            f"{ind}    for _c in range({m + 1}):",
            f"{ind}        _A[_j, _c], _A[_p, _c] = _A[_p, _c], _A[_j, _c]",
            f"{ind}    for _i in range(_j + 1, {m}):",
            f"{ind}        _f = _A[_i, _j] / _A[_j, _j]",
            f"{ind}        for _c in range(_j, {m + 1}):",
            f"{ind}            _A[_i, _c] -= _f * _A[_j, _c]",
            f"{ind}for _j in range({m - 1}, -1, -1):",
            f"{ind}    _acc = _A[_j, {m}]",
            f"{ind}    for _c in range(_j + 1, {m}):",
            f"{ind}        _acc -= _A[_j, _c] * _A[_c, {m}]",
            f"{ind}    _A[_j, {m}] = _acc / _A[_j, _j]"]


def _compiled_newton(cpr: CompiledPrinter, b: NewtonBlock, ind: str, tear_offset: int, status: int) -> list[str]:
    """A torn block of psi^-1 solved at one point: the damped Newton of ``runtime.newton`` (a step
    halved up to six times while it makes the residual worse), its guess and its solution in
    ``tear[tear_offset:]`` (the previous grid point's solution: the next point's guess); a block
    that does not converge makes the point function return ``status``."""
    m = len(b.tears)
    z = [cpr.doprint(s) for s in b.tears]
    res = [cpr.doprint(r) for r in b.residuals]
    jac = [[cpr.doprint(e) for e in row] for row in b.jacobian]
    inner = [f"{ind}    {cpr.doprint(a.var)} = {cpr.doprint(a.expr)}" for a in b.inner]
    lines = [f"{ind}# {comment_text(', '.join(s.name for s in b.unknowns))}: Newton on the torn block"]
    lines += [f"{ind}_v{j} = tear[{tear_offset + j}]" for j in range(m)]
    lines += [f"{ind}_base{j} = _v{j}" for j in range(m)] + [f"{ind}_d{j} = 0.0" for j in range(m)]
    lines += [f"{ind}_before = math.inf", f"{ind}_fac = 1.0", f"{ind}_halved = 0", f"{ind}_ok = False",
              f"{ind}for _it in range(400):"]
    lines += [f"{ind}    {z[j]} = _v{j}" for j in range(m)]
    lines += inner
    lines += [f"{ind}    _r{j} = {res[j]}" for j in range(m)]
    size = " + ".join(f"abs(_r{j})" for j in range(m)) if m > 1 else "abs(_r0)"
    lines += [f"{ind}    _after = {size}",
              f"{ind}    if _it > 0 and not (_after <= _before * (1 + 1e-12) or _after <= 1e-10) and _halved < 6:",
              f"{ind}        _fac *= 0.5",
              f"{ind}        _halved += 1"]
    lines += [f"{ind}        _v{j} = _base{j} + _fac * _d{j}" for j in range(m)]
    lines += [f"{ind}        continue"]
    steps = " or ".join(f"abs(_fac * _d{j}) >= 1e-10 * (1.0 + abs(_v{j}))" for j in range(m))
    lines += [f"{ind}    if _it > 0 and not ({steps}):", f"{ind}        _ok = True", f"{ind}        break"]
    if m == 1:
        lines += [f"{ind}    _d0 = -_r0 / ({jac[0][0]})"]
    else:
        lines += [f"{ind}    _A = np.empty(({m}, {m + 1}))"]
        lines += [f"{ind}    _A[{i}, {j}] = {jac[i][j]}" for i in range(m) for j in range(m)]
        lines += [f"{ind}    _A[{i}, {m}] = -_r{i}" for i in range(m)]
        lines += _gauss_lines(m, ind + "    ", f"_A[:, {m}] = math.nan")
        lines += [f"{ind}    _d{j} = _A[{j}, {m}]" for j in range(m)]
    finite = " and ".join(f"math.isfinite(_d{j})" for j in range(m))
    lines += [f"{ind}    if not ({finite}):", f"{ind}        break",
              f"{ind}    _before = _after", f"{ind}    _fac = 1.0", f"{ind}    _halved = 0"]
    lines += [f"{ind}    _base{j} = _v{j}" for j in range(m)]
    lines += [f"{ind}    _v{j} = _v{j} + _d{j}" for j in range(m)]
    lines += [f"{ind}if not _ok:", f"{ind}    return {status}"]
    lines += [f"{ind}tear[{tear_offset + j}] = _v{j}" for j in range(m)]
    return lines


def _compiled_zero_dynamics(inv: InverseSystem, names) -> list[str]:
    """The numba flavour of ``_states``, ``_inputs`` and ``_zero_dynamics`` at one grid point, for
    ``mdlsim.stdlib.fastode``'s step-by-step BDF2 of stable zero dynamics (eq. 3.10): x = psi^-1(Y, eta)
    (closed-form blocks and torn blocks by Newton), u from (3.9) and s = f_eta(x, u). Models with
    a non-affine input, or without zero dynamics, have none."""
    ss = inv.statespace
    if not inv.eta or not inv.affine:
        return ["NUMBA_ZERO_DYNAMICS = False   # no zero dynamics, or a non-affine input: NumPy only", ""]
    cpr = CompiledPrinter(names, fast_powers=True)
    q = len(ss.inputs)
    op = inv.operating_point
    start = tuple(float(op.values.get(s.name, 0.0)) for b in inv.psi_blocks if isinstance(b, NewtonBlock)
                  for s in b.tears)
    torn = tuple(f"psi{k} (unknowns {', '.join(s.name for s in b.unknowns)})"
                 for k, b in enumerate(inv.psi_blocks) if isinstance(b, NewtonBlock))
    lines = ["NUMBA_ZERO_DYNAMICS = True",
             f"_ZD_TEAR_START = {start!r}   # the torn blocks' unknowns at the operating point: the first guess",
             f"_ZD_TORN_BLOCKS = {py_literal(torn)}",
             "",
             "def _zd_point_n(t, Yk, wk, P, eta, tear, x, u, s):",
             '    """At one grid point: x = psi^-1(Y, eta), u = beta^-1 (y^(r) - alpha) (3.9) and s = f_eta(x, u)',
             "    (3.10). Yk: all outputs and their derivatives, wk: the known inputs, tear: the torn blocks'",
             "    unknowns (guess in, solution out). Returns 0, k + 1 when the k-th torn block does not",
             '    converge, or -1 when beta is singular."""']
    lines += _compiled_parameters(cpr, ss)
    ind = "    "
    lines += _compiled_point_data(cpr, inv, ind, "wk[{}]", "Yk[{}]")
    lines += [f"{ind}{cpr.names[n]} = eta[{k}]" for k, n in enumerate(inv.eta)]
    offset = newton = 0
    for b in inv.psi_blocks:
        if isinstance(b, NewtonBlock):
            newton += 1
            lines += _compiled_newton(cpr, b, ind, offset, newton)
            offset += len(b.tears)
            lines += [f"{ind}{cpr.doprint(a.var)} = {cpr.doprint(a.expr)}" for a in b.inner]
        else:
            lines.append(f"{ind}{cpr.doprint(b.var)} = {cpr.doprint(b.expr)}")
    lines += [f"{ind}x[{k}] = {cpr.names[n]}" for k, n in enumerate(ss.states)]
    body, exprs = cse_lines(cpr, list(inv.alpha) + [e for r in inv.beta for e in r], ind, prefix="_a")
    lines += body
    yr = [cpr.doprint(group[-1]) for group in inv.y_symbols]
    if q == 1:
        lines += [f"{ind}_u0 = ({yr[0]} - ({exprs[0]})) / ({exprs[1]})",
                  f"{ind}if not math.isfinite(_u0):", f"{ind}    return -1", f"{ind}u[0] = _u0"]
    else:
        lines += [f"{ind}_A = np.empty(({q}, {q + 1}))"]
        lines += [f"{ind}_A[{i}, {j}] = {exprs[q + i * q + j]}" for i in range(q) for j in range(q)]
        lines += [f"{ind}_A[{i}, {q}] = {yr[i]} - ({exprs[i]})" for i in range(q)]
        lines += _gauss_lines(q, ind, "return -1")
        lines += [f"{ind}u[{i}] = _A[{i}, {q}]" for i in range(q)]
    lines += [f"{ind}{cpr.names[n]} = u[{k}]" for k, n in enumerate(ss.inputs)]
    body, exprs = cse_lines(cpr, list(inv.f_eta), ind, prefix="_z")
    lines += body
    lines += [f"{ind}s[{k}] = {e}" for k, e in enumerate(exprs)]
    lines += [f"{ind}return 0", ""]
    return lines


def _compiled_outputs(inv: InverseSystem, names) -> list[str]:
    """The numba flavour of ``_outputs`` over the grid: the forward model's h(x, u) point by point
    from the inverse run's states and inputs, without ``_outputs``' whole-grid temporaries. None
    (NUMBA_OUTPUTS false) where an output needs a torn block (Newton) of the forward model."""
    ss = inv.statespace
    conditions = {e.symbol: e.condition for e in ss.events}
    results = list(ss.output_exprs)
    targets = set().union(*(sp.sympify(e).free_symbols for e in results)) if results else set()
    idx = needed_blocks(ss.blocks, targets, conditions)
    if not results or any(isinstance(ss.blocks[k], NewtonBlock) for k in idx):
        return ["NUMBA_OUTPUTS = False   # an output needs a torn block of the forward model: NumPy only", ""]
    cpr = CompiledPrinter(names, fast_powers=True)
    lines = ["NUMBA_OUTPUTS = True", "",
             "def _outputs_grid_n(_tt, X, U, w, P, _y):",
             '    """OUTPUTS then EXTRA_OUTPUTS (the forward model\'s h) at every grid point, one compiled loop:',
             '    X (states, N), U (inputs, N), w (known inputs, N), P (parameters) -> _y (outputs, N)."""']
    lines += _compiled_parameters(cpr, ss)
    ind = "        "
    lines.append("    for _k in range(_tt.shape[0]):")
    lines.append(f"{ind}t = _tt[_k]")
    for group, var in ((ss.states, "X"), (ss.inputs, "U"), (ss.known, "w")):
        lines += [f"{ind}{cpr.names[n]} = {var}[{k}, _k]" for k, n in enumerate(group)]
    lines += BlockEmitter(cpr, conditions, frozen=False).emit(ss.blocks, idx, ind, {})
    body, exprs = cse_lines(cpr, results, ind, prefix="_o")
    lines += body
    lines += [f"{ind}_y[{k}, _k] = {e}" for k, e in enumerate(exprs)]
    lines.append("")
    return lines


def generate_inverse(inv: InverseSystem, source_hash: str, version: str, regenerate: str) -> str:
    ss = inv.statespace
    names = _names_for(ss)
    for group in inv.y_symbols:
        for s in group:
            names.add(s.name)
    pr = Printer(names, fast_powers=True)
    block_labels = {k: f"block{k}" for k, b in enumerate(ss.blocks) if isinstance(b, NewtonBlock)}
    psi_labels = {k: f"psi{k}" for k, b in enumerate(inv.psi_blocks) if isinstance(b, NewtonBlock)}
    out = header("inverse", ss, source_hash, version, regenerate)
    out += preamble(ss, pr, "inverse", f"Inverse simulation of {comment_text(ss.name)} by stable inversion "
                    "(Froberg 2005, chapter 3).", source_hash, version, block_labels)
    op = inv.operating_point
    eta_start = tuple(float(op.values[n]) for n in inv.eta)
    out += [
        f"ETA = {py_literal(inv.eta)}",
        f"RELATIVE_DEGREE = {py_literal(inv.relative_degree)}",
        f"ETA_REASON = {py_literal(inv.eta_reason)}",
        f"PSI_INVERSE = {py_literal('closed form' if inv.psi_closed else 'numeric (Newton)')}",
        f"OPERATING_POINT = {py_literal({k: float(v) for k, v in op.values.items()})}",
        f"ETA_OPERATING_POINT = {py_literal(eta_start)}",
        f"ZD_MATRIX = np.array({py_literal(inv.zd_matrix.tolist())}, dtype=float).reshape({len(inv.eta)}, {len(inv.eta)})",
        f"ZD_EIGENVALUES = np.array({py_literal([complex(e) for e in inv.zd_eigenvalues])}, dtype=complex)",
        f"ZD_CLASS = {py_literal(inv.zd_class)}",
        f"ZD_LINEAR = {py_literal(bool(inv.zd_linear))}",
        f"SINGULAR_WHERE = {py_literal(inv.singular_where)}",
        "",
    ]
    for k, b in enumerate(inv.psi_blocks):
        if isinstance(b, NewtonBlock):
            guess = []
            for tsym in b.tears:
                guess.append(float(op.values.get(tsym.name, 0.0)))
            out.append(f"NEWTON_START[{psi_labels[k]!r}] = {tuple(guess)!r}")
    out.append("")

    def unpack_y(indent="    "):
        lines = []
        for i, group in enumerate(inv.y_symbols):
            idents = ", ".join(pr.doprint(s) for s in group)
            lines.append(f"{indent}{idents}{',' if len(group) == 1 else ''} = Y[{i}][:{len(group)}]")
        return lines

    def unpack_eta(indent="    "):
        return [f"{indent}{pr.names[n]} = eta[{k}]" for k, n in enumerate(inv.eta)]

    allp = [pr.names[n] for n in ss.parameters] + [pr.names[n] for n, _ in ss.dependent]
    p_unpack = [f"    ({', '.join(allp)},) = P"] if allp else []
    w_unpack = [f"    {pr.names[n]} = w[{k}]" for k, n in enumerate(ss.known)]
    # piecewise-constant variables (functions of parameters and discrete known inputs, e.g. a gear ratio)
    w_unpack += [f"    {pr.doprint(b.var)} = {pr.doprint(b.expr)}" for b in ss.known_blocks]

    # --------------------------------------------------------------- ψ⁻¹
    out.append("def _states(t, Y, eta, w, P, guess=None):")
    out.append('    """x = psi^-1(xi, eta): the states that produce the prescribed outputs."""')
    out += p_unpack + w_unpack + unpack_y() + unpack_eta()
    if inv.psi_closed:
        lines, exprs = cse_lines(pr, _closed_psi_inverse(inv), "    ", prefix="_s")
        out += lines
        out += [f"    {pr.doprint(b.var)} = {e}" for b, e in zip(inv.psi_blocks, exprs)]
    else:
        em = BlockEmitter(pr, {}, frozen=False)
        out += em.emit(inv.psi_blocks, range(len(inv.psi_blocks)), "    ", psi_labels)
    out.append(f"    return _rt.stack([{', '.join(pr.names[n] for n in ss.states)}])")
    out.append("")
    # --------------------------------------------------------------- (3.9)
    us = [var_symbol(n) for n in ss.inputs]
    out.append("def _inputs(t, Y, x, w, P, guess=None):")
    out.append('    """u = beta^-1 (y^(r) - alpha), eq. (3.9): alpha and beta evaluated, beta solved numerically."""')
    out += p_unpack + w_unpack + unpack_y()
    out += [f"    {pr.names[n]} = x[{k}]" for k, n in enumerate(ss.states)]
    yr = [group[-1] for group in inv.y_symbols]
    if inv.affine:
        lines, exprs = cse_lines(pr, list(inv.alpha) + [e for row in inv.beta for e in row], "    ", prefix="_a")
        out += lines
        q = len(us)
        out.append(f"    alpha = _rt.stack([{', '.join(exprs[:q])}])")
        beta = exprs[q:]
        rows = ", ".join("[" + ", ".join(beta[i * q:(i + 1) * q]) + "]" for i in range(q))
        out.append(f"    beta = _rt.stack2([{rows}])")
        out.append(f"    y_r = _rt.stack([{', '.join(pr.doprint(s) for s in yr)}])")
        out.append("    return _rt.solve_decoupling(beta, y_r - alpha, t)")
    else:
        # non-affine (3.1.3): solve phi_r(x, u) = y^(r) for u by Newton, Jacobian beta(x, u)
        uid = [pr.names[n] for n in ss.inputs]
        out.append(f"    def _phi({', '.join(uid)}):")
        res = ", ".join(f"{pr.doprint(e)} - {pr.doprint(y)}" for e, y in zip(inv.phi_r, yr))
        jac = ", ".join("(" + ", ".join(pr.doprint(e) for e in row) + ",)" for row in inv.beta)
        out.append(f"        return ({res},), ({jac},)")
        out.append("    u = _rt.newton(_phi, INPUT_START, guess, t, 'the input equation (3.9)')")
        out.append("    return _rt.stack(u)")
    out.append("")
    out += _compiled_algebraic_inverse(inv, names)
    out += _compiled_zero_dynamics(inv, names)
    out += _compiled_outputs(inv, names)
    # --------------------------------------------------------------- zero dynamics
    out.append("def _zero_dynamics(t, Y, x, u, w, P):")
    out.append('    """eta\' = f_eta(x, u) at x = psi^-1(Y, eta) and u from (3.9): eq. (3.10)."""')
    if inv.eta:
        out += p_unpack + w_unpack
        out += [f"    {pr.names[n]} = x[{k}]" for k, n in enumerate(ss.states)]
        out += [f"    {pr.names[n]} = u[{k}]" for k, n in enumerate(ss.inputs)]
        lines, exprs = cse_lines(pr, list(inv.f_eta), "    ", prefix="_z")
        out += lines
        out.append(f"    return _rt.stack([{', '.join(exprs)}])")
    else:
        out.append("    return None")
    out.append("")
    out.append("def _zd_jacobian(t, Y, x, u, w, P):")
    out.append('    """d s / d eta by implicit differentiation through psi^-1 and (3.9), shape (d, d, ...)."""')
    if inv.eta:
        out += p_unpack + w_unpack
        out += [f"    {pr.names[n]} = x[{k}]" for k, n in enumerate(ss.states)]
        out += [f"    {pr.names[n]} = u[{k}]" for k, n in enumerate(ss.inputs)]
        out += _matrix_lines(pr, "Jpsi", inv.jac_psi)
        out += _matrix_lines(pr, "Phi_x", inv.phi_x)
        out += _matrix_lines(pr, "Phi_u", inv.beta)
        out += _matrix_lines(pr, "F_x", inv.f_eta_x)
        out += _matrix_lines(pr, "F_u", inv.f_eta_u)
        out.append(f"    return _rt.zero_dynamics_jacobian(Jpsi, Phi_x, Phi_u, F_x, F_u, {sum(inv.relative_degree)})")
    else:
        out.append("    return None")
    out.append("")
    # --------------------------------------------------------------- the forward model's outputs and algebraics
    alg = algebraic_symbols(ss)
    out += model_function("_outputs(t, x, u, w, P, mode=None, guess=None)", "OUTPUTS then EXTRA_OUTPUTS (the forward model's h).",
                          ss, pr, list(ss.output_exprs), block_labels, frozen=False)
    out += model_function("_algebraic(t, x, u, w, P, mode=None, guess=None)", "Every algebraic variable (ALGEBRAIC).",
                          ss, pr, alg, block_labels, frozen=False)
    # --------------------------------------------------------------- public API
    out += [
        "def states(Y, eta=None, p=None, w=None, t=None):",
        '    """psi^-1: the states for Y (dict output -> array (r+1, ...)) and eta (array (len(ETA), ...))."""',
        "    Y, eta, w, P, t = _rt.prepare_inverse_call(_MODULE, Y, eta, w, p, t)",
        "    with np.errstate(all='ignore'):",
        "        return _states(t, Y, eta, w, P)",
        "",
        "def inputs(Y, eta=None, p=None, w=None, t=None):",
        '    """u_d = beta^-1 (y_d^(r) - alpha), eq. (3.9)."""',
        "    Y, eta, w, P, t = _rt.prepare_inverse_call(_MODULE, Y, eta, w, p, t)",
        "    with np.errstate(all='ignore'):",
        "        return _inputs(t, Y, _states(t, Y, eta, w, P), w, P)",
        "",
        "def zero_dynamics(Y, eta=None, p=None, w=None, t=None):",
        '    """eta\' = s(eta, Y), eq. (3.10) (None when there are no zero dynamics)."""',
        "    Y, eta, w, P, t = _rt.prepare_inverse_call(_MODULE, Y, eta, w, p, t)",
        "    with np.errstate(all='ignore'):",
        "        x = _states(t, Y, eta, w, P)",
        "        return _zero_dynamics(t, Y, x, _inputs(t, Y, x, w, P), w, P)",
        "",
        "def simulate(t, Y, p=None, eta0=None, w=None, method=None, tol=1e-9, iterations=None, max_iterations=50):",
        '    """Inverse simulation on the grid ``t`` for the prescribed outputs ``Y`` (dict name -> (r+1, len(t))).',
        "    Zero dynamics: causal (stable), Picard iteration (unstable, eq. 3.13-3.14) or exact (linear);",
        "    ``method``: 'bdf2' (default for stable), 'picard', a scipy solver name, 'compiled' (the numba",
        "    flavour for this call, see mdlsim.stdlib.fastode) or 'numpy' (never the numba flavour).\"\"\"",
        "    return _rt.simulate_inverse(_MODULE, t, Y, p=p, eta0=eta0, w=w, method=method, tol=tol,",
        "                                iterations=iterations, max_iterations=max_iterations)",
        "",
        "import sys as _sys",
        "_MODULE = _sys.modules[__name__]",
        "",
    ]
    return "\n".join(out)
