"""The numba flavours of the inverse module (``mdlsim.stdlib.runtime.inverse_compiled`` compiles and calls them):
``_inverse_n``, the whole algebraic inverse in one loop over the grid; ``_zd_point_n``, x, u and
the zero dynamics at one grid point for the step-by-step BDF2 of stable zero dynamics (eq.
3.10), with the torn blocks of ψ⁻¹ solved by a compiled Newton; ``_outputs_grid_n``, the forward
model's outputs over the grid. Each is there only where the model allows it (the ``NUMBA_*``
flags say which)."""
from __future__ import annotations

import sympy as sp

from ..algebra import NewtonBlock
from ..inversion import InverseSystem
from ..symbolic import var_symbol
from .emit import BlockEmitter, needed_blocks
from .module import Context, Local, Parameters, local, only_used, parameters_of
from .names import comment_text, py_literal
from .printing import CompiledPrinter, cse_lines, table_arrays, without_tables

#: the damped Newton of ``runtime.newton``: iterations, step halvings while the residual grows,
#: the residual growth tolerated, the residual and the step small enough to stop
NEWTON_ITERATIONS, NEWTON_HALVINGS = 400, 6
NEWTON_GROWTH, NEWTON_RESIDUAL, NEWTON_STEP = "1e-12", "1e-10", "1e-10"


def _point_data(cpr: CompiledPrinter, inv: InverseSystem, where, ind: str, w_at: str, y_at: str) -> list[Local]:
    """The known inputs (``w_at.format(k)``), the piecewise-constant variables made from them and
    the prescribed outputs with their derivatives (``y_at.format(row)``) at one grid point."""
    ss = inv.statespace
    lines = [local(cpr.names[n], w_at.format(k), ind) for k, n in enumerate(ss.known)]
    emitter = BlockEmitter(cpr, {}, frozen=False, where=where)
    lines += [Local((cpr.doprint(b.var),), emitter.assignment(b, ind)) for b in ss.known_blocks]
    symbols = [sym for group in inv.y_symbols for sym in group]
    return lines + [local(cpr.doprint(sym), y_at.format(row), ind) for row, sym in enumerate(symbols)]


def _loop(head: list[str], parameters: Parameters, point: list[Local], body: list[str]) -> list[str]:
    """``head`` (def and docstring), the parameters used, ``for _k`` over the grid, the point's data
    used, and the loop's ``body``."""
    ind = "        "
    loop = [f"{ind}t = _tt[_k]"] + only_used(point, [f"{ind}t = _tt[_k]"] + body) + body
    return head + only_used([], loop, parameters) + ["    for _k in range(_tt.shape[0]):"] + loop


def closed_psi_inverse(inv: InverseSystem) -> list:
    """The closed-form blocks of psi^-1 in terms of (Y, eta) only (each block's expression with the
    earlier ones substituted), for one common-subexpression pass over all of them."""
    closed, sub = [], {}
    for b in inv.psi_blocks:
        sub[b.var] = b.expr.xreplace(sub)
        closed.append(sub[b.var])
    return closed


def algebraic_inverse(inv: InverseSystem, ctx: Context) -> list[str]:
    """``_inverse_n`` for an algebraic inverse model (no zero dynamics, ψ⁻¹ in closed form, u
    affine): one loop over the grid computing x = ψ⁻¹(Y) and α, β of (3.9) point by point, without
    the whole-grid temporaries of the NumPy passes (``mdlsim.stdlib.runtime.inverse_compiled.algebraic_inverse``
    compiles and calls it; the division by β stays there)."""
    ss = inv.statespace
    if inv.eta or not inv.psi_closed or not inv.affine:
        return ["NUMBA_INVERSE = False   # zero dynamics, a numeric psi^-1 or a non-affine input: NumPy only", ""]
    tables: dict = {}
    cpr = CompiledPrinter(ctx.names, tables=tables, fast_powers=True)
    head = ["NUMBA_INVERSE = True", "",
            "def _inverse_n(_tt, Y, w, P, _x, _ab):",
            '    """psi^-1 and alpha, beta of (3.9) at every grid point, one compiled loop: Y (rows of all',
            '    outputs and their derivatives, N), w (known inputs, N), P (parameters) -> _x (states, N),',
            '    _ab (alpha then beta row by row, N)."""']
    ind = "        "
    body, exprs = cse_lines(cpr, closed_psi_inverse(inv), ind, prefix="_s")
    body += [f"{ind}{cpr.doprint(b.var)} = {e}" for b, e in zip(inv.psi_blocks, exprs)]
    body += [f"{ind}_x[{k}, _k] = {cpr.names[n]}" for k, n in enumerate(ss.states)]
    cse, exprs = cse_lines(cpr, list(inv.alpha) + [e for r in inv.beta for e in r], ind, prefix="_a")
    body += cse + [f"{ind}_ab[{k}, _k] = {e}" for k, e in enumerate(exprs)]
    point = _point_data(cpr, inv, ctx.origin.where, ind, "w[{}, _k]", "Y[{}, _k]")
    return table_arrays(tables) + without_tables(_loop(head, parameters_of(ss, cpr, slices=False), point, body)
                                                 + [""], "NUMBA_INVERSE", "the inverse")


def gauss_lines(m: int, ind: str, singular: str) -> list[str]:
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


def _newton_step(cpr: CompiledPrinter, b: NewtonBlock, ind: str) -> list[str]:
    """The Newton step ``_d`` of the torn block from its residuals ``_r`` and its Jacobian."""
    m = len(b.tears)
    jac = [[cpr.doprint(e) for e in row] for row in b.jacobian]
    if m == 1:
        return [f"{ind}_d0 = -_r0 / ({jac[0][0]})"]
    lines = [f"{ind}_A = np.empty(({m}, {m + 1}))"]
    lines += [f"{ind}_A[{i}, {j}] = {jac[i][j]}" for i in range(m) for j in range(m)]
    lines += [f"{ind}_A[{i}, {m}] = -_r{i}" for i in range(m)]
    lines += gauss_lines(m, ind, f"_A[:, {m}] = math.nan")
    lines += [f"{ind}_d{j} = _A[{j}, {m}]" for j in range(m)]
    return lines


def _newton_iteration(cpr: CompiledPrinter, b: NewtonBlock, ind: str) -> list[str]:
    """One pass of the loop: the residuals at ``_v``, a halved step while they grow, the stop
    test, and the next full step."""
    m = len(b.tears)
    it = ind + "    "
    lines = [f"{it}{cpr.doprint(s)} = _v{j}" for j, s in enumerate(b.tears)]
    lines += [f"{it}{cpr.doprint(a.var)} = {cpr.doprint(a.expr)}" for a in b.inner]
    lines += [f"{it}_r{j} = {cpr.doprint(r)}" for j, r in enumerate(b.residuals)]
    size = " + ".join(f"abs(_r{j})" for j in range(m)) if m > 1 else "abs(_r0)"
    lines += [f"{it}_after = {size}",
              f"{it}if _it > 0 and not (_after <= _before * (1 + {NEWTON_GROWTH}) or _after <= {NEWTON_RESIDUAL}) "
              f"and _halved < {NEWTON_HALVINGS}:",
              f"{it}    _fac *= 0.5",
              f"{it}    _halved += 1"]
    lines += [f"{it}    _v{j} = _base{j} + _fac * _d{j}" for j in range(m)]
    lines += [f"{it}    continue"]
    steps = " or ".join(f"abs(_fac * _d{j}) >= {NEWTON_STEP} * (1.0 + abs(_v{j}))" for j in range(m))
    lines += [f"{it}if _it > 0 and not ({steps}):", f"{it}    _ok = True", f"{it}    break"]
    lines += _newton_step(cpr, b, it)
    finite = " and ".join(f"math.isfinite(_d{j})" for j in range(m))
    lines += [f"{it}if not ({finite}):", f"{it}    break",
              f"{it}_before = _after", f"{it}_fac = 1.0", f"{it}_halved = 0"]
    lines += [f"{it}_base{j} = _v{j}" for j in range(m)]
    lines += [f"{it}_v{j} = _v{j} + _d{j}" for j in range(m)]
    return lines


def compiled_newton(cpr: CompiledPrinter, b: NewtonBlock, ind: str, tear_offset: int, status: int) -> list[str]:
    """A torn block of psi^-1 solved at one point: the damped Newton of ``runtime.newton`` (a step
    halved up to six times while it makes the residual worse), its guess and its solution in
    ``tear[tear_offset:]`` (the previous grid point's solution: the next point's guess); a block
    that does not converge makes the point function return ``status``."""
    m = len(b.tears)
    lines = [f"{ind}# {comment_text(', '.join(s.name for s in b.unknowns))}: Newton on the torn block"]
    lines += [f"{ind}_v{j} = tear[{tear_offset + j}]" for j in range(m)]
    lines += [f"{ind}_base{j} = _v{j}" for j in range(m)] + [f"{ind}_d{j} = 0.0" for j in range(m)]
    lines += [f"{ind}_before = math.inf", f"{ind}_fac = 1.0", f"{ind}_halved = 0", f"{ind}_ok = False",
              f"{ind}for _it in range({NEWTON_ITERATIONS}):"]
    lines += _newton_iteration(cpr, b, ind)
    lines += [f"{ind}if not _ok:", f"{ind}    return {status}"]
    lines += [f"{ind}tear[{tear_offset + j}] = _v{j}" for j in range(m)]
    return lines


def _psi_at_point(cpr: CompiledPrinter, inv: InverseSystem, ind: str) -> list[str]:
    """x = psi^-1(Y, eta) at one point: closed-form blocks, and torn blocks by Newton."""
    lines = []
    offset = newton = 0
    for b in inv.psi_blocks:
        if isinstance(b, NewtonBlock):
            newton += 1
            lines += compiled_newton(cpr, b, ind, offset, newton)
            offset += len(b.tears)
            lines += [f"{ind}{cpr.doprint(a.var)} = {cpr.doprint(a.expr)}" for a in b.inner]
        else:
            lines.append(f"{ind}{cpr.doprint(b.var)} = {cpr.doprint(b.expr)}")
    return lines


def _inputs_at_point(cpr: CompiledPrinter, inv: InverseSystem, ind: str) -> list[str]:
    """u = beta^-1 (y^(r) - alpha) (3.9) at one point; return -1 where beta is singular."""
    q = len(inv.statespace.inputs)
    lines, exprs = cse_lines(cpr, list(inv.alpha) + [e for r in inv.beta for e in r], ind, prefix="_a")
    yr = [cpr.doprint(group[-1]) for group in inv.y_symbols]
    if q == 1:
        return lines + [f"{ind}_u0 = ({yr[0]} - ({exprs[0]})) / ({exprs[1]})",
                        f"{ind}if not math.isfinite(_u0):", f"{ind}    return -1", f"{ind}u[0] = _u0"]
    lines += [f"{ind}_A = np.empty(({q}, {q + 1}))"]
    lines += [f"{ind}_A[{i}, {j}] = {exprs[q + i * q + j]}" for i in range(q) for j in range(q)]
    lines += [f"{ind}_A[{i}, {q}] = {yr[i]} - ({exprs[i]})" for i in range(q)]
    lines += gauss_lines(q, ind, "return -1")
    return lines + [f"{ind}u[{i}] = _A[{i}, {q}]" for i in range(q)]


def input_block(inv: InverseSystem) -> NewtonBlock:
    """A non-affine input equation (3.1.3), phi_r(x, u) = y^(r), as a torn block in u (Jacobian
    beta), for the compiled Newton of :func:`compiled_newton`."""
    us = tuple(var_symbol(n) for n in inv.statespace.inputs)
    yr = [group[-1] for group in inv.y_symbols]
    return NewtonBlock(tears=us, inner=(), residuals=tuple(e - y for e, y in zip(inv.phi_r, yr)),
                       jacobian=tuple(tuple(row) for row in inv.beta))


def _inputs_by_newton(cpr: CompiledPrinter, inv: InverseSystem, ind: str, tear_offset: int) -> list[str]:
    """u from a non-affine input equation at one point: Newton from the previous point's u (kept
    in ``tear`` after the torn blocks of psi^-1); return -1 where it does not converge."""
    lines = compiled_newton(cpr, input_block(inv), ind, tear_offset, -1)
    return lines + [f"{ind}u[{k}] = {cpr.names[n]}" for k, n in enumerate(inv.statespace.inputs)]


def zero_dynamics_point(inv: InverseSystem, ctx: Context) -> list[str]:
    """``_zd_point_n``: x = psi^-1(Y, eta), u from (3.9) (by Newton where the input is not affine)
    and s = f_eta(x, u) at one grid point, for ``mdlsim.stdlib.runtime.inverse_compiled``'s
    step-by-step BDF2 of stable zero dynamics (eq. 3.10). Models without zero dynamics have none."""
    ss = inv.statespace
    if not inv.eta:
        return ["NUMBA_ZERO_DYNAMICS = False   # no zero dynamics: NumPy only", ""]
    tables: dict = {}
    cpr = CompiledPrinter(ctx.names, tables=tables, fast_powers=True)
    torn = [b for b in inv.psi_blocks if isinstance(b, NewtonBlock)]
    start = tuple(float(inv.operating_point.values.get(s.name, 0.0)) for b in torn for s in b.tears)
    if not inv.affine:       # the input's Newton starts from the model's start values of u
        start += tuple(float(v) for v in ss.u0)
    labels = tuple(f"psi{k} (unknowns {', '.join(s.name for s in b.unknowns)})"
                   for k, b in enumerate(inv.psi_blocks) if isinstance(b, NewtonBlock))
    lines = ["NUMBA_ZERO_DYNAMICS = True",
             f"_ZD_TEAR_START = {start!r}   # the torn blocks' unknowns at the operating point: the first guess",
             f"_ZD_TORN_BLOCKS = {py_literal(labels)}",
             "",
             "def _zd_point_n(t, Yk, wk, P, eta, tear, x, u, s):",
             '    """At one grid point: x = psi^-1(Y, eta), u = beta^-1 (y^(r) - alpha) (3.9) and s = f_eta(x, u)',
             "    (3.10). Yk: all outputs and their derivatives, wk: the known inputs, tear: the torn blocks'",
             "    unknowns (guess in, solution out). Returns 0, k + 1 when the k-th torn block does not",
             '    converge, or -1 when beta is singular."""']
    ind = "    "
    body = _psi_at_point(cpr, inv, ind)
    body += [f"{ind}x[{k}] = {cpr.names[n]}" for k, n in enumerate(ss.states)]
    if inv.affine:
        body += _inputs_at_point(cpr, inv, ind)
        body += [f"{ind}{cpr.names[n]} = u[{k}]" for k, n in enumerate(ss.inputs)]
    else:
        body += _inputs_by_newton(cpr, inv, ind, sum(len(b.tears) for b in torn))
    cse, exprs = cse_lines(cpr, list(inv.f_eta), ind, prefix="_z")
    body += cse + [f"{ind}s[{k}] = {e}" for k, e in enumerate(exprs)] + [f"{ind}return 0"]
    candidates = (_point_data(cpr, inv, ctx.origin.where, ind, "wk[{}]", "Yk[{}]")
                  + [local(cpr.names[n], f"eta[{k}]") for k, n in enumerate(inv.eta)])
    code = lines + only_used(candidates, body, parameters_of(ss, cpr, slices=False)) + body + [""]
    return table_arrays(tables) + without_tables(code, "NUMBA_ZERO_DYNAMICS", "the zero dynamics")


def outputs_grid(inv: InverseSystem, ctx: Context) -> list[str]:
    """``_outputs_grid_n``: the forward model's h(x, u) point by point from the inverse run's
    states and inputs, without ``_outputs``' whole-grid temporaries. None (NUMBA_OUTPUTS false)
    where an output needs a torn block (Newton) of the forward model."""
    ss = inv.statespace
    conditions = {e.symbol: e.condition for e in ss.events}
    results = list(ss.output_exprs)
    targets = set().union(*(sp.sympify(e).free_symbols for e in results)) if results else set()
    idx = needed_blocks(ss.blocks, targets, conditions)
    if not results or any(isinstance(ss.blocks[k], NewtonBlock) for k in idx):
        return ["NUMBA_OUTPUTS = False   # an output needs a torn block of the forward model: NumPy only", ""]
    tables: dict = {}
    cpr = CompiledPrinter(ctx.names, tables=tables, fast_powers=True)
    head = ["NUMBA_OUTPUTS = True", "",
            "def _outputs_grid_n(_tt, X, U, w, P, _y):",
            '    """OUTPUTS then EXTRA_OUTPUTS (the forward model\'s h) at every grid point, one compiled loop:',
            '    X (states, N), U (inputs, N), w (known inputs, N), P (parameters) -> _y (outputs, N)."""']
    ind = "        "
    point = []
    for group, var in ((ss.states, "X"), (ss.inputs, "U"), (ss.known, "w")):
        point += [local(cpr.names[n], f"{var}[{k}, _k]", ind) for k, n in enumerate(group)]
    body = BlockEmitter(cpr, conditions, frozen=False, where=ctx.origin.where).emit(ss.blocks, idx, ind, {})
    cse, exprs = cse_lines(cpr, results, ind, prefix="_o")
    body += cse + [f"{ind}_y[{k}, _k] = {e}" for k, e in enumerate(exprs)]
    return table_arrays(tables) + without_tables(_loop(head, parameters_of(ss, cpr, slices=False), point, body)
                                                 + [""], "NUMBA_OUTPUTS", "the outputs")
